// CPIC, the compatibility rule near rigid surfaces (mpm/physics/cpic.hpp):
//   CpicCoupling.*          every variant, on a free cpic sphere driven into an elastic body:
//                           momentum balanced to rounding (the variants without the CPIC path
//                           refuse the scene with std::invalid_argument), agreement with the
//                           reference of its scheme, the same bits at 1 and 2 threads, and
//                           the path's share reported
//   CpicScene.ThinPlate*    a plate a third of a cell thick pushed through an elastic block:
//                           with cpic no particle ends behind it; without, many do (the test
//                           tests something)
//   CpicColours.*           the colour rule on the shapes: sides, the band, an arc's edges
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "mpm/physics/cpic.hpp"
#include "mpm/transfer.hpp"
#include "test_util.hpp"

namespace {

// tests/test_rigid.cpp's scene with the sphere on the CPIC path: an 8^3-cell elastic body
// (4,096 particles) and a free sphere of 0.1 kg driven into it at 2 m/s, spinning, gravity on.
mpm_test::MovingBody cpic_sphere_into_body(mpm::Surface surface = mpm::Surface::slip) {
  return mpm_test::sphere_into_body(surface, true);
}

class CpicCoupling : public testing::TestWithParam<std::string> {};

// Whether the variant takes the CPIC path; a variant that does not must refuse the scene.
bool takes_cpic(mpm::Transfer& t, const mpm_test::MovingBody& p) {
  t.set_up(p.params, p.particles);
  if (t.cpic_stats()) return true;
  EXPECT_THROW(t.step(), std::invalid_argument) << "a variant without the CPIC path should refuse a cpic collider";
  return false;
}

TEST_P(CpicCoupling, MomentumBalance) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (mpm::Surface surface : {mpm::Surface::slip, mpm::Surface::sticky}) {
    const mpm_test::MovingBody p = cpic_sphere_into_body(surface);
    if (!takes_cpic(*t, p)) return;
    t->set_up(p.params, p.particles);
    const int steps = 40;
    for (int s = 0; s < steps; ++s) t->step();
    ASSERT_EQ(t->bodies().body.size(), 1u);
    const mpm::RigidBodyState& b = t->bodies().body[0];
    const mpm::Collider& c = p.params.effects.colliders[0];
    const mpm_test::MomentumCheck mc = mpm_test::body_momentum_balance(p, *t, steps);
    const double tol = (t_info->precision == mpm::Precision::f64 ? 1e-12 : 5e-6) * mc.scale;
    EXPECT_LE(mc.worst, tol) << "momentum not balanced, surface " << mpm::to_string(surface);
    // The test tests something: the material pushed the sphere back and turned it, and the
    // pairs went through the rule.
    EXPECT_GT(b.v[0] - c.velocity[0], 0.4) << "the sphere felt nothing";
    EXPECT_GT(std::fabs(b.w[2] - c.angular_velocity[2]), 1e-3) << "no torque on the sphere";
    const mpm::CpicStats& st = *t->cpic_stats();
    EXPECT_GT(st.pairs, 0u) << "no incompatible pair in the last step";
    EXPECT_GT(st.on_path, 0u);
    if (t_info->order == 2) {  // (the cubic kernel's band, 4 dx, reaches every particle of this small body)
      EXPECT_LT(st.on_path, st.units) << "every " << st.unit << " on the CPIC path: the choice chose nothing";
    }
  }
}

TEST_P(CpicCoupling, AgreesWithReference) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const mpm_test::MovingBody p = cpic_sphere_into_body();
  if (!takes_cpic(*t, p)) return;
  mpm_test::expect_body_scene_agrees(*t, *t_info, p);
}

TEST_P(CpicCoupling, ThreadCountInvariant) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const mpm_test::MovingBody p = cpic_sphere_into_body();
  if (!takes_cpic(*t, p)) return;
  mpm_test::expect_body_thread_invariant(*t_info, p);
}

INSTANTIATE_TEST_SUITE_P(AllVariants, CpicCoupling, testing::ValuesIn(mpm_test::all_variant_names()),
                         mpm_test::param_name);

// A plate dx / 3 thick, wider than the block, moving at +x through an elastic block
// (12 x 8 x 8 cells, 8 particles a cell, no gravity, E soft enough to be pushed): after
// `steps` steps, the particles that lie behind the plate's back face within its extent.
struct PlateRun {
  int behind = 0;
  double plate_x = 0.0;
};
PlateRun push_plate(const char* variant, bool cpic, int steps) {
  mpm_test::MovingBody p;
  p.params = mpm_test::small_params();
  p.params.domain.size = {2.0, 2.0, 2.0};
  p.params.effects.gravity = false;
  const double dx = p.params.dx;
  mpm::LatticeSpec s = mpm_test::small_lattice(mpm::Arrangement::jittered);
  s.cell_lo = {10, 12, 12};
  s.cell_hi = {22, 20, 20};
  p.particles = mpm::make_lattice(s, dx);
  mpm::Collider c;
  c.shape = mpm::Shape::box;
  c.half = {dx / 6, 6 * dx, 6 * dx};
  const double x0 = 12.3 * dx;  // two cells into the block: its material starts on both sides
  c.center = {x0, 16 * dx, 16 * dx};
  const double speed = 0.15 * dx / p.params.dt;  // 0.15 cells a step
  c.velocity = {speed, 0.0, 0.0};
  c.surface = mpm::Surface::slip;
  c.cpic = cpic;
  p.params.effects.colliders = {c};
  auto t = mpm::make_variant(*mpm::find_variant(variant));
  t->set_up(p.params, p.particles);
  // Which particles start in front of the plate (past its front face; the few inside it are
  // left out: inside a box is a side of its own).
  std::vector<bool> front(p.particles.size());
  for (std::size_t i = 0; i < p.particles.size(); ++i) front[i] = p.particles.x(0)[i] > x0 + c.half[0];
  for (int k = 0; k < steps; ++k) t->step();
  mpm::Particles<double> out;
  t->read_particles(out);
  PlateRun r;
  r.plate_x = x0 + speed * steps * p.params.dt;
  for (std::size_t i = 0; i < out.size(); ++i) {
    const bool inside_extent = std::fabs(out.x(1)[i] - c.center[1]) < c.half[1] && std::fabs(out.x(2)[i] - c.center[2]) < c.half[2];
    if (front[i] && inside_extent && out.x(0)[i] < r.plate_x - c.half[0]) ++r.behind;
  }
  return r;
}

