// What P2G must conserve, for every registered variant, read back through the interface:
// mass (exactly, where the weights are exact in binary), linear momentum, and angular
// momentum for both schemes; and what G2P must reproduce: an affine grid velocity field,
// exactly (v_p and C_p). A variant that drops a term, misplaces a node or mixes up a
// transpose fails one of these.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "mpm/grid.hpp"
#include "mpm/harness/verify.hpp"
#include "test_util.hpp"

namespace {

using mpm_test::small_lattice;
using mpm_test::small_params;

class Conservation : public testing::TestWithParam<std::string> {};

double tolerance(const mpm::VariantInfo& v) { return v.precision == mpm::Precision::f64 ? 1e-11 : 2e-5; }

struct Totals {
  double mass = 0, p[3] = {0, 0, 0}, L[3] = {0, 0, 0}, scale_p = 0, scale_L = 0;
};

using mpm_test::grid_totals;

// Particle totals: sum m_p, sum m_p v_p, and the APIC angular momentum
// sum x_p x m_p v_p + m_p eps : B_p^T, with B_p = C_p D_p (test_util.hpp's affine_moment:
// D = dx^2/4 quadratic, dx^2/3 cubic, the compact kernel's per-particle M_p; docs/design.md
// §2 identity). PIC carries no affine part (its P2G treats C_p as 0), so its particles'
// angular momentum is sum x_p x m_p v_p alone.
Totals particle_totals(const mpm::Particles<double>& ps, double dx, const mpm::VariantInfo& info) {
  Totals t;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double m = ps.mass()[i];
    const double x[3] = {ps.x(0)[i], ps.x(1)[i], ps.x(2)[i]};
    const double v[3] = {ps.v(0)[i], ps.v(1)[i], ps.v(2)[i]};
    const mpm::Mat3<double> B = mpm_test::affine_moment(info, ps, i, dx);
    t.mass += m;
    for (int a = 0; a < 3; ++a) t.p[a] += m * v[a];
    t.L[0] += m * (x[1] * v[2] - x[2] * v[1]) + m * (B(2, 1) - B(1, 2));
    t.L[1] += m * (x[2] * v[0] - x[0] * v[2]) + m * (B(0, 2) - B(2, 0));
    t.L[2] += m * (x[0] * v[1] - x[1] * v[0]) + m * (B(1, 0) - B(0, 1));
    t.scale_p += m * std::hypot(v[0], v[1], v[2]);
    t.scale_L += m * std::hypot(x[0], x[1], x[2]) * std::hypot(v[0], v[1], v[2]) + m * dx * dx / 4 * 3 * 2.0;
  }
  return t;
}

// Mass is conserved exactly when weights and masses are exact in binary: lattice particles
// at (cell + 1/4 or 3/4) dx with dx = 1/16 give weights 9/32, 11/16, 1/32 per axis. Cubic
// weights carry a 1/6 and are not exact: to rounding there.
TEST_P(Conservation, MassExactOnLattice) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const mpm::SimParams p = small_params();
  mpm::Particles<double> ps = mpm::make_lattice(small_lattice(mpm::Arrangement::lattice), p.dx);
  for (std::size_t i = 0; i < ps.size(); ++i) ps.mass()[i] = 0.5;
  t->set_up(p, ps);
  t->p2g();
  mpm::DenseGrid<double> g;
  t->read_grid(g);
  if (t_info->order == 2)
    EXPECT_EQ(grid_totals(g, p.dx).mass, 0.5 * double(ps.size()));
  else
    EXPECT_NEAR(grid_totals(g, p.dx).mass, 0.5 * double(ps.size()), tolerance(*t_info) * 0.5 * double(ps.size()));
}

