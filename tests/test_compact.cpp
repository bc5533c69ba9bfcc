// The compact kernel of CK-MPM (kernels/mpm/physics/compact_kernel.hpp, docs/design.md §8):
// the weights' properties, the pair of grids' moments (the first cancels, the second is the
// per-particle M_p and is not diagonal), and what P2G and G2P on both grids must conserve
// and reproduce, read through the interface's read_grid_of for every compact-kernel variant
// (each against the closed forms, not against another variant).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "mpm/harness/scene.hpp"
#include "mpm/layouts/scalar_dense_ck.hpp"
#include "mpm/transfer.hpp"
#include "test_util.hpp"

namespace {

double s_of(double f) { return std::sin(2 * std::numbers::pi * f) / (2 * std::numbers::pi); }

// w(d) = 1 - |d| + sin(2 pi |d|) / (2 pi): the two weights of a cell are w(f) and w(1 - f).
TEST(CompactKernel, WeightsArePositiveC2AndAPartitionOfUnity) {
  const double kernel_at_zero = 1.0;
  for (int n = 0; n <= 1000; ++n) {
    const double f = n / 1000.0 * (1 - 1e-12);
    mpm::CompactStencil<double> s;
    const double x[3] = {3 + f, 5 + f, 7 + f};
    s.compute(x, 1.0, 1.0);
    const double w0 = s.w[0][0][0], w1 = s.w[0][0][1];
    ASSERT_NEAR(w0 + w1, 1.0, 1e-15) << "f = " << f;
    ASSERT_GE(w0, -1e-16);  // 1 - f + s(f) rounds to -6e-17 as f -> 1
    ASSERT_GE(w1, -1e-16);
    ASSERT_NEAR(w1, 1 - (1 - f) + s_of(1 - f), 1e-15) << "w1(f) = w(1 - f)";
  }
  // Value, slope and curvature of w at |d| = 1 vanish; slope and curvature at d = 0 too.
  const auto w = [](double d) { return 1 - std::fabs(d) + s_of(std::fabs(d)); };
  const double h = 1e-4;
  EXPECT_EQ(w(0.0), kernel_at_zero);
  EXPECT_NEAR(w(1.0), 0.0, 1e-16);
  EXPECT_NEAR((w(1.0) - w(1.0 - h)) / h, 0.0, 1e-6);
  EXPECT_NEAR((w(h) - w(0.0)) / h, 0.0, 1e-6);
  EXPECT_NEAR((w(1.0) - 2 * w(1.0 - h) + w(1.0 - 2 * h)) / (h * h), 0.0, 1e-2);
  EXPECT_NEAR((w(2 * h) - 2 * w(h) + w(0.0)) / (h * h), 0.0, 1e-2);
}

// sum_i N_i d_i over one grid is -s(f) dx per axis (not zero); over the pair it cancels.
// M_p = 1/2 sum_grids sum_i N_i d_i d_i^T: diagonal within [0.1079, 0.125] dx^2, off-diagonal
// s(f_a) s(f_b) dx^2 (one grid's first moments multiplied: not zero), M_p M_p^-1 = I.
TEST(CompactKernel, PairCancelsTheFirstMomentAndMpIsFullAndInvertible) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  const double dx = 0.125;
  double largest_off_diagonal = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double x[3] = {u(rng) * dx, u(rng) * dx, u(rng) * dx};
    mpm::CompactStencil<double> s;
    s.compute(x, dx, 1 / dx);
    double first[3] = {0, 0, 0}, single[3] = {0, 0, 0}, M[3][3] = {};
    mpm::for_each_compact_node(s, dx, [&](int g, int, int, int, double N, const double d[3]) {
      for (int a = 0; a < 3; ++a) {
        first[a] += 0.5 * N * d[a];
        if (g == 0) single[a] += N * d[a];
        for (int b = 0; b < 3; ++b) M[a][b] += 0.5 * N * d[a] * d[b];
      }
    });
    for (int a = 0; a < 3; ++a) {
      ASSERT_NEAR(first[a], 0.0, 1e-15) << "the pair's first moment";
      ASSERT_NEAR(single[a], -s_of(s.fx[0][a]) * dx, 1e-15) << "grid A's first moment";
      ASSERT_GE(M[a][a], 0.1079 * dx * dx);
      ASSERT_LE(M[a][a], 0.125 * dx * dx * (1 + 1e-12));
      for (int b = 0; b < 3; ++b) {
        ASSERT_NEAR(s.M(a, b), M[a][b], 1e-16) << "M_p as compute() forms it";
        if (a != b) {
          ASSERT_NEAR(M[a][b], s_of(s.fx[0][a]) * s_of(s.fx[0][b]) * dx * dx, 1e-16);
          largest_off_diagonal = std::max(largest_off_diagonal, std::fabs(M[a][b]) / (dx * dx));
        }
        double I = 0;
        for (int c = 0; c < 3; ++c) I += s.M(a, c) * s.m_inv(c, b);
        ASSERT_NEAR(I, a == b ? 1.0 : 0.0, 1e-12);
      }
    }
  }
  EXPECT_GT(largest_off_diagonal, 0.02) << "M_p is not diagonal";
}

