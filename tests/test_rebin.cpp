// The bins of the blocked variants kept across steps (kernels/src/layouts/blocked.cpp):
// particles that cross block boundaries every step, bodies that move into empty blocks, a
// reserve that runs out, and the layout's independence of the thread count. Every blocked
// variant is run against the double reference of its scheme.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <optional>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "mpm/layouts/blocked.hpp"
#include "test_util.hpp"

namespace {

using mpm_test::small_params;

// A small body (8^3 cells of dx = 1/16) moving at `speed` cells per step along (1, -1, 0.5),
// spinning (C), so that its particles cross block faces (4 and 8 nodes apart) every step.
struct Fast {
  mpm::SimParams params;
  mpm::Particles<double> particles;
};

Fast fast_body(double speed_cells, mpm::Arrangement a = mpm::Arrangement::shuffled) {
  Fast f;
  f.params = small_params();
  f.params.domain.size = {4.0, 4.0, 4.0};  // 64 cells: room for 24 cells of travel
  mpm::LatticeSpec s = mpm_test::small_lattice(a);
  s.cell_lo = {6, 40, 6};
  s.cell_hi = {14, 48, 14};
  f.particles = mpm::make_lattice(s, f.params.dx);
  mpm_test::drift_and_shear(f.particles, speed_cells * f.params.dx / f.params.dt);
  return f;
}

mpm::Particles<double> run(const mpm::VariantInfo& info, const Fast& f, int steps, int threads = 0,
                           mpm::RebinStats* stats = nullptr) {
  std::optional<tbb::global_control> limit;
  if (threads > 0) limit.emplace(tbb::global_control::max_allowed_parallelism, threads);
  auto t = mpm::make_variant(info);
  t->set_up(f.params, f.particles);
  for (int s = 0; s < steps; ++s) t->step();
  if (stats && t->rebin_stats()) *stats = *t->rebin_stats();
  mpm::Particles<double> out;
  t->read_particles(out);
  return out;
}

std::vector<std::string> blocked_variant_names() {
  std::vector<std::string> names;
  for (const mpm::VariantInfo* v : mpm::variants())
    if (v->layout == mpm::Layout::blocked) names.push_back(v->name);
  return names;
}

class Rebin : public testing::TestWithParam<std::string> {};

// A quarter of a cell per step: about a seventh of the particles change block every step,
// for 24 steps; the answer is the reference's (to float rounding grown over 24 steps), and
// no step needed a full rebuild.
TEST_P(Rebin, CrossingBlocksEveryStepAgreesWithReference) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const Fast f = fast_body(0.25);
  mpm::RebinStats st;
  const auto mine = run(*t_info, f, 24, 0, &st);
  const auto ref = run(mpm::reference_for(*t_info), f, 24);
  EXPECT_LE(mpm::compare_particles(mine, ref).max(), 50 * mpm::tolerance_for(*t_info));
  EXPECT_EQ(st.sorts, 23u);  // the first step's bins come from set_up
  if (std::string(GetParam()).find("resort") == std::string::npos) {
    EXPECT_GT(st.moved, 23u * f.particles.size() / 16) << "particles should have changed block every step";
    EXPECT_EQ(st.rebuilds, 0u) << "the incremental path should have handled every step";
    EXPECT_GT(st.relocated, 0u) << "the body moves into empty blocks";
  }
}

// Two cells per step: more than a quarter leave their block at once, and the reserve runs
// out as the body enters new blocks, so full rebuilds happen; the answer is still the
// reference's.
TEST_P(Rebin, FastBodyFallsBackToRebuilds) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const Fast f = fast_body(2.0);
  mpm::RebinStats st;
  const auto mine = run(*t_info, f, 12, 0, &st);
  const auto ref = run(mpm::reference_for(*t_info), f, 12);
  EXPECT_LE(mpm::compare_particles(mine, ref).max(), 50 * mpm::tolerance_for(*t_info));
  EXPECT_GT(st.rebuilds, 0u);
}

// The layout, and so every sum, is the same at 1 and 2 threads, bit for bit, with particles
// moving between blocks every step.
TEST_P(Rebin, ThreadCountDoesNotChangeTheAnswer) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const Fast f = fast_body(0.5);
  const auto one = run(*t_info, f, 12, 1), two = run(*t_info, f, 12, 2);
  EXPECT_EQ(mpm::compare_particles(one, two).max(), 0.0);
}

INSTANTIATE_TEST_SUITE_P(Blocked, Rebin, testing::ValuesIn(blocked_variant_names()), mpm_test::param_name);

// Within a block, particles that share a base node are consecutive after a rebuild, whatever
// order they came in (a shuffled lattice: 8 per base node).
TEST(RebinLayout, ShuffledParticlesAreGroupedByBaseNode) {
  mpm::SimParams p = small_params();
  const mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::shuffled), p.dx);
  mpm::BlockedState st;
  st.set_up(p, ps);
  std::size_t total = 0;
  for (std::uint32_t b : st.active_blocks()) {
    long prev = -1;
    for (std::uint32_t s = st.first_particle(b); s < st.end_particle(b); ++s, ++total) {
      long key = 0;
      for (int a = 0; a < 3; ++a) key = key * 1000 + long(std::floor(st.particles().x(a)[s] / p.dx - 0.5));
      EXPECT_GE(key, prev) << "block " << b << " slot " << s << ": base nodes out of order";
      prev = key;
    }
  }
  EXPECT_EQ(total, ps.size());
}

}  // namespace
