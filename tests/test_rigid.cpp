// Free rigid bodies two-way coupled with the material (mpm/physics/rigid.hpp):
//   MomentumBalance        every variant: a free sphere driven into a falling elastic body;
//                          the material's momentum change plus the body's equals gravity's
//                          impulse on both, to rounding (the compact kernel's two grids
//                          refuse a free body with a clear error)
//   AgreesWithReference    every variant's body and particles against the reference of its
//                          scheme after the same steps
//   ThreadCountInvariant   the body's state bit for bit at 1 and 2 threads
//   BoxComesToRestOnSand   a box dropped on a sand bed stops, stays, and does not sink through
//   SlopeHoldsAboveTheCoulombLimit  a box on a tilted elastic slab stays above the friction
//                          limit (below it, it should slide at the Coulomb acceleration and
//                          ploughs instead: DISABLED_, a known limitation, see there); with
//                          CPIC on the box it slides (slowly, see there) and holds (Cpic*)
//   StateResetsAtSetUp     a second set_up starts the body from the scene again
//   RigidShapes            the arc's inside and normals; a kinematic child's pose and velocity
//   ChildLegMomentumBalance  a free box paddled by a turning arc leg: momentum kept to rounding
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <string>

#include "mpm/harness/compare.hpp"
#include "mpm/physics/colliders.hpp"
#include "mpm/harness/verify.hpp"
#include "mpm/transfer.hpp"
#include "test_util.hpp"

namespace {

using mpm_test::material_momentum;
using mpm_test::sphere_into_body;
using mpm_test::total_mass;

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
    ASSERT_EQ(t->bodies().body.size(), 1u);
    const mpm::RigidBodyState& b = t->bodies().body[0];
    const mpm::Collider& c = p.params.effects.colliders[0];
    const double T = steps * p.params.dt;
    const mpm_test::MomentumCheck mc = mpm_test::body_momentum_balance(p, *t, steps);
    const double tol = (t_info->precision == mpm::Precision::f64 ? 1e-12 : 2e-6) * mc.scale;
    EXPECT_LE(mc.worst, tol) << "momentum not balanced, surface " << mpm::to_string(surface);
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
  mpm_test::expect_body_scene_agrees(*t, *t_info, sphere_into_body());
}

TEST_P(RigidCoupling, ThreadCountInvariant) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (t_info->order == mpm::kCompactOrder) GTEST_SKIP() << "the compact kernel does not couple free bodies";
  mpm_test::expect_body_thread_invariant(*t_info, sphere_into_body());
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