std::vector<std::string> compact_variant_names() {
  std::vector<std::string> names;
  for (const mpm::VariantInfo* v : mpm::variants())
    if (v->order == mpm::kCompactOrder) names.push_back(v->name);
  return names;
}

class CompactVariant : public testing::TestWithParam<std::string> {
 protected:
  // Relative tolerances of the checks below: double to rounding, float to its 24 bits.
  double tol(const mpm::VariantInfo& v, double f64, double f32) const {
    return v.precision == mpm::Precision::f64 ? f64 : f32;
  }
};

struct Scene {
  mpm::SimParams params;
  mpm::Particles<double> particles;
};

// Random particles with random v, C and a symmetric F (a symmetric linear-elastic stress
// exerts no net torque), E large enough that the stress term is not negligible.
Scene random_scene() {
  Scene s;
  s.params = mpm_test::small_params();
  s.params.E = 1e4;
  s.particles = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::jittered), s.params.dx);
  mpm::randomize_state(s.particles, 21, 1.0, 3.0, 0.0);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  for (std::size_t i = 0; i < s.particles.size(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = r; c < 3; ++c) {
        const double g = u(rng);
        s.particles.F(r, c)[i] += g;
        if (c != r) s.particles.F(c, r)[i] += g;
      }
  return s;
}

// P2G: each grid gets the whole mass; the average of the two grids' momenta is the
// particles' momentum and the average of their angular momenta the particles' (x_p x m_p
// v_p + m_p eps : B_p^T), the stress terms summing to zero. One grid's momentum alone is
// off by the affine term times its first moment: a test that read only one grid would fail.
TEST_P(CompactVariant, P2GOnThePairConservesMassAndMomenta) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  ASSERT_EQ(t->grid_count(), 2);
  const Scene sc = random_scene();
  t->set_up(sc.params, sc.particles);
  t->p2g();
  const double dx = sc.params.dx;
  mpm::DenseGrid<double> ga, gb;
  t->read_grid_of(0, ga);
  t->read_grid_of(1, gb);
  EXPECT_THROW(t->read_grid_of(2, ga), std::out_of_range);
  const mpm_test::GridTotals a = mpm_test::grid_totals(ga, dx), b = mpm_test::grid_totals(gb, dx, 0.5);
  double m = 0, p[3] = {0, 0, 0}, L[3] = {0, 0, 0}, scale_p = 0, scale_L = 0;
  for (std::size_t i = 0; i < sc.particles.size(); ++i) {
    const auto& q = sc.particles;
    const double mi = q.mass()[i], x[3] = {q.x(0)[i], q.x(1)[i], q.x(2)[i]}, v[3] = {q.v(0)[i], q.v(1)[i], q.v(2)[i]};
    const mpm::Mat3<double> B = mpm_test::affine_moment(*t_info, q, i, dx);
    m += mi;
    for (int d = 0; d < 3; ++d) p[d] += mi * v[d];
    L[0] += mi * (x[1] * v[2] - x[2] * v[1] + B(2, 1) - B(1, 2));
    L[1] += mi * (x[2] * v[0] - x[0] * v[2] + B(0, 2) - B(2, 0));
    L[2] += mi * (x[0] * v[1] - x[1] * v[0] + B(1, 0) - B(0, 1));
    scale_p += mi * std::hypot(v[0], v[1], v[2]);
    scale_L += mi * std::hypot(x[0], x[1], x[2]) * std::hypot(v[0], v[1], v[2]);
  }
  const double e = tol(*t_info, 1e-11, 2e-5);
  EXPECT_NEAR(a.mass, m, e * m);
  EXPECT_NEAR(b.mass, m, e * m);
  double single_grid_error = 0;
  for (int d = 0; d < 3; ++d) {
    EXPECT_NEAR(0.5 * (a.p[d] + b.p[d]), p[d], e * scale_p) << "axis " << d;
    EXPECT_NEAR(0.5 * (a.L[d] + b.L[d]), L[d], e * scale_L) << "axis " << d;
    single_grid_error = std::max(single_grid_error, std::fabs(a.p[d] - p[d]) / scale_p);
  }
  EXPECT_GT(single_grid_error, 1e-3) << "grid A alone should not carry the particles' momentum";
}