TEST(CpicScene, ThinPlateLetsNoParticleThrough) {
  const int steps = 40;  // the plate moves 6 cells
  for (const char* v : {"ref-mls", "avx2-mls"}) {
    if (!mpm::find_variant(v) || !mpm::available(*mpm::find_variant(v))) continue;
    const PlateRun with = push_plate(v, true, steps), without = push_plate(v, false, steps);
    EXPECT_EQ(with.behind, 0) << v << ": particles passed through the plate with cpic";
    EXPECT_GT(without.behind, 100) << v << ": the plate stopped the material without cpic too (the test tests nothing)";
    std::printf("[ thin plate ] %s: %d particles behind it without cpic, %d with\n", v, without.behind, with.behind);
  }
}

TEST(CpicColours, SidesBandAndArcEdges) {
  mpm::SimParams p = mpm_test::small_params();
  const double dx = p.dx;
  mpm::Collider arc;
  arc.shape = mpm::Shape::arc;
  arc.center = {0.5, 0.5, 0.5};
  arc.radius = 0.2;
  arc.thickness = 0.3 * dx;
  arc.width = 0.1;
  arc.arc = {0.0, 3.14159265358979 / 2};  // a quarter, from local +x to +y
  arc.cpic = true;
  mpm::Collider box;
  box.shape = mpm::Shape::box;
  box.center = {1.2, 0.5, 0.5};
  box.half = {0.1, 0.1, 0.1};
  box.cpic = true;
  p.effects.colliders = {arc, box};
  const mpm::CpicSet<double> s = mpm::cpic_at<double>(p, 0.0, nullptr);
  ASSERT_EQ(s.surfaces.size(), 2u);
  EXPECT_DOUBLE_EQ(s.band_d, 3 * dx);
  const auto at = [&](double x, double y, double z, double (*n)[3] = nullptr) {
    const double q[3] = {x, y, z};
    return mpm::cpic_colour(s, 3u, q, n);
  };
  // The arc at 45 degrees: just outside and just inside its centre line, near, other sides.
  const double c45 = std::sqrt(0.5);
  double n[mpm::kMaxCpic][3];
  const mpm::CpicColour out = at(0.5 + (0.2 + dx) * c45, 0.5 + (0.2 + dx) * c45, 0.5, n);
  const mpm::CpicColour in = at(0.5 + (0.2 - dx) * c45, 0.5 + (0.2 - dx) * c45, 0.5);
  EXPECT_TRUE(out.near & 1u);
  EXPECT_TRUE(in.near & 1u);
  EXPECT_TRUE(out.side & 1u);
  EXPECT_FALSE(in.side & 1u);
  EXPECT_TRUE(mpm::incompatible(out, in));
  EXPECT_NEAR(n[0][0], c45, 1e-12);  // toward the outer point's side
  EXPECT_NEAR(n[0][1], c45, 1e-12);
  // Beyond the band, past the arc's angular end, or past its width: near nothing.
  EXPECT_FALSE(at(0.5 + (0.2 + 4 * dx) * c45, 0.5 + (0.2 + 4 * dx) * c45, 0.5).near & 1u);
  EXPECT_FALSE(at(0.5 - 0.2 * c45, 0.5 - 0.2 * c45, 0.5).near & 1u);  // at 225 degrees
  EXPECT_FALSE(at(0.5 + 0.2 * c45, 0.5 + 0.2 * c45, 0.5 + 0.06).near & 1u);
  // A point on the far side of the arc's ends sees no surface: compatible with both.
  EXPECT_FALSE(mpm::incompatible(at(0.5 - 0.2 * c45, 0.5 - 0.2 * c45, 0.5), in));
  // The box: inside is near, its side the inside; outside within the band, near.
  const mpm::CpicColour bin = at(1.2, 0.5, 0.5), bout = at(1.3 + dx, 0.5, 0.5), bfar = at(1.3 + 4 * dx, 0.5, 0.5);
  EXPECT_TRUE(bin.near & 2u);
  EXPECT_FALSE(bin.side & 2u);
  EXPECT_TRUE(bout.near & 2u);
  EXPECT_TRUE(bout.side & 2u);
  EXPECT_FALSE(bfar.near & 2u);
  EXPECT_TRUE(mpm::incompatible(bin, bout));
  EXPECT_FALSE(mpm::incompatible(bin, bfar));
}

}  // namespace
