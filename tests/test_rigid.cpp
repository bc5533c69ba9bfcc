// Free rigid bodies two-way coupled with the material (mpm/physics/rigid.hpp):
//   MomentumBalance        every variant: a free sphere driven into a falling elastic body;
//                          the material's momentum change plus the body's equals gravity's
//                          impulse on both, to rounding (the compact kernel's two grids
//                          refuse a free body with a clear error)
//   AgreesWithReference    every variant's body and particles against the reference of its
//                          scheme after the same steps
//   ThreadCountInvariant   the body's state bit for bit at 1 and 2 threads
//   BoxComesToRestOnSand   a box dropped on a sand bed stops, stays, and does not sink through
//   StateResetsAtSetUp     a second set_up starts the body from the scene again
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "mpm/transfer.hpp"
#include "test_util.hpp"

namespace {

// An 8^3-cell linear-elastic body at rest (4,096 particles, 0.125 kg) falling under gravity,
// no boundary, and a free sphere of 0.1 kg driven into its +x face at 2 m/s, slip with
// friction 0.3 (or sticky).
mpm_test::MovingBody sphere_into_body(mpm::Surface surface = mpm::Surface::slip) {
  mpm_test::MovingBody p;
  p.params = mpm_test::small_params();
  p.params.domain.size = {2.0, 2.0, 2.0};
  p.params.effects.gravity = true;
  p.params.gravity = {0, -9.8, 0};
  mpm::LatticeSpec s = mpm_test::small_lattice(mpm::Arrangement::jittered);
  s.cell_lo = {10, 12, 10};
  s.cell_hi = {18, 20, 18};
  p.particles = mpm::make_lattice(s, p.params.dx);
  mpm::Collider c;
  c.shape = mpm::Shape::sphere;
  c.radius = 0.15;
  c.center = {18 * p.params.dx + 0.15 - 0.5 * p.params.dx, 16.3 * p.params.dx, 14.2 * p.params.dx};
  c.velocity = {-2.0, 0.0, 0.0};
  c.angular_velocity = {0.0, 0.0, 3.0};
  c.surface = surface;
  c.friction = surface == mpm::Surface::slip ? 0.3 : 0.0;
  c.mass = 0.1;
  p.params.effects.colliders = {c};
  return p;
}

std::array<double, 3> material_momentum(const mpm::Particles<double>& ps) {
  std::array<double, 3> m{};
  for (std::size_t i = 0; i < ps.size(); ++i)
    for (int a = 0; a < 3; ++a) m[a] += ps.mass()[i] * ps.v(a)[i];
  return m;
}

double total_mass(const mpm::Particles<double>& ps) {
  double m = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) m += ps.mass()[i];
  return m;
}

class RigidCoupling : public testing::TestWithParam<std::string> {};

TEST_P(RigidCoupling, MomentumBalance) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (mpm::Surface surface : {mpm::Surface::slip, mpm::Surface::sticky}) {
    const mpm_test::MovingBody p = sphere_into_body(surface);
    t->set_up(p.params, p.particles);
    if (t_info->order == mpm::kCompactOrder) {
      EXPECT_THROW(t->step(), std::invalid_argument) << "the compact kernel's two grids should refuse a free body";
      return;
    }
    const int steps = 40;
    for (int s = 0; s < steps; ++s) t->step();
    mpm::Particles<double> out;
    t->read_particles(out);
    ASSERT_EQ(t->bodies().body.size(), 1u);
    const mpm::RigidBodyState& b = t->bodies().body[0];
    const mpm::Collider& c = p.params.effects.colliders[0];
    const double T = steps * p.params.dt, M = c.mass, m = total_mass(p.particles);
    const std::array<double, 3> p0 = material_momentum(p.particles), p1 = material_momentum(out);
    double worst = 0, scale = M * 2.0 + (M + m) * 9.8 * T;
    for (int a = 0; a < 3; ++a) {
      const double before = p0[a] + M * c.velocity[a], after = p1[a] + M * b.v[a];
      worst = std::max(worst, std::fabs(after - before - (M + m) * p.params.gravity[a] * T));
    }
    const double tol = (t_info->precision == mpm::Precision::f64 ? 1e-12 : 2e-6) * scale;
    EXPECT_LE(worst, tol) << "momentum not balanced, surface " << mpm::to_string(surface);
    // The test tests something: the material pushed the sphere back (it left the prescribed
    // free flight by more than 20 % of its speed) and turned it.
    EXPECT_GT(b.v[0] - (c.velocity[0]), 0.4) << "the sphere felt nothing";
    EXPECT_GT(std::fabs(b.w[2] - c.angular_velocity[2]), 1e-3) << "no torque on the sphere";
    EXPECT_NEAR(b.t, T, 1e-12);
  }
}

