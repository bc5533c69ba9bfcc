// Hard cases (the stability issue): every available variant against the reference of its
// scheme and against its own invariants. Each test says what can go wrong and why the case
// catches it.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/verify.hpp"
#include "test_util.hpp"

namespace {

using mpm_test::small_params;

class Stability : public testing::TestWithParam<std::string> {};

// Runs `steps` steps of the variant and of its reference; returns both final states.
struct Pair {
  mpm::Particles<double> mine, ref;
};
Pair run_both(const mpm::VariantInfo& v, const mpm::SimParams& p, const mpm::Particles<double>& ps, int steps) {
  auto run = [&](const mpm::VariantInfo& info) {
    auto t = mpm::make_variant(info);
    t->set_up(p, ps);
    for (int s = 0; s < steps; ++s) t->step();
    mpm::Particles<double> out;
    t->read_particles(out);
    return out;
  };
  return {run(v), run(mpm::reference_for(v))};
}

mpm::Particles<double> particles_at(const std::vector<std::array<double, 3>>& xs, double dx) {
  mpm::Particles<double> ps(xs.size());
  for (std::size_t i = 0; i < xs.size(); ++i) {
    for (int a = 0; a < 3; ++a) ps.x(a)[i] = xs[i][a];
    ps.F(0, 0)[i] = ps.F(1, 1)[i] = ps.F(2, 2)[i] = 1.0;
    ps.volume()[i] = dx * dx * dx / 8;
    ps.mass()[i] = 400 * ps.volume()[i];
  }
  return ps;
}

// 1. On nodes and cell faces: fx exactly 0.5 (base = floor(X - 0.5) is exact) and just
// under 1.5 (float rounding may pick the next base). A variant that computes the base
// differently (truncation, a different shift) puts the particle one node off and fails;
// the weights are continuous across the switch, so a legitimate rounding flip agrees.
//
// A real instability of APIC + gradN shows here, kept as such: a particle at fx = 0.5 + e
// gives its farthest node the mass w m = e^2 m / 2 but the force Sf gradN ~ e, so that node's
// velocity is ~ 1 / e, and its term v_i gradN_i^T in the F update is O(1) however small e
// is. Float and double round e differently, so APIC's F and C differ by about 1e-2 after two
// steps at dx = 1/125 (where x / dx is inexact); MLS, whose stress goes through N_i, stays at
// 1e-6. The tolerance for APIC there is 5e-2, and the state must stay finite.
TEST_P(Stability, NodesAndFacesPickTheSameStencil) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (double dx : {1.0 / 16.0, 1.0 / 125.0}) {
    mpm::SimParams p = small_params();
    p.dx = dx;
    std::vector<std::array<double, 3>> xs;
    const int i0 = dx > 0.05 ? 4 : 20;  // cells well inside the unit domain
    for (int i = i0; i < i0 + 4; ++i)
      for (double f : {0.5, 1.0, std::nextafter(1.5, 0.0), 1.5 - 1e-7, 0.75})
        xs.push_back({(i + f) * dx, (i + 1.0 - f + 0.5) * dx, (i + f) * dx});
    mpm::Particles<double> ps = particles_at(xs, dx);
    mpm::randomize_state(ps, 3, 0.1, 1.0, 0.02);
    const Pair r = run_both(*t_info, p, ps, 2);
    const bool inexact_apic = mpm::uses_grad_n(t_info->scheme) && t_info->order == 2 && dx < 0.05 &&
                              t_info->precision == mpm::Precision::f32;
    const double tol = inexact_apic ? 5e-2 : mpm::tolerance_for(*t_info);
    EXPECT_FALSE(mpm::find_bad_particle(r.mine, p.domain));
    EXPECT_LE(mpm::compare_particles(r.mine, r.ref).max(), tol) << "dx " << dx;
  }
}

