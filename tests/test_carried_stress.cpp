// Sand's stress carried from G2P to the next P2G (kTau, particles.hpp; BlockedTransfer): the
// return mapping's SVD gives the stress of the projected F, so P2G takes no second SVD. A
// carried stress is the stress of the particle it travels with only if the bins move it
// with the particle, and only if set-up fills it before the first P2G: a sand body whose
// particles cross blocks every step, against the reference of each scheme and against the
// variants that recompute the stress from F.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "test_util.hpp"

namespace {

mpm_test::MovingBody sand_body() {
  mpm_test::MovingBody p = mpm_test::moving_body(0.25);
  p.params.material.model = mpm::Model::sand;
  // Compressed by 3 % and sheared, varying along the body: inside the cone or on it, away
  // from its tip (at F = I a rounding decides between the tip and the inside, and float
  // variants part from the reference there whatever carries the stress).
  for (std::size_t i = 0; i < p.particles.size(); ++i) {
    const double s = 0.02 * std::sin(0.37 * double(i));
    for (int r = 0; r < 3; ++r) p.particles.F(r, r)[i] = 0.97 + 0.5 * s;
    p.particles.F(0, 1)[i] = s;
    p.particles.F(2, 0)[i] = -0.5 * s;
  }
  return p;
}

class CarriedStress : public testing::TestWithParam<std::string> {};

TEST_P(CarriedStress, MovesWithTheParticlesAndMatchesTheStressOfF) {
  const mpm::VariantInfo* v = mpm::find_variant(GetParam());
  ASSERT_NE(v, nullptr);
  if (!mpm::available(*v)) GTEST_SKIP() << v->name << ": processor lacks its ISA";
  const mpm_test::MovingBody p = sand_body();
  {
    auto t = mpm::make_variant(*v);
    t->set_up(p.params, p.particles);
    EXPECT_EQ(t->traffic().carried, mpm::kNumTau + mpm::kNumVq)
        << v->name << " does not carry sand's stress and SVD quaternion: this test tests nothing";
  }
  // One step: P2G's stress is set-up's, of the initial F. Twelve: every P2G after the first
  // reads what G2P left, after sorts that moved it with particles that changed block.
  const int steps = 12;
  const mpm_test::Result one = mpm_test::run(v->name, p, 1), many = mpm_test::run(v->name, p, steps);
  EXPECT_GT(many.stats.moved + many.stats.rebuilds, 0u) << "the body's particles should cross blocks";
  if (v->name != std::string("avx2-mls-resort")) {
    EXPECT_GT(many.stats.moved, p.particles.size()) << v->name;
  }
  const char* ref = mpm::reference_for(*v).name;
  const mpm_test::Result ref_one = mpm_test::run(ref, p, 1), ref_many = mpm_test::run(ref, p, steps);
  const double tol = mpm::tolerance_for(*v);
  EXPECT_LE(mpm::compare_particles(one.particles, ref_one.particles).max(), tol) << v->name;
  EXPECT_LE(mpm_test::grid_difference(one.grid, ref_one.grid), tol) << v->name;
  EXPECT_LE(mpm::compare_particles(many.particles, ref_many.particles).max(), 50 * tol) << v->name;
  EXPECT_LE(mpm_test::grid_difference(many.grid, ref_many.grid), 50 * tol) << v->name;
  // The same float kernels recomputing the stress from F each P2G (the one-particle-at-a-time
  // variant of the same scheme): rounding apart.
  if (v->precision == mpm::Precision::f32) {
    const std::string other = v->scheme == mpm::Scheme::apic ? "avx2-apic-nobatch" : "avx2-mls-nobatch";
    const mpm_test::Result r = mpm_test::run(other.c_str(), p, steps);
    EXPECT_LE(mpm::compare_particles(many.particles, r.particles).max(), 1e-4) << v->name << " against " << other;
  }
}

INSTANTIATE_TEST_SUITE_P(Blocked, CarriedStress,
                         testing::Values("avx2-mls", "avx2-mls-node4", "avx2-apic", "avx2-mls-f64", "avx2-mls-resort",
                                         "avx512-mls-node3"),
                         mpm_test::param_name);

}  // namespace