// The arc (a curved plate): which points are inside, and the normal of the nearest face,
// through the sticky rule (a node inside takes the collider's velocity) and the slip rule.
TEST(RigidShapes, ArcInsideAndNormals) {
  mpm::Collider a;
  a.shape = mpm::Shape::arc;
  a.center = {0, 0, 0};
  a.radius = 1.0;
  a.thickness = 0.1;
  a.width = 0.4;
  a.arc = {0.0, 3.14159265358979 / 2};  // the quarter from +x to +y
  a.velocity = {0, 0, 0};
  a.surface = mpm::Surface::sticky;
  const mpm::ColliderSet<double> set = mpm::poses_at<double>({a}, 0.0);
  ASSERT_EQ(set.arcs.size(), 1u);
  const auto inside = [&](double x, double y, double z) {
    double v[3] = {1, 1, 1};
    const double p[3] = {x, y, z};
    mpm::apply_arc<mpm::Surface::sticky>(set.arcs[0], p, v);
    return v[0] == 0 && v[1] == 0 && v[2] == 0;
  };
  const double c = std::cos(0.6), sn = std::sin(0.6);
  EXPECT_TRUE(inside(c, sn, 0));                 // on the centre line
  EXPECT_TRUE(inside(1.04 * c, 1.04 * sn, 0.19));  // near the outer face and an edge
  EXPECT_FALSE(inside(1.06 * c, 1.06 * sn, 0));  // outside the thickness
  EXPECT_FALSE(inside(c, sn, 0.21));             // beyond the width
  EXPECT_FALSE(inside(std::cos(-0.1), std::sin(-0.1), 0));  // past the end at angle 0
  EXPECT_FALSE(inside(std::cos(1.7), std::sin(1.7), 0));    // past the end at pi / 2
  EXPECT_FALSE(inside(0, 0, 0));                 // the axis
  // Slip: a node moving into the outer face loses its inward radial part only.
  const mpm::ColliderSet<double> slip = [&] {
    mpm::Collider b = a;
    b.surface = mpm::Surface::slip;
    return mpm::poses_at<double>({b}, 0.0);
  }();
  double v[3] = {-c, -sn, 0.5};  // radially inward, and along the axis
  const double x[3] = {1.04 * c, 1.04 * sn, 0};
  mpm::apply_arc<mpm::Surface::slip>(slip.arcs[0], x, v);
  EXPECT_NEAR(v[0], 0, 1e-12);
  EXPECT_NEAR(v[1], 0, 1e-12);
  EXPECT_NEAR(v[2], 0.5, 1e-12);
  // Near the end at angle 0 (inside, 0.01 from the end face): the end face's normal (0, -1, 0).
  double u[3] = {0, 1, 0};
  const double y[3] = {1.0, 0.01, 0};
  mpm::apply_arc<mpm::Surface::slip>(slip.arcs[0], y, u);
  EXPECT_NEAR(u[1], 0, 1e-12) << "moving into the end face";
}

// A kinematic child's pose and velocity: its hip on the parent, turning about hip_axis at
// motor_speed, on top of the parent's translation and spin.
TEST(RigidShapes, ChildFollowsItsParent) {
  mpm::Collider body;
  body.shape = mpm::Shape::box;
  body.center = {0.5, 0.5, 0.5};
  body.half = {0.1, 0.02, 0.05};
  body.mass = 0.085;
  mpm::Collider leg;
  leg.shape = mpm::Shape::box;
  leg.half = {0.005, 0.02, 0.005};
  leg.parent = 0;
  leg.center = {0.05, -0.02, 0.05};  // the hip, in the body's frame
  leg.hip_axis = {0, 0, 1};
  leg.motor_speed = 10.0;
  leg.phase = 0.3;
  leg.offset = {0, -0.02, 0};
  const std::vector<mpm::Collider> cols = {body, leg};
  mpm::RigidBodies bodies;
  bodies.reset(cols);
  mpm::RigidBodyState& b = bodies.body[0];
  b.v = {0.2, -0.1, 0.0};
  b.w = {0.0, 0.0, 1.5};
  const double t = 0.05;
  const mpm::ColliderSet<double> set = mpm::poses_at<double>(cols, t, &bodies);
  ASSERT_EQ(set.boxes.size(), 2u);
  EXPECT_EQ(set.order[1].body, 0) << "the leg's impulses go to its parent";
  const double ang = 0.3 + 10.0 * t;
  const double h[3] = {0.55, 0.48, 0.55};
  const double c[3] = {h[0] + 0.02 * std::sin(ang), h[1] - 0.02 * std::cos(ang), h[2]};
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(set.boxes[1].body.c[a], c[a], 1e-12) << a;
  EXPECT_NEAR(set.boxes[1].R[0][0], std::cos(ang), 1e-12);
  EXPECT_NEAR(set.boxes[1].R[1][0], std::sin(ang), 1e-12);
  // The velocity at a point x of the leg: v_p + w_p x (x - c_p) + w_leg x (x - h).
  const double x[3] = {c[0] + 0.003, c[1] + 0.01, c[2]};
  double vc[3];
  mpm::body_velocity(set.boxes[1].body, x, vc);
  const double rp[2] = {x[0] - 0.5, x[1] - 0.5}, rh[2] = {x[0] - h[0], x[1] - h[1]};
  EXPECT_NEAR(vc[0], 0.2 - 1.5 * rp[1] - 10.0 * rh[1], 1e-12);
  EXPECT_NEAR(vc[1], -0.1 + 1.5 * rp[0] + 10.0 * rh[0], 1e-12);
  EXPECT_NEAR(vc[2], 0.0, 1e-12);
}

