// The bytes each variant declares its phases must move (mpm/traffic.hpp), which bench turns
// into the memory floor: every variant declares them, they follow its precision, its layout
// and the material's fields, and its grid.
#include <gtest/gtest.h>

#include "mpm/grid.hpp"
#include "test_util.hpp"

namespace {

using mpm_test::small_lattice;
using mpm_test::small_params;

class Traffic : public testing::TestWithParam<std::string> {};

mpm::Traffic traffic_of(mpm::Transfer& t, mpm::Model model) {
  mpm::SimParams p = small_params();
  p.material.model = model;
  t.set_up(p, mpm::make_lattice(small_lattice(mpm::Arrangement::lattice), p.dx));
  return t.traffic();
}

TEST_P(Traffic, FollowsPrecisionLayoutAndModel) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const mpm::VariantInfo& v = *t_info;
  const double value = v.precision == mpm::Precision::f64 ? 8 : 4;
  const mpm::Traffic lin = traffic_of(*t, mpm::Model::linear);
  // Its grid: the nodes of the domain at least (a blocked grid is padded to whole blocks).
  mpm::DenseGrid<double> g;
  g.allocate(small_params().domain, small_params().dx);
  EXPECT_GE(lin.grid_nodes, g.nodes()) << v.name;
  // P2G loads the 26 fields of the particle CSV, G2P loads them and stores x, v, C, F.
  if (std::string(v.impl) == "baseline") {
    // One struct per particle (x, v, C, F, mass, volume, jp: 27 floats): read whole, written whole.
    EXPECT_EQ(lin.p2g.per_particle, 27 * 4) << v.name;
    EXPECT_EQ(lin.g2p.per_particle, 2 * 27 * 4) << v.name;
  } else if (t->fused_p2g()) {
    // G2P's pass does the next P2G from its registers: the state crosses memory once.
    EXPECT_EQ(lin.p2g.per_particle, 0) << v.name;
    EXPECT_EQ(lin.g2p.per_particle, (26 + 24) * value) << v.name;
  } else {
    const double extra = v.scheme == mpm::Scheme::polypic ? 69 * value : 0;  // the 23 higher modes x 3
    EXPECT_EQ(lin.p2g.per_particle, 26 * value + extra) << v.name;
    EXPECT_EQ(lin.g2p.per_particle, (26 + 24) * value + 2 * extra) << v.name;
  }
  // The grid: cleared before P2G (write + read-for-ownership), read and written where there
  // is mass; the update reads every node; G2P reads the nodes with mass (the fused pass
  // does P2G's part of it too).
  const double node = 4 * value;
  const mpm::PhaseTraffic& scatter = t->fused_p2g() ? lin.g2p : lin.p2g;
  EXPECT_EQ(scatter.per_grid_node, 2 * node) << v.name;
  EXPECT_EQ(scatter.per_mass_node, (t->fused_p2g() ? 3 : 2) * node) << v.name;
  EXPECT_EQ(lin.grid.per_grid_node, node) << v.name;
  if (!t->fused_p2g()) {
    EXPECT_EQ(lin.g2p.per_mass_node, node) << v.name;
  }
  // The sort moves bytes only where there is one.
  EXPECT_EQ(lin.sort.per_particle > 0, t->has_sort()) << v.name;
  EXPECT_EQ(lin.per_moved > 0, t->has_sort()) << v.name;
  // A plastic model adds jp: one value to P2G's loads, one to G2P's loads and one to its
  // stores; the struct of the baseline has it already.
  auto fresh = mpm::make_variant(v);
  const mpm::Traffic sand = traffic_of(*fresh, mpm::Model::sand);
  const double jp = std::string(v.impl) == "baseline" ? 0 : value;
  EXPECT_EQ(lin.carried, 0) << v.name;
  // The batched blocked variants carry sand's stress from G2P to P2G (6 values) and its SVD's
  // quaternion from G2P to the next G2P (4): P2G reads the stress instead of F and jp, G2P
  // writes it and reads and writes the quaternion, and the sort moves both.
  const std::string name = v.name;
  const bool carries = v.layout == mpm::Layout::blocked && name.find("nobatch") == std::string::npos &&
                       !t->fused_p2g() && name != "avx512-mls";
  EXPECT_EQ(sand.carried, carries ? mpm::kNumTau + mpm::kNumVq : 0) << v.name;
  const double carried = sand.carried * value;
  if (sand.carried > 0) {
    EXPECT_EQ(sand.p2g.per_particle - lin.p2g.per_particle, (mpm::kNumTau - 9) * value) << v.name;
    EXPECT_EQ(sand.g2p.per_particle - lin.g2p.per_particle, 2 * jp + (mpm::kNumTau + 2 * mpm::kNumVq) * value) << v.name;
  } else {
    EXPECT_EQ(sand.p2g.per_particle - lin.p2g.per_particle, t->fused_p2g() ? 0 : jp) << v.name;
    EXPECT_EQ(sand.g2p.per_particle - lin.g2p.per_particle, 2 * jp) << v.name;
  }
  if (t->has_sort()) {
    EXPECT_EQ(sand.per_moved - lin.per_moved, 6 * value + 6 * carried) << v.name;
  }
  // Corotated carries nothing (results/MATERIALS.md, section 17): linear's traffic.
  auto fresh2 = mpm::make_variant(v);
  const mpm::Traffic corot = traffic_of(*fresh2, mpm::Model::corotated);
  EXPECT_EQ(corot.carried, 0) << v.name;
  EXPECT_EQ(corot.p2g.per_particle, lin.p2g.per_particle) << v.name;
  EXPECT_EQ(corot.g2p.per_particle, lin.g2p.per_particle) << v.name;
  if (t->has_sort()) {
    EXPECT_EQ(corot.per_moved, lin.per_moved) << v.name;
  }
  // Bytes per particle: the per-particle part plus the grid's share.
  const double n = 512, mass = 1000;
  EXPECT_DOUBLE_EQ(lin.bytes_per_particle(lin.grid, 512, mass),
                   lin.grid.per_particle + (node * double(lin.grid_nodes) + node * mass) / n)
      << v.name;
}

INSTANTIATE_TEST_SUITE_P(AllVariants, Traffic, testing::ValuesIn(mpm_test::all_variant_names()), mpm_test::param_name);

}  // namespace
