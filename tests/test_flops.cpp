// Useful FLOPs are counted, not estimated: running the reference kernels on a counting type
// gives fixed numbers per particle and per node. Pinned here so that a change to the
// algorithm (or to the counting) shows up as a failing test and is looked at. The expected
// values were recomputed by hand from docs/design.md §2 as the kernels write it (see README,
// "FLOPs"); MLS needs a bit over half the FLOPs of APIC + gradN, as the paper says.
#include <gtest/gtest.h>

#include <string>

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

// The material models (docs/design.md §9) on the same kernels: the stress in P2G, and in G2P the
// projection after the F update (fluid, snow, sand). Pinned as the counter gives them
// (flop_convention(): sqrt, 1/sqrt, log, exp, cbrt 1 each; select, min, max, abs 0), from
// a run at the commit that added them; linear is the pin above, unchanged.
//   corotated: + 227 in P2G (the rotation of F by Newton's polar iteration, rotation_of in
//   svd3.hpp: on the counter's F one scaled iteration of 112 FLOPs and one unscaled of 69; a
//   strongly deformed F takes 4-5, and an inverted one the SVD's ~1,280 too), G2P as linear;
//   neohookean: + 31 in P2G (F F^T, det, one log); fluid: - 41 in P2G (J and K J (J - 1)
//   only), + 34 in G2P (det F and its cbrt); snow: corotated's stress with the hardening
//   exp (+ 232), G2P + 95 (the test that every singular value is inside the elastic
//   interval, F^T F and six minors: the counter's F is, so no SVD; a yielding particle
//   adds + 903: an SVD, the clamp, F_E and F_P rebuilt); sand: Hencky StVK
//   in P2G (+ 834: SVD and 3 logs), the return mapping in G2P (+ 927). (The SVD is 823;
//   1129 before its rotations were written for their chain, results/MATERIALS.md section 10.)
struct ModelPin {
  mpm::Model model;
  double mls_p2g, mls_g2p, apic_p2g, apic_g2p;
};
constexpr ModelPin kModelPins[] = {
    {mpm::Model::linear, 963, 879, 1655, 1581},      {mpm::Model::corotated, 1190, 879, 1882, 1581},
    {mpm::Model::neohookean, 994, 879, 1686, 1581},  {mpm::Model::fluid, 922, 913, 1614, 1615},
    {mpm::Model::snow, 1195, 974, 1887, 1676},      {mpm::Model::sand, 1797, 1806, 2489, 2508},
};

TEST(Flops, PinnedCountsPerModel) {
  for (const ModelPin& pin : kModelPins) {
    SCOPED_TRACE(std::string(mpm::to_string(pin.model)));
    const mpm::FlopCounts mls = mpm::count_flops(mpm::Scheme::mls, 2, pin.model);
    const mpm::FlopCounts apic = mpm::count_flops(mpm::Scheme::apic, 2, pin.model);
    EXPECT_EQ(mls.p2g, pin.mls_p2g);
    EXPECT_EQ(mls.g2p, pin.mls_g2p);
    EXPECT_EQ(apic.p2g, pin.apic_p2g);
    EXPECT_EQ(apic.g2p, pin.apic_g2p);
    EXPECT_EQ(mls.grid_node, 10);  // the grid update does not depend on the model
  }
}

// A model's work is per particle, outside the node loops: what it adds over linear is the
// same in every scheme and B-spline order.
TEST(Flops, ModelCostIsTheSameInEveryScheme) {
  for (int m = 1; m < mpm::kNumModels; ++m) {
    const mpm::Model model = mpm::Model(m);
    SCOPED_TRACE(std::string(mpm::to_string(model)));
    const mpm::FlopCounts lin = mpm::count_flops(mpm::Scheme::mls, 2), mine = mpm::count_flops(mpm::Scheme::mls, 2, model);
    for (mpm::Scheme s : {mpm::Scheme::mls, mpm::Scheme::apic, mpm::Scheme::pic, mpm::Scheme::polypic})
      for (int order : {2, 3}) {
        const mpm::FlopCounts l = mpm::count_flops(s, order), c = mpm::count_flops(s, order, model);
        EXPECT_EQ(c.p2g - l.p2g, mine.p2g - lin.p2g) << mpm::to_string(s) << " order " << order;
        EXPECT_EQ(c.g2p - l.g2p, mine.g2p - lin.g2p) << mpm::to_string(s) << " order " << order;
      }
  }
}

TEST(Flops, ConventionNamesTheTranscendentals) {
  const std::string c = mpm::flop_convention();
  for (const char* word : {"FMA = 2", "sqrt", "log", "exp", "cbrt", "comparisons"}) EXPECT_NE(c.find(word), std::string::npos) << word;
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