// A free box with a turning leg (a child) paddling in a block of material, gravity off: the
// leg's reactions move the box, and the total momentum stays what it was, to rounding.
TEST(RigidCouplingScene, ChildLegMomentumBalance) {
  for (const char* name : {"ref-mls", "avx2-mls"}) {
    const mpm::VariantInfo* v = mpm::find_variant(name);
    ASSERT_NE(v, nullptr);
    if (!mpm::available(*v)) continue;
    mpm_test::MovingBody p = sphere_into_body();
    p.params.effects.gravity = false;
    mpm::Collider body;
    body.shape = mpm::Shape::box;
    body.half = {0.1, 0.04, 0.1};
    body.center = {14 * p.params.dx, 20 * p.params.dx + 0.06, 14 * p.params.dx};
    body.mass = 0.05;
    mpm::Collider leg;
    leg.shape = mpm::Shape::arc;
    leg.parent = 0;
    leg.center = {0.0, -0.04, 0.0};
    leg.radius = 0.08;
    leg.thickness = 0.04;
    leg.width = 0.1;
    leg.arc = {-1.2, 1.2};
    leg.offset = {-0.08, 0.0, 0.0};
    leg.hip_axis = {0, 0, 1};
    leg.motor_speed = -20.0;
    leg.surface = mpm::Surface::sticky;
    p.params.effects.colliders = {body, leg};
    auto t = mpm::make_variant(*v);
    t->set_up(p.params, p.particles);
    for (int s = 0; s < 40; ++s) t->step();
    mpm::Particles<double> out;
    t->read_particles(out);
    const mpm::RigidBodyState& b = t->bodies().body[0];
    const std::array<double, 3> p1 = material_momentum(out);
    double worst = 0, moved = 0;
    for (int a = 0; a < 3; ++a) {
      worst = std::max(worst, std::fabs(p1[a] + b.mass * b.v[a]));
      moved = std::max(moved, std::fabs(b.v[a]));
    }
    const double scale = total_mass(out) * 20.0 * 0.08;  // the leg's tip speed times the material's mass
    EXPECT_LE(worst, (v->precision == mpm::Precision::f64 ? 1e-12 : 2e-6) * scale) << name;
    EXPECT_GT(moved, 1e-3) << name << ": the leg did not move the body";
    std::printf("  %s: a paddling leg moved the box to %.3f m/s; momentum off by %.1e of %.2e\n", name, moved, worst, scale);
  }
}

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

// A box on a slope with friction: a stiff elastic slab held by a sticky floor, gravity tilted
// by theta (tan theta = 0.3), the box's surface slip with Coulomb friction mu, measured
// between t = 0.05 and 0.15 s. Returns the box's downslope acceleration. cpic: the box takes
// CPIC's compatibility rule (mpm/physics/cpic.hpp).
double slope_acceleration(double mu, bool cpic = false) {
  const mpm::VariantInfo* v = mpm::find_variant("avx2-mls");
  if (!v || !mpm::available(*v)) v = mpm::find_variant("scalar-mls");
  const double theta = std::atan(0.3), g = 9.8;
  mpm::SimParams p = mpm_test::small_params();
  p.dx = 0.02;
  p.dt = 2e-4;
  p.domain.size = {0.6, 0.3, 0.3};
  p.effects.gravity = true;
  p.effects.boundary = mpm::Boundary::sticky;
  p.gravity = {g * std::sin(theta), -g * std::cos(theta), 0};
  p.E = 1e6;
  p.nu = 0.3;
  mpm::LatticeSpec s;
  s.cell_lo = {0, 0, 0};  // the slab fills the floor, 3 cells of it in the sticky band
  s.cell_hi = {30, 6, 15};
  s.per_axis = 2;
  s.density = 1000;
  const mpm::Particles<double> ps = mpm::make_lattice(s, p.dx);
  mpm::Collider c;
  c.shape = mpm::Shape::box;
  c.half = {0.04, 0.02, 0.04};
  c.center = {0.2, 6 * p.dx + 0.02, 0.15};
  c.surface = mpm::Surface::slip;
  c.friction = mu;
  c.mass = 0.3;
  c.cpic = cpic;
  p.effects.colliders = {c};
  auto t = mpm::make_variant(*v);
  t->set_up(p, ps);
  double v0 = 0;
  for (int k = 1; k <= 750; ++k) {
    t->step();
    if (k == 250) v0 = t->bodies().body[0].v[0];
  }
  const double a = (t->bodies().body[0].v[0] - v0) / 0.1;
  std::printf("  slope tan = 0.3, mu = %.1f, cpic %s: downslope acceleration %.3f m/s^2 (Coulomb %.3f, frictionless %.3f)\n", mu,
              cpic ? "on" : "off", a,
              std::max(g * (std::sin(theta) - mu * std::cos(theta)), 0.0), g * std::sin(theta));
  return a;
}