// 2. A domain that is not at the origin. Negative coordinates catch truncation instead of
// floor (wrong base for X < 0). A far offset (1e3 cells) shows what float keeps there: X
// has 24 bits, so at X ~ 1e3 the in-cell position fx is known to about 6e-5, i.e. 4 to 5
// significant digits. Measured deviation of the float variants from the double reference
// after 3 steps: about 1e-5 at -40 cells, 2e-4 at 1e3 cells; tolerances 1e-4 and 2e-3.
TEST_P(Stability, OffsetDomains) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (double offset_cells : {-40.0, 1000.0}) {
    mpm::SimParams p = small_params();
    p.effects = {.gravity = true, .boundary = mpm::Boundary::slip};
    p.gravity = {0, -9.8, 0};
    const double o = offset_cells * p.dx;
    p.domain.origin = {o, o, o};
    p.domain.size = {0.75, 0.75, 0.75};
    mpm::LatticeSpec spec = mpm_test::small_lattice(mpm::Arrangement::shuffled, 5);
    for (int a = 0; a < 3; ++a) {
      spec.cell_lo[a] += int(offset_cells);
      spec.cell_hi[a] += int(offset_cells);
    }
    mpm::Particles<double> ps = mpm::make_lattice(spec, p.dx);
    mpm::randomize_state(ps, 6, 0.2, 1.0, 0.02);
    const Pair r = run_both(*t_info, p, ps, 3);
    const double d = mpm::compare_particles(r.mine, r.ref).max();
    const double tol = t_info->precision == mpm::Precision::f64 ? 1e-12 : (offset_cells > 100 ? 2e-3 : 1e-4);
    EXPECT_LE(d, tol) << "offset " << offset_cells << " cells";
    RecordProperty("deviation_offset_" + std::to_string(int(offset_cells)), std::to_string(d));
  }
}

// 20 particles within 0.3 to 2 cells of each face (transverse coordinates in [lo, hi)),
// each group thrown at its own wall at 20 m/s; F = I, C = 0.
mpm::Particles<double> thrown_at_walls(double dx, double lo, double hi) {
  std::vector<std::array<double, 3>> xs;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> near(0.3 * dx, 2 * dx), mid(lo, hi);
  for (int face = 0; face < 6; ++face)
    for (int k = 0; k < 20; ++k) {
      std::array<double, 3> x = {mid(rng), mid(rng), mid(rng)};
      x[face / 2] = face % 2 ? 1.0 - near(rng) : near(rng);
      xs.push_back(x);
    }
  mpm::Particles<double> ps = particles_at(xs, dx);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const int face = int(i / 20);
    ps.v(face / 2)[i] = face % 2 ? 20.0 : -20.0;  // towards its wall
  }
  return ps;
}

// 3. Particles within 2 cells of every face, thrown at the walls at 20 m/s, with a slip and
// a sticky boundary: no particle may leave the domain over 200 steps (0.4 of the domain
// without a wall); the boundary band of 3 cells must stop them.
TEST_P(Stability, WallsHoldFastParticles) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (mpm::Boundary b : {mpm::Boundary::slip, mpm::Boundary::sticky}) {
    mpm::SimParams p = small_params();
    p.dt = 1e-4;
    p.effects = {.gravity = false, .boundary = b};
    t->set_up(p, thrown_at_walls(p.dx, 0.2, 0.8));
    mpm::Particles<double> out;
    for (int s = 0; s < 200; ++s) {
      t->step();
      t->read_particles(out);
      auto bad = mpm::find_bad_particle(out, p.domain);
      ASSERT_FALSE(bad) << mpm::to_string(b) << ", step " << s + 1 << ": particle " << bad->index << ": " << bad->what;
    }
  }
}

