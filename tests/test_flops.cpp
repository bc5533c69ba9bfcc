// Useful FLOPs are counted, not estimated: running the reference kernels on a counting type
// gives fixed numbers per particle and per node. Pinned here so that a change to the
// algorithm (or to the counting) shows up as a failing test and is looked at. The expected
// values were recomputed by hand from DESIGN 2 as the kernels write it (see README,
// "FLOPs"); MLS needs a bit over half the FLOPs of APIC + gradN, as the paper says.
#include <gtest/gtest.h>

#include "mpm/flop_count.hpp"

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

TEST(Flops, MlsRoughlyHalvesTheWork) {
  const mpm::FlopCounts mls = mpm::count_flops(mpm::Scheme::mls);
  const mpm::FlopCounts apic = mpm::count_flops(mpm::Scheme::apic);
  EXPECT_GT(mls.p2g / apic.p2g, 0.4);
  EXPECT_LT(mls.p2g / apic.p2g, 0.65);
  EXPECT_GT(mls.g2p / apic.g2p, 0.4);
  EXPECT_LT(mls.g2p / apic.g2p, 0.65);
}

}  // namespace