// Above the friction limit (mu = 0.6 > tan theta) the box stays.
TEST(RigidCouplingScene, SlopeHoldsAboveTheCoulombLimit) {
  MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS();
  EXPECT_LT(std::fabs(slope_acceleration(0.6)), 0.1 * 9.8 * std::sin(std::atan(0.3)));
}

// Below it (mu = 0.1) it should slide at g (sin theta - mu cos theta) = 1.88 m/s^2. It does
// not: 0.01 m/s^2 measured. Disabled as a known limitation of the node rule, not of the
// friction: the slab's mass reaches nodes up to 1.5 dx above its surface, inside the box,
// and those within a cell of the box's leading face take that face's normal (the nearest
// face), so every step the box must push that layer of material ahead of it, a force of order
// m v / dt that dwarfs friction. A free body on a deformable surface ploughs instead of
// sliding. CPIC's coloured distance field (docs/design.md §13, issue 23's part 2) is the fix
// to try: a node takes the body's rule only from the side its particles are on.
TEST(RigidCouplingScene, DISABLED_SlopeSlidesAtTheCoulombAcceleration) {
  const double theta = std::atan(0.3), mu = 0.1, coulomb = 9.8 * (std::sin(theta) - mu * std::cos(theta));
  EXPECT_NEAR(slope_acceleration(mu), coulomb, 0.25 * coulomb);
}
// With CPIC on the box (mpm/physics/cpic.hpp) the slab's mass no longer reaches the nodes inside
// it: the box slides below the limit and holds above it. It slides slowly: measured 0.33 m/s^2
// at mu = 0.1 against Coulomb's 1.88 (and 1.78 at mu = 0 against 2.82). Two causes, measured
// with mu in 0, 0.05, 0.1, 0.2 (results/ROBOT.md, "CPIC"): a drag of about 1 m/s^2 that does not
// depend on mu (the top particle layer's shear stress reaches the body through the dropped
// P2G pairs), and a friction about 1.6 times mu's (the normal impulses summed per particle,
// clipped at zero, overcount the support). Asserted: it slides, and it holds.
TEST(RigidCouplingScene, CpicSlopeSlidesBelowTheCoulombLimit) {
  MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS();
  const double theta = std::atan(0.3), mu = 0.1, coulomb = 9.8 * (std::sin(theta) - mu * std::cos(theta));
  const double a = slope_acceleration(mu, true);
  EXPECT_GT(a, 0.1 * coulomb) << "the box ploughs (without CPIC: 0.01 m/s^2)";
  EXPECT_LT(a, coulomb);
}
TEST(RigidCouplingScene, CpicSlopeHoldsAboveTheCoulombLimit) {
  MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS();
  EXPECT_LT(std::fabs(slope_acceleration(0.6, true)), 0.1 * 9.8 * std::sin(std::atan(0.3)));
}

}  // namespace
