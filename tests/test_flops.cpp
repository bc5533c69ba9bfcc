// Useful FLOPs are counted, not estimated: running the reference kernels on a counting type
// gives fixed numbers per particle and per node. Pinned here so that a change to the
// algorithm (or to the counting) shows up as a failing test and is looked at. The expected
// values were recomputed by hand from DESIGN 2 as the kernels write it (see README,
// "FLOPs"); MLS needs a bit over half the FLOPs of APIC + gradN, as the paper says.
#include <gtest/gtest.h>

#include "mpm/harness/flop_count.hpp"

namespace {

TEST(Flops, PinnedCounts) {
  const mpm::FlopCounts mls = mpm::count_flops(mpm::Scheme::mls);
  const mpm::FlopCounts apic = mpm::count_flops(mpm::Scheme::apic);
  EXPECT_EQ(mls.p2g, 963);
  EXPECT_EQ(mls.g2p, 879);
  EXPECT_EQ(apic.p2g, 1655);
  EXPECT_EQ(apic.g2p, 1581);
  EXPECT_EQ(mls.grid_node, 10);  // 1 / m, 3 products (mv) / m, 3 x (v + dt g)
  EXPECT_EQ(apic.grid_node, mls.grid_node);
}

// PIC by hand from APIC + gradN: P2G drops the node offsets x_i - x_p (3 + 9 + 27 offsets
// of 2 FLOPs = 78), the affine term A (x_i - x_p) at each of 27 nodes (3 rows x (3 mul +
// 3 add) = 18: 486) and A = m_p C_p (9): 1655 - 573 = 1082. G2P drops the offsets (78), the
// B sums (27 x 9 FMAs = 486) and C_p = M^-1 B (9): 1581 - 573 = 1008. Cubic and PolyPIC
// are pinned as the counter gives them (regressions show up here): cubic has 64 nodes
// instead of 27, PolyPIC adds the mode construction per axis, 23 projections in G2P and
// the 23-mode sum at each node in P2G.
TEST(Flops, PinnedCountsOfTheAccuracyKnobs) {
  const mpm::FlopCounts pic = mpm::count_flops(mpm::Scheme::pic);
  EXPECT_EQ(pic.p2g, 1082);
  EXPECT_EQ(pic.g2p, 1008);
  const mpm::FlopCounts mls3 = mpm::count_flops(mpm::Scheme::mls, 3), apic3 = mpm::count_flops(mpm::Scheme::apic, 3);
  EXPECT_EQ(mls3.p2g, 2140);
  EXPECT_EQ(mls3.g2p, 1982);
  EXPECT_EQ(apic3.p2g, 3794);
  EXPECT_EQ(apic3.g2p, 3646);
  const mpm::FlopCounts poly = mpm::count_flops(mpm::Scheme::polypic);
  EXPECT_EQ(poly.p2g, 3735);
  EXPECT_EQ(poly.g2p, 3498);
  EXPECT_EQ(pic.grid_node, 10);
  EXPECT_EQ(poly.grid_node, 10);
}

TEST(Flops, MlsRoughlyHalvesTheWork) {
  const mpm::FlopCounts mls = mpm::count_flops(mpm::Scheme::mls);
  const mpm::FlopCounts apic = mpm::count_flops(mpm::Scheme::apic);
  EXPECT_GT(mls.p2g / apic.p2g, 0.4);
  EXPECT_LT(mls.p2g / apic.p2g, 0.65);
  EXPECT_GT(mls.g2p / apic.g2p, 0.4);
  EXPECT_LT(mls.g2p / apic.g2p, 0.65);
}

}  // namespace