// 8. The same throw with boundary `none`: nothing acts on the particles (no wall, no
// gravity, F = I so no stress), so they must fly freely, each group's velocity field
// uniform: v stays 20 m/s towards the wall and x = x0 + n dt v, to rounding, for 8 steps
// that take the nearest ones to 0.04 dx from the face. Their stencils reach a node into
// the grid padding, where a variant that applies a piece of the wall band anyway, or
// loses or mixes up the padding nodes' mass or momentum, changes the velocity (and the
// sanitizer build catches an access past the padding). The transverse coordinates stay in
// the middle quarter of the domain so that no two faces' particles share a node (their
// velocities would mix there).
TEST_P(Stability, NoBoundaryFastParticlesFlyFreely) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = small_params();
  p.dt = 1e-4;
  p.effects = {.gravity = false, .boundary = mpm::Boundary::none};
  const mpm::Particles<double> ps = thrown_at_walls(p.dx, 0.375, 0.625);
  t->set_up(p, ps);
  const bool f64 = t_info->precision == mpm::Precision::f64;
  // Measured: v within 1.1e-13 m/s (double) and 9.5e-5 (float; PolyPIC, the others 3e-5) of
  // 20 m/s, x within 4e-17 and 2.4e-7 (a few float ulps of x ~ 1) of free flight.
  const double tol_v = f64 ? 1e-10 : 1e-3, tol_x = f64 ? 1e-12 : 2e-6;
  const int steps = 8;
  mpm::Particles<double> out;
  for (int s = 1; s <= steps; ++s) {
    t->step();
    t->read_particles(out);
    auto bad = mpm::find_bad_particle(out, p.domain);
    ASSERT_FALSE(bad) << "step " << s << ": particle " << bad->index << ": " << bad->what;
  }
  // The largest deviation from free flight, of v and of x, and where it is (particle, axis).
  struct Worst {
    double d = 0;
    std::size_t i = 0;
    int a = 0;
  } wv, wx;
  for (std::size_t i = 0; i < ps.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      const double dv = std::abs(out.v(a)[i] - ps.v(a)[i]);
      const double dx = std::abs(out.x(a)[i] - (ps.x(a)[i] + steps * p.dt * ps.v(a)[i]));
      if (dv > wv.d) wv = {dv, i, a};
      if (dx > wx.d) wx = {dx, i, a};
    }
  EXPECT_LE(wv.d, tol_v) << "particle " << wv.i << " (face " << wv.i / 20 << "): v" << wv.a << " = "
                         << out.v(wv.a)[wv.i] << ", thrown with " << ps.v(wv.a)[wv.i];
  EXPECT_LE(wx.d, tol_x) << "particle " << wx.i << " (face " << wx.i / 20 << "): x" << wx.a << " = "
                         << out.x(wx.a)[wx.i] << ", free flight " << ps.x(wx.a)[wx.i] + steps * p.dt * ps.v(wx.a)[wx.i];
  char buf[2][32];
  std::snprintf(buf[0], sizeof buf[0], "%.3g", wv.d);
  std::snprintf(buf[1], sizeof buf[1], "%.3g", wx.d);
  RecordProperty("free_flight_deviation_v", buf[0]);
  RecordProperty("free_flight_deviation_x", buf[1]);
}

// 5. A stiff material (E = 1e6) in float at a stable dt (a quarter of dx / c): the total
// energy, kinetic + linear-elastic, may not grow over 1000 steps by more than 1 % of its
// start value. An unstable update, or float round-off accumulating into F, makes it grow.
double energy(const mpm::Particles<double>& ps, const mpm::SimParams& p) {
  double e = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    double eps[3][3], tr = 0, ee = 0;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) eps[r][c] = 0.5 * (ps.F(r, c)[i] + ps.F(c, r)[i]) - (r == c ? 1.0 : 0.0);
    for (int r = 0; r < 3; ++r) {
      tr += eps[r][r];
      for (int c = 0; c < 3; ++c) ee += eps[r][c] * eps[r][c];
    }
    const double v2 = ps.v(0)[i] * ps.v(0)[i] + ps.v(1)[i] * ps.v(1)[i] + ps.v(2)[i] * ps.v(2)[i];
    e += 0.5 * ps.mass()[i] * v2 + ps.volume()[i] * (p.mu() * ee + 0.5 * p.lambda() * tr * tr);
  }
  return e;
}

TEST_P(Stability, StiffMaterialEnergyBounded) {
  MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS();
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = small_params();
  p.E = 1e6;
  const double c = std::sqrt((p.lambda() + 2 * p.mu()) / 400.0);
  p.dt = 0.25 * p.dx / c;
  mpm::LatticeSpec spec = mpm_test::small_lattice(mpm::Arrangement::lattice);
  spec.density = 400;
  mpm::Particles<double> ps = mpm::make_lattice(spec, p.dx);
  mpm::randomize_state(ps, 4, 0.5, 0.0, 0.0);  // a random velocity field, stress-free start
  const double e0 = energy(ps, p);
  t->set_up(p, ps);
  mpm::Particles<double> out;
  double emax = e0;
  for (int s = 0; s < 1000; ++s) {
    t->step();
    if (s % 50 == 49) {
      t->read_particles(out);
      emax = std::max(emax, energy(out, p));
    }
  }
  EXPECT_LE(emax, 1.01 * e0) << "energy grew from " << e0 << " to " << emax;
}