// Random particles with random v, C and a symmetric F (so that the linear-elastic
// Kirchhoff stress is symmetric and exerts no net torque): P2G must carry mass, linear
// and angular momentum to the grid unchanged, the stress contributions summing to zero
// (over the average of the grids, for the compact kernel's pair).
TEST_P(Conservation, MomentumLinearAndAngular) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const mpm::SimParams p = small_params();
  mpm::Particles<double> ps = mpm::make_lattice(small_lattice(mpm::Arrangement::shuffled), p.dx);
  mpm::randomize_state(ps, 11, 1.0, 3.0, 0.0);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.05, 0.05);
  for (std::size_t i = 0; i < ps.size(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = r; c < 3; ++c) {
        const double g = u(rng);
        ps.F(r, c)[i] += g;
        if (c != r) ps.F(c, r)[i] += g;
      }
  t->set_up(p, ps);
  t->p2g();
  // The average over the variant's grids (the compact kernel's two; one grid of them alone
  // is off by its first moment, tests/test_compact.cpp).
  mpm_test::GridTotals tg;
  for (int k = 0; k < t->grid_count(); ++k) {
    mpm::DenseGrid<double> g;
    t->read_grid_of(k, g);
    const mpm_test::GridTotals one = grid_totals(g, p.dx, 0.5 * k, 1.0 / t->grid_count());
    tg.mass += one.mass;
    for (int a = 0; a < 3; ++a) {
      tg.p[a] += one.p[a];
      tg.L[a] += one.L[a];
    }
  }
  const Totals tp = particle_totals(ps, p.dx, *t_info);
  const double tol = tolerance(*t_info);
  EXPECT_NEAR(tg.mass, tp.mass, tol * tp.mass);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(tg.p[a], tp.p[a], tol * tp.scale_p) << "linear momentum, axis " << a;
    EXPECT_NEAR(tg.L[a], tp.L[a], tol * tp.scale_L) << "angular momentum, axis " << a;
  }
}

// Grid velocity v_i = b + A x_i: G2P must return v_p = b + A x_p and C_p = A exactly (to
// rounding), since quadratic and cubic B-splines reproduce linear fields and D_p is exact
// (the compact kernel's pair of grids too: write_grid fills grid B from A, exactly for
// this field, and its C_p at the gather is B_p M_p^-1 there, test_util.hpp);
// and the F update must use that A: F_p <- (I + dt A) F_p in every scheme (sum v_i gradN_i^T
// = A). PIC keeps C_p = 0. PolyPIC's higher modes of an affine field are 0, so it is MLS.
TEST_P(Conservation, AffineFieldReproducedByG2P) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const mpm::SimParams p = small_params();
  mpm::Particles<double> ps = mpm::make_lattice(small_lattice(mpm::Arrangement::shuffled), p.dx);
  mpm::randomize_state(ps, 12, 0.0, 0.0, 0.05);
  t->set_up(p, ps);
  mpm::DenseGrid<double> g;
  t->read_grid(g);
  const double b[3] = {0.3, -0.2, 0.1};
  const double A[3][3] = {{0.5, -1.0, 0.25}, {2.0, 0.1, -0.3}, {-0.7, 0.4, 1.5}};
  mpm_test::fill_affine(g, p.dx, b, A);
  t->write_grid(g);
  t->g2p();
  mpm::Particles<double> out;
  t->read_particles(out);
  const double tol = tolerance(*t_info) * 10;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x0[3] = {ps.x(0)[i], ps.x(1)[i], ps.x(2)[i]};
    const mpm::Mat3<double> C = mpm_test::gradient_at_gather(*t_info, out, i, x0, p.dx);
    double vp[3];
    for (int r = 0; r < 3; ++r) {
      vp[r] = b[r] + A[r][0] * ps.x(0)[i] + A[r][1] * ps.x(1)[i] + A[r][2] * ps.x(2)[i];
      ASSERT_NEAR(out.v(r)[i], vp[r], tol) << "v_p, particle " << i;
      ASSERT_NEAR(out.x(r)[i], ps.x(r)[i] + p.dt * vp[r], tol) << "advection, particle " << i;
      for (int c = 0; c < 3; ++c) {
        ASSERT_NEAR(C(r, c), t_info->scheme == mpm::Scheme::pic ? 0.0 : A[r][c], tol * 10)
            << "C_p(" << r << "," << c << "), particle " << i;
        double Fn = ps.F(r, c)[i];
        for (int k = 0; k < 3; ++k) Fn += p.dt * A[r][k] * ps.F(k, c)[i];
        ASSERT_NEAR(out.F(r, c)[i], Fn, tol) << "F_p(" << r << "," << c << "), particle " << i;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(AllVariants, Conservation, testing::ValuesIn(mpm_test::all_variant_names()),
                         mpm_test::param_name);

}  // namespace