// G2P of an affine field v(x) = b + A x on both grids (write_grid sets grid A's nodes and
// grid B's as its cells' centres, exact for affine fields): v_p = b + A x_p, the F update
// with C_p = A, x advected by v_p; the particle keeps B_p = A M_p(x_p), which read_particles
// reports as C = B_p M_p^-1 at the new position.
TEST_P(CompactVariant, G2PReproducesAnAffineField) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  Scene sc = random_scene();
  t->set_up(sc.params, sc.particles);
  mpm::Particles<double> in;
  t->read_particles(in);  // the state as the variant holds it (a float variant rounds it)
  mpm::DenseGrid<double> g;
  t->read_grid(g);
  const double b[3] = {0.3, -0.2, 0.1};
  const double A[3][3] = {{0.5, -1.0, 0.25}, {2.0, 0.1, -0.3}, {-0.7, 0.4, 1.5}};
  const double dx = sc.params.dx, dt = sc.params.dt;
  mpm_test::fill_affine(g, dx, b, A);
  t->write_grid(g);
  t->g2p();
  mpm::Particles<double> out;
  t->read_particles(out);
  // Scales: |v| ~ 2 m/s, |A| ~ 2 1/s, |F| ~ 1; float keeps about 1e-7 of each.
  const double ev = tol(*t_info, 1e-12, 2e-6), eB = tol(*t_info, 1e-12, 1e-5), eF = tol(*t_info, 1e-12, 1e-6);
  for (std::size_t i = 0; i < in.size(); ++i) {
    const double x0[3] = {in.x(0)[i], in.x(1)[i], in.x(2)[i]};
    mpm::CompactStencil<double> s0;
    s0.compute(x0, dx, 1 / dx);
    const mpm::Mat3<double> B = mpm_test::affine_moment(*t_info, out, i, dx);  // C_out M_p(x_new)
    for (int r = 0; r < 3; ++r) {
      const double vp = b[r] + A[r][0] * x0[0] + A[r][1] * x0[1] + A[r][2] * x0[2];
      ASSERT_NEAR(out.v(r)[i], vp, ev * 2) << "v_p, particle " << i;
      ASSERT_NEAR(out.x(r)[i], x0[r] + dt * vp, ev) << "advection, particle " << i;
      for (int c = 0; c < 3; ++c) {
        const double AM = A[r][0] * s0.M(0, c) + A[r][1] * s0.M(1, c) + A[r][2] * s0.M(2, c);
        ASSERT_NEAR(B(r, c), AM, eB * 2 * dx * dx) << "B_p, particle " << i;
        double F = in.F(r, c)[i];
        for (int q = 0; q < 3; ++q) F += dt * A[r][q] * in.F(q, c)[i];
        ASSERT_NEAR(out.F(r, c)[i], F, eF) << "F_p, particle " << i;
      }
    }
  }
}