// 6. Extreme compression (J = 0.001) and an inverted F (J < 0) under linear elasticity:
// the model is not physical there but must stay finite, and every variant must give the
// reference's answer (a variant that clamps, or divides by J, would differ).
TEST_P(Stability, CompressedAndInvertedF) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = small_params();
  mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::shuffled), p.dx);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double s = i % 2 ? 0.1 : -1.0;  // J = 1e-3, or one axis inverted
    ps.F(0, 0)[i] = s;
    ps.F(1, 1)[i] = i % 2 ? 0.1 : 1.0;
    ps.F(2, 2)[i] = i % 2 ? 0.1 : 1.0;
  }
  // The body (density 1) flies apart at ~50 m/s: dt = 1e-3 is already 1.4x the CFL estimate
  // dx / (|v| + c), past the compact kernel's stable step (about 0.6 CFL, docs/design.md
  // §8), where it leaves the domain in the third step; it runs at 0.4x that dt.
  if (t_info->order == mpm::kCompactOrder) p.dt *= 0.4;
  const Pair r = run_both(*t_info, p, ps, 3);
  const auto bad = mpm::find_bad_particle(r.mine, p.domain);
  EXPECT_FALSE(bad) << (bad ? bad->what : "");
  EXPECT_LE(mpm::compare_particles(r.mine, r.ref).max(), mpm::tolerance_for(*t_info));
}

// 7. One particle in free fall, no stress: the transfers must be exact for a uniform field,
// so v_n = n g dt and x_n = x_0 + g dt^2 n (n + 1) / 2 (symplectic Euler), to rounding.
// A variant that loses mass normalization or mixes in the affine term fails.
TEST_P(Stability, SingleParticleFreeFall) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = small_params();
  p.dt = 1e-3;
  p.E = 0;
  p.effects = {.gravity = true, .boundary = mpm::Boundary::none};
  p.gravity = {0, -9.8, 0};
  mpm::Particles<double> ps = particles_at({{0.51, 0.83, 0.47}}, p.dx);
  t->set_up(p, ps);
  const int n = 40;
  for (int s = 0; s < n; ++s) t->step();
  mpm::Particles<double> out;
  t->read_particles(out);
  const double tol = t_info->precision == mpm::Precision::f64 ? 1e-12 : 2e-6;
  EXPECT_NEAR(out.v(1)[0], -9.8 * p.dt * n, tol * 10);
  EXPECT_NEAR(out.x(1)[0], 0.83 - 9.8 * p.dt * p.dt * n * (n + 1) / 2, tol);
  EXPECT_NEAR(out.x(0)[0], 0.51, tol);
  EXPECT_NEAR(out.C(1, 1)[0], 0.0, 1e3 * tol);
}

// 9. Crowded and empty: 64 particles in one cell and occupied blocks separated by empty
// ones. Catches bins that overflow, empty blocks that are skipped wrongly or arenas that are
// not cleared between blocks.
TEST_P(Stability, CrowdedCellAndEmptyBlocks) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = small_params();
  std::vector<std::array<double, 3>> xs;
  for (int k = 0; k < 64; ++k) xs.push_back({(5 + (k % 4 + 0.5) / 4) * p.dx, (5 + (k / 4 % 4 + 0.5) / 4) * p.dx, (5 + (k / 16 + 0.5) / 4) * p.dx});
  for (int k = 0; k < 8; ++k) xs.push_back({11.3 * p.dx + k * 0.01, 4.5 * p.dx, 13.2 * p.dx});  // a lone cluster far away
  mpm::Particles<double> ps = particles_at(xs, p.dx);
  mpm::randomize_state(ps, 8, 0.3, 1.0, 0.02);
  const Pair r = run_both(*t_info, p, ps, 4);
  EXPECT_LE(mpm::compare_particles(r.mine, r.ref).max(), mpm::tolerance_for(*t_info));
}