TEST_P(RigidCoupling, AgreesWithReference) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (t_info->order == mpm::kCompactOrder) GTEST_SKIP() << "the compact kernel does not couple free bodies";
  const mpm_test::MovingBody p = sphere_into_body();
  const mpm::VariantInfo& ref = mpm::reference_for(*t_info);
  auto r = mpm::make_variant(ref);
  t->set_up(p.params, p.particles);
  r->set_up(p.params, p.particles);
  const int steps = 30;
  for (int s = 0; s < steps; ++s) {
    t->step();
    r->step();
  }
  mpm::Particles<double> a, b;
  t->read_particles(a);
  r->read_particles(b);
  const double tol = mpm::tolerance_for(*t_info);
  EXPECT_LE(mpm::compare_particles(a, b).max(), 20 * tol);
  const mpm::RigidBodyState &x = t->bodies().body[0], &y = r->bodies().body[0];
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(x.c[k], y.c[k], 20 * tol) << "centre " << k;
    EXPECT_NEAR(x.v[k], y.v[k], 20 * tol * 2.0) << "velocity " << k;
    EXPECT_NEAR(x.w[k], y.w[k], 20 * tol * 3.0) << "angular velocity " << k;
  }
}

TEST_P(RigidCoupling, ThreadCountInvariant) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (t_info->order == mpm::kCompactOrder) GTEST_SKIP() << "the compact kernel does not couple free bodies";
  const mpm_test::MovingBody p = sphere_into_body();
  mpm::RigidBodyState one, two;
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    auto v = mpm::make_variant(*t_info);
    v->set_up(p.params, p.particles);
    for (int s = 0; s < 10; ++s) v->step();
    (threads == 1 ? one : two) = v->bodies().body[0];
  }
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(one.c[k], two.c[k]);
    EXPECT_EQ(one.v[k], two.v[k]);
    EXPECT_EQ(one.w[k], two.w[k]);
  }
}

TEST_P(RigidCoupling, StateResetsAtSetUp) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (t_info->order == mpm::kCompactOrder) GTEST_SKIP() << "the compact kernel does not couple free bodies";
  const mpm_test::MovingBody p = sphere_into_body();
  t->set_up(p.params, p.particles);
  for (int s = 0; s < 5; ++s) t->step();
  const mpm::RigidBodyState first = t->bodies().body[0];
  t->set_up(p.params, p.particles);
  for (int s = 0; s < 5; ++s) t->step();
  const mpm::RigidBodyState& again = t->bodies().body[0];
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(first.c[k], again.c[k]);
    EXPECT_EQ(first.v[k], again.v[k]);
  }
  EXPECT_EQ(first.t, again.t);
}

INSTANTIATE_TEST_SUITE_P(AllVariants, RigidCoupling, testing::ValuesIn(mpm_test::all_variant_names()),
                         mpm_test::param_name);

// A 0.5 kg box (10 x 5 x 10 cm) dropped from 1 cm onto a sand bed 8 cm deep on a slip floor
// comes to rest on the sand and stays there: over the last 0.1 s its speed stays under
// 1 cm/s and it moves less than 1 mm, its bottom above the sand's bottom.
TEST(RigidCouplingScene, BoxComesToRestOnSand) {
  MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS();
  const mpm::VariantInfo* v = mpm::find_variant("avx2-mls");
  ASSERT_NE(v, nullptr);
  if (!mpm::available(*v)) GTEST_SKIP() << "processor lacks AVX2";
  mpm::SimParams p = mpm_test::small_params();
  p.dx = 0.02;
  p.dt = 2e-4;
  p.domain.size = {0.4, 0.32, 0.4};
  p.effects.gravity = true;
  p.effects.boundary = mpm::Boundary::slip;
  p.gravity = {0, -9.8, 0};
  p.E = 3.5e5;
  p.nu = 0.3;
  p.material.model = mpm::Model::sand;
  mpm::LatticeSpec s;
  s.cell_lo = {3, 3, 3};  // the slip band is 3 cells: the bed's bottom at y = 0.06
  s.cell_hi = {17, 7, 17};
  s.per_axis = 2;
  s.density = 1600;
  s.arrangement = mpm::Arrangement::jittered;
  const mpm::Particles<double> ps = mpm::make_lattice(s, p.dx);
  const double top = 7 * p.dx, bottom = 3 * p.dx;
  mpm::Collider c;
  c.shape = mpm::Shape::box;
  c.half = {0.05, 0.025, 0.05};
  c.center = {0.2, top + 0.025 + 0.01, 0.2};
  c.surface = mpm::Surface::slip;
  c.friction = 0.5;
  c.mass = 0.5;
  p.effects.colliders = {c};
  auto t = mpm::make_variant(*v);
  t->set_up(p, ps);
  const int steps = 2000, last = 500;  // 0.4 s; the last 0.1 s
  double vmax = 0, y_at = 0;
  for (int k = 1; k <= steps; ++k) {
    t->step();
    const mpm::RigidBodyState& b = t->bodies().body[0];
    if (k == steps - last) y_at = b.c[1];
    if (k > steps - last) vmax = std::max(vmax, std::hypot(b.v[0], b.v[1], b.v[2]));
  }
  const mpm::RigidBodyState& b = t->bodies().body[0];
  std::printf("  box on sand: rests at bottom y = %.4f m (sand top %.3f), |v| <= %.2e m/s over the last 0.1 s, moved %.2e m\n",
              b.c[1] - c.half[1], top, vmax, std::fabs(b.c[1] - y_at));
  EXPECT_LT(vmax, 0.01);
  EXPECT_LT(std::fabs(b.c[1] - y_at), 1e-3);
  EXPECT_GT(b.c[1] - c.half[1], bottom + 0.01) << "the box sank through the bed";
  EXPECT_LT(b.c[1] - c.half[1], top + 0.005) << "the box floats above the sand";
}

}  // namespace
