// Shared by the tests: the registry as test parameters, so that a new variant is covered by
// every parameterized test without editing any of them.
#pragma once

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <string>
#include <vector>

#include "mpm/grid.hpp"
#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "mpm/harness/scene.hpp"
#include "mpm/particles.hpp"
#include "mpm/physics/compact_kernel.hpp"
#include "mpm/transfer.hpp"

namespace mpm_test {

inline std::vector<std::string> all_variant_names() {
  std::vector<std::string> names;
  for (const mpm::VariantInfo* v : mpm::variants()) names.push_back(v->name);
  return names;
}

inline std::string param_name(const testing::TestParamInfo<std::string>& info) {
  std::string s = info.param;
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

// Creates the variant, or skips the test on a processor without its instruction set.
#define MPM_MAKE_OR_SKIP(var, name)                                                    \
  const mpm::VariantInfo* var##_info = mpm::find_variant(name);                        \
  ASSERT_NE(var##_info, nullptr);                                                      \
  if (!mpm::available(*var##_info)) GTEST_SKIP() << name << ": processor lacks its ISA"; \
  auto var = mpm::make_variant(*var##_info)

// Long numerical runs (hundreds of steps, checking drift or energy, not memory) run in the
// release suite only: their code paths are the short tests' paths, which the sanitizer
// build runs, and under the sanitizers these two alone took 340 core-seconds of CI.
#if defined(__SANITIZE_ADDRESS__)
#define MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS() \
  GTEST_SKIP() << "a long numerical run: checked in the release suite (tests/test_util.hpp)"
#else
#define MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS() static_cast<void>(0)
#endif

// B_p = C_p D_p, the affine moment of particle i's velocity field, whose antisymmetric
// part is its share of the angular momentum (m_p eps : B_p^T): D_p = dx^2/4 I (quadratic),
// dx^2/3 I (cubic), the compact kernel's per-particle M_p at the particle's position
// (physics/compact_kernel.hpp). PIC carries no affine part: zero.
inline mpm::Mat3<double> affine_moment(const mpm::VariantInfo& v, const mpm::Particles<double>& ps, std::size_t i,
                                       double dx) {
  mpm::Mat3<double> C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = v.scheme == mpm::Scheme::pic ? 0.0 : ps.C(r, c)[i];
  if (v.order == mpm::kCompactOrder) {
    const double x[3] = {ps.x(0)[i], ps.x(1)[i], ps.x(2)[i]};
    return mpm::compact_b_from_c(C, x, dx, 1 / dx);
  }
  const double D = dx * dx / (v.order == 3 ? 3 : 4);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) *= D;
  return C;
}

// The velocity gradient that G2P used for particle i's F update, from its state `after`
// and its position x_before before the G2P: C_p itself for the B-splines; for the compact
// kernel, which keeps B_p and reports C = B_p M_p^-1 at the current position, B_p
// M_p^-1 at x_before (physics/compact_kernel.hpp).
inline mpm::Mat3<double> gradient_at_gather(const mpm::VariantInfo& v, const mpm::Particles<double>& after, std::size_t i,
                                            const double x_before[3], double dx) {
  mpm::Mat3<double> C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = after.C(r, c)[i];
  if (v.order != mpm::kCompactOrder) return C;
  const mpm::Mat3<double> B = affine_moment(v, after, i, dx);
  mpm::CompactStencil<double> s;
  s.compute(x_before, dx, 1 / dx);
  return mpm::matmul(B, s.m_inv);
}

// A grid's totals: sum m_i, sum (mv)_i, sum x_i x (mv)_i about the origin, with node (i, j, k)
// at (i + offset, j + offset, k + offset) dx (the compact kernel's grid g: offset g / 2),
// each total times `share` (1 / Transfer::grid_count: the grids' average carries the momenta).
struct GridTotals {
  double mass = 0, p[3] = {0, 0, 0}, L[3] = {0, 0, 0};
};
inline GridTotals grid_totals(const mpm::DenseGrid<double>& g, double dx, double offset = 0.0, double share = 1.0) {
  GridTotals t;
  for (int i = g.lo()[0]; i < g.lo()[0] + g.n()[0]; ++i)
    for (int j = g.lo()[1]; j < g.lo()[1] + g.n()[1]; ++j)
      for (int k = g.lo()[2]; k < g.lo()[2] + g.n()[2]; ++k) {
        const double* src = g.node(g.id(i, j, k));
        const double n[4] = {share * src[0], share * src[1], share * src[2], share * src[3]};
        const double x[3] = {(i + offset) * dx, (j + offset) * dx, (k + offset) * dx};
        t.mass += n[3];
        for (int a = 0; a < 3; ++a) t.p[a] += n[a];
        t.L[0] += x[1] * n[2] - x[2] * n[1];
        t.L[1] += x[2] * n[0] - x[0] * n[2];
        t.L[2] += x[0] * n[1] - x[1] * n[0];
      }
  return t;
}

// Sets every node of g to the affine velocity b + A x_i (x_i = (i, j, k) dx) and mass 1, for
// the G2P tests of affine fields.
inline void fill_affine(mpm::DenseGrid<double>& g, double dx, const double (&b)[3], const double (&A)[3][3]) {
  for (int i = g.lo()[0]; i < g.lo()[0] + g.n()[0]; ++i)
    for (int j = g.lo()[1]; j < g.lo()[1] + g.n()[1]; ++j)
      for (int k = g.lo()[2]; k < g.lo()[2] + g.n()[2]; ++k) {
        double* n = g.node(g.id(i, j, k));
        const double x[3] = {i * dx, j * dx, k * dx};
        for (int r = 0; r < 3; ++r) n[r] = b[r] + A[r][0] * x[0] + A[r][1] * x[1] + A[r][2] * x[2];
        n[3] = 1.0;
      }
}

// A small problem on a power-of-two grid spacing, so that lattice positions are exact in
// binary: dx = 1/16, domain [0, 1]^3, particles in cells 4..7 (per axis).
inline mpm::SimParams small_params() {
  mpm::SimParams p = mpm::benchmark_params();
  p.dx = 1.0 / 16.0;
  p.dt = 1e-3;
  p.E = 1e3;
  p.nu = 0.3;
  p.effects = {.gravity = false, .boundary = mpm::Boundary::none};
  p.gravity = {0, 0, 0};
  return p;
}

// Largest difference of two grids' values (momentum or velocity, and mass) over the largest
// value of b.
inline double grid_difference(const mpm::DenseGrid<double>& a, const mpm::DenseGrid<double>& b) {
  double diff = 0, scale = 0;
  for (std::size_t i = 0; i < 4 * a.nodes(); ++i) {
    diff = std::max(diff, std::abs(a.data()[i] - b.data()[i]));
    scale = std::max(scale, std::abs(b.data()[i]));
  }
  return diff / std::max(scale, 1e-30);
}

inline mpm::LatticeSpec small_lattice(mpm::Arrangement a, std::uint64_t seed = 3) {
  mpm::LatticeSpec s;
  s.cell_lo = {4, 4, 4};
  s.cell_hi = {8, 8, 8};
  s.per_axis = 2;
  s.density = 1.0;
  s.arrangement = a;
  s.seed = seed;
  return s;
}

// Every particle moving at v along (1, -1, 0.5), with a shear flow on top (C_01 = 2,
// C_10 = -2: neighbours move apart), so that particles cross block faces every step.
inline void drift_and_shear(mpm::Particles<double>& ps, double v) {
  for (std::size_t i = 0; i < ps.size(); ++i) {
    ps.v(0)[i] = v;
    ps.v(1)[i] = -v;
    ps.v(2)[i] = 0.5 * v;
    ps.C(0, 1)[i] = 2.0;
    ps.C(1, 0)[i] = -2.0;
  }
}

// A body of 8^3 cells moving at `speed` cells per step along (1, -1, 0.5) with a shear
// flow on top, toward the domain's low y face (slip boundary, gravity on): its particles
// cross block faces every step, and pile up against the boundary band.
struct MovingBody {
  mpm::SimParams params;
  mpm::Particles<double> particles;
};

// An 8^3-cell linear-elastic body at rest (4,096 particles, 0.125 kg) falling under gravity,
// no boundary, and a free sphere of 0.1 kg driven into its +x face at 2 m/s, slip with
// friction 0.3 (or sticky). With cpic, the sphere takes CPIC's rule (mpm/physics/cpic.hpp) and
// starts 0.2 dx clear of the body instead of half a cell into it (a particle inside a cpic
// sphere would stay inside).
inline MovingBody sphere_into_body(mpm::Surface surface = mpm::Surface::slip, bool cpic = false) {
  MovingBody p;
  p.params = small_params();
  p.params.domain.size = {2.0, 2.0, 2.0};
  p.params.effects.gravity = true;
  p.params.gravity = {0, -9.8, 0};
  mpm::LatticeSpec s = small_lattice(mpm::Arrangement::jittered);
  s.cell_lo = {10, 12, 10};
  s.cell_hi = {18, 20, 18};
  p.particles = mpm::make_lattice(s, p.params.dx);
  mpm::Collider c;
  c.shape = mpm::Shape::sphere;
  c.radius = 0.15;
  c.center = {18 * p.params.dx + 0.15 + (cpic ? 0.2 : -0.5) * p.params.dx, 16.3 * p.params.dx, 14.2 * p.params.dx};
  c.velocity = {-2.0, 0.0, 0.0};
  c.angular_velocity = {0.0, 0.0, 3.0};
  c.surface = surface;
  c.friction = surface == mpm::Surface::slip ? 0.3 : 0.0;
  c.mass = 0.1;
  c.cpic = cpic;
  p.params.effects.colliders = {c};
  return p;
}

inline std::array<double, 3> material_momentum(const mpm::Particles<double>& ps) {
  std::array<double, 3> m{};
  for (std::size_t i = 0; i < ps.size(); ++i)
    for (int a = 0; a < 3; ++a) m[a] += ps.mass()[i] * ps.v(a)[i];
  return m;
}

inline double total_mass(const mpm::Particles<double>& ps) {
  double m = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) m += ps.mass()[i];
  return m;
}

// Momentum after `steps` steps of t on scene p (its first collider a free body): the largest
// component of (material + body momentum now) - (at the start) - gravity's impulse on both,
// and the scale it is judged by (the body's momentum and gravity's impulse).
struct MomentumCheck {
  double worst = 0.0, scale = 0.0;
};
inline MomentumCheck body_momentum_balance(const MovingBody& p, const mpm::Transfer& t, int steps) {
  mpm::Particles<double> out;
  t.read_particles(out);
  const mpm::RigidBodyState& b = t.bodies().body[0];
  const mpm::Collider& c = p.params.effects.colliders[0];
  const double T = steps * p.params.dt, M = c.mass, m = total_mass(p.particles);
  const std::array<double, 3> p0 = material_momentum(p.particles), p1 = material_momentum(out);
  MomentumCheck r;
  r.scale = M * 2.0 + (M + m) * 9.8 * T;
  for (int a = 0; a < 3; ++a) {
    const double before = p0[a] + M * c.velocity[a], after = p1[a] + M * b.v[a];
    r.worst = std::max(r.worst, std::fabs(after - before - (M + m) * p.params.gravity[a] * T));
  }
  return r;
}

// Runs variant t and the reference of its scheme on scene p for `steps` steps and expects the
// particles and the first free body to agree within 20 times the variant's tolerance.
inline void expect_body_scene_agrees(mpm::Transfer& t, const mpm::VariantInfo& info, const MovingBody& p, int steps = 30) {
  auto r = mpm::make_variant(mpm::reference_for(info));
  t.set_up(p.params, p.particles);
  r->set_up(p.params, p.particles);
  for (int s = 0; s < steps; ++s) {
    t.step();
    r->step();
  }
  mpm::Particles<double> a, b;
  t.read_particles(a);
  r->read_particles(b);
  const double tol = mpm::tolerance_for(info);
  EXPECT_LE(mpm::compare_particles(a, b).max(), 20 * tol);
  const mpm::RigidBodyState &x = t.bodies().body[0], &y = r->bodies().body[0];
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(x.c[k], y.c[k], 20 * tol) << "centre " << k;
    EXPECT_NEAR(x.v[k], y.v[k], 20 * tol * 2.0) << "velocity " << k;
    EXPECT_NEAR(x.w[k], y.w[k], 20 * tol * 3.0) << "angular velocity " << k;
  }
}

// Expects the first free body's state after 10 steps of scene p to be the same bits at 1 and
// 2 threads.
inline void expect_body_thread_invariant(const mpm::VariantInfo& info, const MovingBody& p) {
  mpm::RigidBodyState one, two;
  for (int threads : {1, 2}) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
    auto v = mpm::make_variant(info);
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

inline MovingBody moving_body(double speed_cells) {
  MovingBody p;
  p.params = small_params();
  p.params.domain.size = {2.0, 2.0, 2.0};  // 32 cells
  p.params.effects = {.gravity = true, .boundary = mpm::Boundary::slip};
  p.params.gravity = {0, -9.8, 0};
  mpm::LatticeSpec s = mpm_test::small_lattice(mpm::Arrangement::shuffled);
  s.cell_lo = {6, 5, 6};  // 2 cells above the band of 3 at the low y face
  s.cell_hi = {14, 13, 14};
  p.particles = mpm::make_lattice(s, p.params.dx);
  drift_and_shear(p.particles, speed_cells * p.params.dx / p.params.dt);
  return p;
}

struct Result {
  mpm::Particles<double> particles;
  mpm::DenseGrid<double> grid;  // after the last step's g2p and then a p2g
  mpm::RebinStats stats;
};

// `steps` steps of the variant; then the particles, and the grid of one more sort and P2G.
inline Result run(const char* name, const MovingBody& p, int steps) {
  Result r;
  auto t = mpm::make_variant(*mpm::find_variant(name));
  t->set_up(p.params, p.particles);
  for (int s = 0; s < steps; ++s) t->step();
  t->read_particles(r.particles);
  t->sort();
  t->p2g();
  t->read_grid(r.grid);
  if (t->rebin_stats()) r.stats = *t->rebin_stats();
  return r;
}

}  // namespace mpm_test