// 10. A stress-free body (E = 0) in rigid rotation: APIC, MLS and PolyPIC transfers
// conserve angular momentum; over 100 steps the total L_z = sum m (x v_y - y v_x) +
// m (B10 - B01) (B = C D_p, test_util.hpp's affine_moment) must stay within 1e-4 (float) /
// 1e-10 (double) of its start. PIC-style damping of the affine part, or an inconsistent
// D_p, makes it decay: PIC itself (C_p = 0) must lose at least 5 % (measured: it keeps 2e-6 of
// L_z after 100 steps, float and double alike: this small body is almost all surface).
TEST_P(Stability, RigidRotationKeepsAngularMomentum) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = small_params();
  p.E = 0;
  p.dt = 1e-3;
  mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::jittered), p.dx);
  const double w = 2.0, cx = 0.375, cy = 0.375;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    ps.v(0)[i] = -w * (ps.x(1)[i] - cy);
    ps.v(1)[i] = w * (ps.x(0)[i] - cx);
    ps.C(0, 1)[i] = -w;
    ps.C(1, 0)[i] = w;
  }
  auto Lz = [&](const mpm::Particles<double>& q) {
    double L = 0;
    for (std::size_t i = 0; i < q.size(); ++i) {
      const mpm::Mat3<double> B = mpm_test::affine_moment(*t_info, q, i, p.dx);  // PIC: 0
      L += q.mass()[i] * ((q.x(0)[i] - cx) * q.v(1)[i] - (q.x(1)[i] - cy) * q.v(0)[i]) +
           q.mass()[i] * (B(1, 0) - B(0, 1));
    }
    return L;
  };
  const double L0 = Lz(ps);
  t->set_up(p, ps);
  for (int s = 0; s < 100; ++s) t->step();
  mpm::Particles<double> out;
  t->read_particles(out);
  RecordProperty("angular_momentum_kept", std::to_string(Lz(out) / L0));
  if (t_info->scheme == mpm::Scheme::pic) {
    EXPECT_LT(Lz(out) / L0, 0.95) << "PIC should lose angular momentum";
    return;
  }
  const double tol = t_info->precision == mpm::Precision::f64 ? 1e-10 : 1e-4;
  EXPECT_NEAR(Lz(out) / L0, 1.0, tol);
}

// 11. A long run: the benchmark scene at 4^3 cells for 500 steps. Float variants may drift
// from the double reference (the scene falls onto a slip floor and settles); measured:
// about 4e-5 relative after 500 steps; the bound is 1e-3. A variant with a small systematic
// error (a missing term, a wrong constant) drifts far more. PolyPIC damps less and
// amplifies rounding more (a 1e-7 perturbation grows 1650x here in ref-polypic, 20x in
// ref-mls): float PolyPIC ends 5.6e-3 from its reference; its bound is 1e-2.
TEST_P(Stability, LongRunStaysNearReference) {
  MPM_SKIP_LONG_NUMERICS_UNDER_SANITIZERS();
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = mpm::benchmark_params(4);
  p.effects.boundary = mpm::Boundary::slip;
  p.dt = 1e-3;
  mpm::Particles<double> ps = mpm::make_lattice(mpm::benchmark_lattice(4, mpm::Arrangement::shuffled), p.dx);
  const Pair r = run_both(*t_info, p, ps, 500);
  EXPECT_FALSE(mpm::find_bad_particle(r.mine, p.domain));
  const double d = mpm::compare_particles(r.mine, r.ref).max();
  const double tol = t_info->precision == mpm::Precision::f64 ? 1e-10 : t_info->scheme == mpm::Scheme::polypic ? 1e-2 : 1e-3;
  EXPECT_LE(d, tol);
  RecordProperty("deviation_500_steps", std::to_string(d));
}

INSTANTIATE_TEST_SUITE_P(AllVariants, Stability, testing::ValuesIn(mpm_test::all_variant_names()), mpm_test::param_name);

}  // namespace
