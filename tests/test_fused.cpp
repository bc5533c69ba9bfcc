// The fused step (avx2-mls-fused, kernels/mpm/layouts/fused_transfer.hpp): G2P of one step
// and P2G of the next in one pass is avx2-mls's step to rounding, for bodies whose particles
// cross blocks every step, that reach the domain's edge, and that move past the fused
// halo (which is then counted, never dropped). The parameterized tests (Rebin, Agreement,
// Conservation, ...) also run it against the double reference and across thread counts.
#include <gtest/gtest.h>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "test_util.hpp"

namespace {

using mpm_test::small_params;

using mpm_test::MovingBody;
using mpm_test::moving_body;
using mpm_test::Result;
using mpm_test::run;
using mpm_test::grid_difference;

class Fused : public testing::TestWithParam<double> {};

// 0.25 cells per step stays inside the halo; 1.6 moves most particles past it in the
// first steps (until the walls stop them), through the one-at-a-time path; 0.9 is near the
// halo's edge, with the impact's waves on top.
TEST_P(Fused, SameStepAsUnfused) {
  const mpm::VariantInfo* fused = mpm::find_variant("avx2-mls-fused");
  ASSERT_NE(fused, nullptr);
  if (!mpm::available(*fused)) GTEST_SKIP() << "processor lacks AVX2";
  const double speed = GetParam();
  const MovingBody p = moving_body(speed);
  // The same kernels on the same values, the P2G sums grouped by another block (and, past
  // the halo, a particle's sums taken one at a time): float rounding, a few ulps after one
  // step; after 12 steps, of which the fast runs spend most crushing the body against the
  // walls faster than its sound speed, that rounding has grown, still far below the
  // variants' tolerance against the reference (1e-4).
  {
    const Result f1 = run("avx2-mls-fused", p, 1), u1 = run("avx2-mls", p, 1);
    EXPECT_LE(mpm::compare_particles(f1.particles, u1.particles).max(), 1e-6) << speed;
    EXPECT_LE(grid_difference(f1.grid, u1.grid), 1e-6) << speed;
  }
  const int steps = 12;
  const Result f = run("avx2-mls-fused", p, steps), u = run("avx2-mls", p, steps);
  const Result ref = speed < 0.5 ? run("ref-mls", p, steps) : Result{};
  EXPECT_LE(mpm::compare_particles(f.particles, u.particles).max(), speed < 0.5 ? 1e-5 : 1e-4) << speed;
  EXPECT_LE(grid_difference(f.grid, u.grid), speed < 0.5 ? 1e-5 : 1e-4) << speed;
  // Against the reference where the body moves as a simulation would (the fast runs hit
  // the walls faster than the material's sound speed: there float and double part ways for
  // avx2-mls too, and the comparison with avx2-mls is the one that tests the fusion).
  if (speed < 0.5) {
    EXPECT_LE(mpm::compare_particles(f.particles, ref.particles).max(), 50 * mpm::tolerance_for(*fused));
  }
  // The body reached the boundary band: its lowest particle is within 4 cells of the face.
  double lowest = 1e30;
  for (std::size_t i = 0; i < f.particles.size(); ++i) lowest = std::min(lowest, f.particles.x(1)[i]);
  EXPECT_LT(lowest, 4 * p.params.dx) << speed;
  // Past the halo only at the fast speed; the bins move what avx2-mls's move.
  if (speed > 1.0) {
    EXPECT_GT(f.stats.halo_escapes, 0u);
  }
  if (speed < 0.5) {
    EXPECT_EQ(f.stats.halo_escapes, 0u);
  }
  // (a particle on a block face may fall either way by a rounding difference)
  EXPECT_NEAR(double(f.stats.moved), double(u.stats.moved), 0.01 * double(u.stats.moved) + 2) << speed;
}

INSTANTIATE_TEST_SUITE_P(Speeds, Fused, testing::Values(0.25, 0.9, 1.6));

}  // namespace