// One particle with a stress and C = 0, every model: the pair's second moment of the grid
// momentum, 1/2 sum_grids sum_i (mv)_i d_i^T, is Q_p M_p = -dt V_p tau_p (+ m_p v_p times
// the pair's first moment, which is zero): the stress reaches the grid undistorted by M_p.
TEST_P(CompactVariant, OneParticleStressOfEveryModel) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (mpm::Model m : {mpm::Model::linear, mpm::Model::corotated, mpm::Model::neohookean, mpm::Model::fluid,
                       mpm::Model::snow, mpm::Model::sand}) {
    if (!mpm::model_built(m)) continue;
    SCOPED_TRACE(std::string(mpm::to_string(m)));
    mpm::SimParams p = mpm_test::small_params();
    p.E = 1e4;
    p.material.model = m;
    const double dx = p.dx;
    mpm::Particles<double> one(1);
    const double x[3] = {0.5 + 0.3 * dx, 0.5 + 0.1 * dx, 0.5 + 0.7 * dx};
    const double F[3][3] = {{1.05, 0.02, -0.01}, {0.03, 0.97, 0.015}, {-0.02, 0.01, 0.93}};
    for (int a = 0; a < 3; ++a) {
      one.x(a)[0] = x[a];
      one.v(a)[0] = 0.1 * (a + 1);
    }
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        one.F(r, c)[0] = F[r][c];
        one.C(r, c)[0] = 0;
      }
    one.volume()[0] = dx * dx * dx / 8;
    one.mass()[0] = one.volume()[0] * 400.0;
    one.jp()[0] = 1.0;
    t->set_up(p, one);
    t->p2g();
    double moment[3][3] = {};
    for (int g = 0; g < 2; ++g) {
      mpm::DenseGrid<double> grid;
      t->read_grid_of(g, grid);
      for (int i = grid.lo()[0]; i < grid.lo()[0] + grid.n()[0]; ++i)
        for (int j = grid.lo()[1]; j < grid.lo()[1] + grid.n()[1]; ++j)
          for (int k = grid.lo()[2]; k < grid.lo()[2] + grid.n()[2]; ++k) {
            const double* n = grid.node(grid.id(i, j, k));
            const double d[3] = {(i + 0.5 * g) * dx - x[0], (j + 0.5 * g) * dx - x[1], (k + 0.5 * g) * dx - x[2]};
            for (int r = 0; r < 3; ++r)
              for (int c = 0; c < 3; ++c) moment[r][c] += 0.5 * n[r] * d[c];
          }
    }
    mpm::Mat3<double> Fm;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Fm(r, c) = F[r][c];
    mpm::with_model(m, [&]<mpm::Model Md>() {
      const mpm::StepConstants<double, 2, Md> k(p);
      const mpm::Mat3<double> tau = mpm::kirchhoff<Md>(k.mat, Fm, 1.0);
      double scale = 0;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) scale = std::max(scale, std::fabs(p.dt * one.volume()[0] * tau(r, c)));
      ASSERT_GT(scale, 0.0);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(moment[r][c], -p.dt * one.volume()[0] * tau(r, c), tol(*t_info, 1e-12, 1e-4) * scale) << r << "," << c;
    });
  }
}

// Grid B's scene is grid A's moved by -1/2 dx: a particle at rest on a slip floor sees the
// same floor through both grids (gravity pulls, the floor holds it: vertical speed ~0).
TEST(CompactKernel, StaggeredFrameShiftsTheDomainAndColliders) {
  mpm::SimParams p = mpm_test::small_params();
  p.domain.origin = {0.25, -0.5, 1.0};
  mpm::Collider c;
  c.center = {0.5, 0.5, 0.5};
  p.effects.colliders.push_back(c);
  const mpm::SimParams b = mpm::staggered_frame(p);
  for (int a = 0; a < 3; ++a) {
    EXPECT_DOUBLE_EQ(b.domain.origin[a], p.domain.origin[a] - 0.5 * p.dx);
    EXPECT_DOUBLE_EQ(b.domain.size[a], p.domain.size[a]);
    EXPECT_DOUBLE_EQ(b.effects.colliders[0].center[a], 0.5 - 0.5 * p.dx);
    EXPECT_DOUBLE_EQ(b.effects.colliders[0].normal[a], c.normal[a]);
  }
}

INSTANTIATE_TEST_SUITE_P(Compact, CompactVariant, testing::ValuesIn(compact_variant_names()), mpm_test::param_name);

}  // namespace
