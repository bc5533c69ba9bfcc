// Implicit MLS-MPM (docs/design.md §10-11): the stress differentials, the Hessian action of every
// variant's implicit ops against finite differences of its force and against the double
// reference, its symmetry, and the backward-Euler step (tiny dt against explicit; a stiff
// scene far past the explicit limit stays finite and conserves momentum).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <tbb/global_control.h>

#include "mpm/harness/errors.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/implicit/ops.hpp"
#include "mpm/implicit/solver.hpp"
#include "mpm/implicit/two_level.hpp"
#include "mpm/physics/implicit/stress_derivative.hpp"
#include "mpm/physics/materials/model.hpp"
#include "test_util.hpp"

namespace {

using mpm::Mat3;
using mpm::Model;

Mat3<double> random_F(std::mt19937_64& rng, double amp) {
  std::uniform_real_distribution<double> U(-amp, amp);
  Mat3<double> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = (r == c ? 1.0 : 0.0) + U(rng);
  return F;
}

// dP(F) : dF against the central difference of P, and P F^T against the material's tau.
template <Model Md>
void check_stress_derivative() {
  const mpm::Material<Md, double> mat = mpm::make_material<Md, double>(mpm_test::small_params());
  std::mt19937_64 rng(7);
  for (int t = 0; t < 50; ++t) {
    const Mat3<double> F = random_F(rng, 0.3), dF = random_F(rng, 1.0);
    mpm::ElasticPoint<Md, double> at, plus, minus;
    at.make(mat, F);
    const double h = 1e-5;
    Mat3<double> Fp, Fm;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        Fp(r, c) = F(r, c) + h * dF(r, c);
        Fm(r, c) = F(r, c) - h * dF(r, c);
      }
    plus.make(mat, Fp);
    minus.make(mat, Fm);
    const Mat3<double> A = at.dP(mat, dF);
    const Mat3<double> tau = mat.tau(F);
    const Mat3<double> PFt = mpm::mul_abt(at.P, F);
    double err = 0, scale = 0, terr = 0, tscale = 0;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const double fd = (plus.P(r, c) - minus.P(r, c)) / (2 * h);
        err = std::max(err, std::abs(fd - A(r, c)));
        scale = std::max(scale, std::abs(A(r, c)));
        terr = std::max(terr, std::abs(PFt(r, c) - tau(r, c)));
        tscale = std::max(tscale, std::abs(tau(r, c)));
      }
    EXPECT_LT(err, 1e-6 * scale) << mpm::to_string(Md) << " case " << t;
    EXPECT_LT(terr, 1e-12 * std::max(tscale, mat.mu)) << mpm::to_string(Md) << " case " << t;
    // Energy: P = d psi / dF (directional derivative).
    const double dpsi = (plus.psi - minus.psi) / (2 * h);
    EXPECT_NEAR(dpsi, mpm::implicit_detail::ddot(at.P, dF), 1e-6 * std::max(1.0, std::abs(dpsi)) * mat.mu);
  }
}

TEST(ImplicitStress, LinearDerivative) { check_stress_derivative<Model::linear>(); }
TEST(ImplicitStress, CorotatedDerivative) { check_stress_derivative<Model::corotated>(); }
TEST(ImplicitStress, NeoHookeanDerivative) { check_stress_derivative<Model::neohookean>(); }

// The rotation's derivative where two singular values nearly cancel stays finite.
TEST(ImplicitStress, CorotatedNearSingularIsFinite) {
  {
    const auto mat = mpm::make_material<Model::corotated, double>(mpm_test::small_params());
    for (const Mat3<double>& F : {Mat3<double>::zero(), Mat3<double>::identity()}) {
      Mat3<double> G = F;
      G(2, 2) = -G(2, 2);  // an inverted element with sigma_1 + sigma_2 = 0 (identity case)
      for (const Mat3<double>& H : {F, G}) {
        mpm::ElasticPoint<Model::corotated, double> pt;
        pt.make(mat, H);
        const Mat3<double> A = pt.dP(mat, Mat3<double>::identity());
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) EXPECT_TRUE(std::isfinite(A(r, c)));
      }
    }
  }
}

// Random particles (jittered lattice, random F, v, C) in the small test box.
mpm::Particles<double> random_particles(double f_amp, std::uint64_t seed = 5) {
  mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::jittered, seed), 1.0 / 16.0);
  mpm::randomize_state(ps, seed, 0.5, 2.0, f_amp);
  return ps;
}

std::vector<double> random_vec(std::mt19937_64& rng, std::size_t n, double s) {
  std::uniform_real_distribution<double> U(-s, s);
  std::vector<double> a(n);
  for (double& x : a) x = U(rng);
  return a;
}
double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}
double norm(const std::vector<double>& a) { return std::sqrt(dot(a, a)); }

class ImplicitOpsTest : public testing::TestWithParam<std::tuple<std::string, Model>> {};

// The checks of docs/design.md §10 on every variant with implicit ops and every model with a stress
// differential: the action equals the central difference of the force to O(h^2) (the error
// falls 4x per halving of h; linear: exact to rounding), it is symmetric, positive on random
// directions, and (linear) linear in du. Float variants: against the double reference.
TEST_P(ImplicitOpsTest, ForceDifferential) {
  const auto [variant, model] = GetParam();
  if (!mpm::model_built(model)) GTEST_SKIP() << "model not in this build";
  const mpm::ImplicitInfo* info = mpm::find_implicit(variant);
  ASSERT_NE(info, nullptr);
  if (!mpm::isa_available(info->isa)) GTEST_SKIP() << "no " << mpm::to_string(info->isa);
  mpm::SimParams p = mpm_test::small_params();
  p.material.model = model;
  p.dt = 1e-3;
  const mpm::Particles<double> ps = random_particles(0.2);
  auto ops = mpm::make_implicit(variant);
  auto ref = mpm::make_implicit("ref-mls");
  ops->set_up(p, ps);
  ref->set_up(p, ps);
  const std::size_t na = ops->begin_step();
  ASSERT_EQ(ref->begin_step(), na);
  const std::size_t n = 3 * na;
  std::mt19937_64 rng(11);
  const std::vector<double> v0 = random_vec(rng, n, 0.05 * p.dx / (2 * p.dt));
  const std::vector<double> du = random_vec(rng, n, p.dx / 2);
  std::vector<double> f0(n), fr(n), H(n), Hr(n), fp(n), fm(n), vp(n), vm(n);
  ops->force(v0, f0);
  ref->force(v0, fr);
  ops->hessian_action(du, H);
  ref->hessian_action(du, Hr);
  const bool f32 = info->precision == mpm::Precision::f32;
  // Against the reference.
  double ef = 0, eh = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ef += (f0[i] - fr[i]) * (f0[i] - fr[i]);
    eh += (H[i] - Hr[i]) * (H[i] - Hr[i]);
  }
  EXPECT_LT(std::sqrt(ef) / norm(fr), f32 ? 1e-4 : 1e-14);
  EXPECT_LT(std::sqrt(eh) / norm(Hr), f32 ? 1e-4 : 1e-14);
  // Symmetry and positivity at v0.
  const std::vector<double> a = random_vec(rng, n, 1), b = random_vec(rng, n, 1);
  std::vector<double> Ha(n), Hb(n), Hab(n), ab(n);
  ops->hessian_action(a, Ha);
  ops->hessian_action(b, Hb);
  EXPECT_LT(std::abs(dot(a, Hb) - dot(Ha, b)) / (norm(a) * norm(Hb)), f32 ? 1e-5 : 1e-12);
  EXPECT_GT(dot(a, Ha), 0);
  EXPECT_GT(dot(b, Hb), 0);
  if (model == Model::linear) {
    for (std::size_t i = 0; i < n; ++i) ab[i] = a[i] + 3 * b[i];
    ops->hessian_action(ab, Hab);
    double e = 0;
    for (std::size_t i = 0; i < n; ++i) e += std::pow(Hab[i] - Ha[i] - 3 * Hb[i], 2);
    EXPECT_LT(std::sqrt(e) / norm(Hab), f32 ? 1e-5 : 1e-13);
  }
  if (f32) return;  // float: the finite differences are the reference's to show
  // Finite differences at h and h/2, ..., against H du (the reference in double).
  std::vector<double> errs;
  for (double h : {0.04, 0.02, 0.01, 0.005}) {
    for (std::size_t i = 0; i < n; ++i) {
      vp[i] = v0[i] + h * du[i] / p.dt;
      vm[i] = v0[i] - h * du[i] / p.dt;
    }
    ops->force(vp, fp);
    ops->force(vm, fm);
    double e = 0;
    for (std::size_t i = 0; i < n; ++i) e += std::pow(-(fp[i] - fm[i]) / (2 * h) - Hr[i], 2);
    errs.push_back(std::sqrt(e) / norm(Hr));
  }
  if (model == Model::linear) {
    for (double e : errs) EXPECT_LT(e, 1e-11);
  } else {
    for (std::size_t k = 0; k + 1 < errs.size(); ++k) {
      const double ratio = errs[k] / errs[k + 1];
      EXPECT_GT(ratio, 3.5) << "h = " << 0.04 / (1 << k) << ": errors " << errs[k] << ", " << errs[k + 1];
      EXPECT_LT(ratio, 4.5);
    }
    EXPECT_LT(errs.back(), 1e-3);
  }
}

std::vector<std::tuple<std::string, Model>> ops_cases() {
  std::vector<std::tuple<std::string, Model>> out;
  for (const mpm::ImplicitInfo* v : mpm::implicit_variants())
    for (Model m : {Model::linear, Model::corotated, Model::neohookean}) out.emplace_back(v->name, m);
  return out;
}
INSTANTIATE_TEST_SUITE_P(All, ImplicitOpsTest, testing::ValuesIn(ops_cases()), [](const auto& info) {
  std::string s = std::get<0>(info.param) + "_" + std::string(mpm::to_string(std::get<1>(info.param)));
  for (char& c : s)
    if (c == '-') c = '_';
  return s;
});

// A step with a tiny dt: backward Euler evaluates the stress at F^{n+1}, the explicit step at
// F^n, so one step differs by O(dt^2) (v_BE - v_FE = dt^2 M^-1 H v + ...): at dt = 1e-6 the
// velocities agree to 1e-5 of their size, and a 10x smaller dt brings them 100x closer.
TEST(ImplicitStep, TinyDtMatchesExplicit) {
  for (Model model : {Model::linear, Model::corotated, Model::neohookean}) {
    if (!mpm::model_built(model)) continue;
    double diff[2] = {0, 0}, vs = 0;
    for (int t = 0; t < 2; ++t) {
      mpm::SimParams p = mpm_test::small_params();
      p.material.model = model;
      p.E = 1e4;
      p.dt = t == 0 ? 1e-6 : 1e-7;
      p.gravity = {0, -9.8, 0};
      p.effects.gravity = true;
      const mpm::Particles<double> ps = random_particles(0.05);
      auto ex = mpm::make_variant(*mpm::find_variant("ref-mls"));
      auto im = mpm::make_implicit("ref-mls");
      ex->set_up(p, ps);
      im->set_up(p, ps);
      ex->step();
      mpm::implicit_step(*im, p, mpm::ImplicitSettings{});
      mpm::Particles<double> a, b;
      ex->read_particles(a);
      im->read_particles(b);
      for (std::size_t i = 0; i < a.size(); ++i)
        for (int d = 0; d < 3; ++d) {
          diff[t] = std::max(diff[t], std::abs(a.v(d)[i] - b.v(d)[i]));
          vs = std::max(vs, std::abs(a.v(d)[i]));
          EXPECT_LT(std::abs(a.x(d)[i] - b.x(d)[i]), 1e-3 * p.dt * vs);
        }
    }
    EXPECT_LT(diff[0], 1e-5 * vs) << mpm::to_string(model);
    EXPECT_GT(diff[0] / diff[1], 50.0) << mpm::to_string(model) << ": " << diff[0] << " " << diff[1];
    EXPECT_LT(diff[0] / diff[1], 200.0) << mpm::to_string(model) << ": " << diff[0] << " " << diff[1];
  }
}

// A stiff block (E = 1e6) at 30x the explicit CFL step, no gravity, no boundary, a random
// initial velocity field: backward Euler stays finite, in the domain, and conserves the total
// momentum sum m_p v_p (sum_i f_i = 0 by sum_i N_i (x_i - x_p) = 0; the solver's residual
// is the only source of a change).
// Every variant with implicit ops. The momentum changes by the residual's sum each step. In
// float, with the stopping rule relative to |g_0| and the force evaluated at v - v_ref
// (solver.hpp), measured 6e-5 of sum m |v| after 10 steps (it was 1.9e-3 when the rule was
// relative to |M v*| and the drift was gathered in float); 1e-8 in double with tight
// tolerances.
TEST(ImplicitStep, StiffAt30xStaysFiniteAndConservesMomentum) {
  for (const mpm::ImplicitInfo* info : mpm::implicit_variants()) {
    const char* variant = info->name;
    if (!mpm::isa_available(info->isa)) continue;
    mpm::SimParams p = mpm_test::small_params();
    p.E = 1e6;
    mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::lattice), p.dx);
    const double c = std::sqrt((p.lambda() + 2 * p.mu()) / 400.0);
    p.dt = 30 * p.dx / c;
    // A drift, a shear wave across y and a compression across z.
    for (std::size_t i = 0; i < ps.size(); ++i) {
      ps.v(0)[i] = 0.1 + 0.05 * std::sin(8 * M_PI * ps.x(1)[i]);
      ps.v(1)[i] = -0.02;
      ps.v(2)[i] = 0.05 * std::cos(8 * M_PI * ps.x(2)[i]);
    }
    double m0[3] = {0, 0, 0};
    for (std::size_t i = 0; i < ps.size(); ++i)
      for (int d = 0; d < 3; ++d) m0[d] += ps.mass()[i] * ps.v(d)[i];
    double mscale = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) mscale += ps.mass()[i] * std::hypot(ps.v(0)[i], ps.v(1)[i], ps.v(2)[i]);
    auto im = mpm::make_implicit(variant);
    im->set_up(p, ps);
    const bool f32 = info->precision == mpm::Precision::f32;
    mpm::ImplicitSettings st;  // double: tight, the momentum changes by sum_i g_i, the residual
    if (!f32) {
      st.newton_tol = 1e-10;
      st.cg_tol = 1e-12;
    }
    st.max_cg = 2000;
    for (int s = 0; s < 10; ++s) ASSERT_NO_THROW(mpm::implicit_step(*im, p, st)) << variant << " step " << s;
    mpm::Particles<double> out;
    im->read_particles(out);
    EXPECT_FALSE(mpm::find_bad_particle(out, p.domain).has_value()) << variant;
    double m1[3] = {0, 0, 0};
    for (std::size_t i = 0; i < out.size(); ++i)
      for (int d = 0; d < 3; ++d) m1[d] += out.mass()[i] * out.v(d)[i];
    for (int d = 0; d < 3; ++d) EXPECT_NEAR(m1[d], m0[d], (f32 ? 3e-4 : 1e-8) * mscale) << variant << " axis " << d;
  }
}

// Particles where users put them: exactly on a node, exactly at a cell centre, next to the
// domain's faces (stencils reaching into the padding), several at one point, one alone. Every
// variant's force and Hessian action against the double reference, for every model with a
// stress differential.
TEST(ImplicitOps, HardPositionsMatchTheReference) {
  const double dx = 1.0 / 16.0;
  const std::vector<std::vector<std::array<double, 3>>> sets = {
      {{8 * dx, 8 * dx, 8 * dx}},                                               // on a node, alone
      {{8.5 * dx, 8.5 * dx, 8.5 * dx}},                                         // a cell centre, alone
      {{0.3 * dx, 0.5 * dx, 15.7 * dx}, {15.5 * dx, 0.1 * dx, 8 * dx}},         // at the faces
      {{6 * dx, 6 * dx, 6 * dx}, {6 * dx, 6 * dx, 6 * dx}, {6.5 * dx, 6 * dx, 6 * dx}},  // coincident
  };
  for (const mpm::ImplicitInfo* info : mpm::implicit_variants()) {
    const char* variant = info->name;
    if (!mpm::isa_available(info->isa) || std::string_view(variant) == "ref-mls") continue;  // ref-mls: the reference
    for (Model model : {Model::linear, Model::corotated, Model::neohookean}) {
      if (!mpm::model_built(model)) continue;
      for (std::size_t t = 0; t < sets.size(); ++t) {
        mpm::SimParams p = mpm_test::small_params();
        p.material.model = model;
        // F: a stretch and a shear, not only the near-rotation of an antisymmetric perturbation
        // (corotated's stress vanishes there, and float's relative error with it grows).
        mpm::Particles<double> ps(sets[t].size());
        for (std::size_t i = 0; i < ps.size(); ++i) {
          for (int d = 0; d < 3; ++d) {
            ps.x(d)[i] = sets[t][i][d];
            ps.v(d)[i] = 0.1 * (d + 1) - 0.05 * double(i);
            for (int c = 0; c < 3; ++c) ps.F(d, c)[i] = (d == c ? 1.0 : 0.0) + 0.01 * (d - c) + 0.004 * (d + c + 1);
          }
          ps.mass()[i] = ps.volume()[i] = dx * dx * dx / 8;
        }
        auto ops = mpm::make_implicit(variant);
        auto ref = mpm::make_implicit("ref-mls");
        ops->set_up(p, ps);
        ref->set_up(p, ps);
        const std::size_t na = ref->begin_step();
        ASSERT_EQ(ops->begin_step(), na) << variant << " set " << t;
        for (std::size_t s = 0; s < na; ++s) {
          ASSERT_EQ(ops->node_index(s), ref->node_index(s)) << variant << " set " << t << " slot " << s;
          EXPECT_NEAR(ops->node_mass()[s], ref->node_mass()[s], 1e-6 * ps.mass()[0]);
        }
        std::mt19937_64 rng(3 + t);
        const std::vector<double> v0 = random_vec(rng, 3 * na, 0.5), du = random_vec(rng, 3 * na, dx / 2);
        std::vector<double> f(3 * na), fr(3 * na), H(3 * na), Hr(3 * na);
        ops->force(v0, f);
        ref->force(v0, fr);
        ops->hessian_action(du, H);
        ref->hessian_action(du, Hr);
        double ef = 0, eh = 0;
        for (std::size_t i = 0; i < 3 * na; ++i) {
          ef += (f[i] - fr[i]) * (f[i] - fr[i]);
          eh += (H[i] - Hr[i]) * (H[i] - Hr[i]);
        }
        EXPECT_LE(std::sqrt(ef), 1e-4 * norm(fr) + 1e-30) << variant << " " << mpm::to_string(model) << " set " << t;
        EXPECT_LE(std::sqrt(eh), 1e-4 * norm(Hr) + 1e-30) << variant << " " << mpm::to_string(model) << " set " << t;
        // And a step: the particles agree with the reference's.
        ops->finish_step(v0);
        ref->finish_step(v0);
        mpm::Particles<double> a, b;
        ops->read_particles(a);
        ref->read_particles(b);
        for (std::size_t i = 0; i < a.size(); ++i)
          for (int d = 0; d < 3; ++d) {
            EXPECT_NEAR(a.x(d)[i], b.x(d)[i], 1e-6) << variant << " set " << t << " particle " << i;
            EXPECT_NEAR(a.v(d)[i], b.v(d)[i], 1e-5) << variant << " set " << t << " particle " << i;
          }
      }
    }
  }
}

// The blocked float ops run the blocks of one parity colour in parallel: one and two threads
// give the same particles, bit for bit, after implicit steps that move particles across blocks.
TEST(ImplicitOps, ThreadCountDoesNotChangeTheResult) {
  mpm::SimParams p = mpm_test::small_params();
  p.material.model = Model::corotated;
  p.dt = 2e-3;
  mpm::Particles<double> ps = random_particles(0.05);
  for (std::size_t i = 0; i < ps.size(); ++i) ps.v(0)[i] += 3.0;  // ~0.1 cell per step
  for (const mpm::ImplicitInfo* info : mpm::implicit_variants()) {
    if (!mpm::isa_available(info->isa)) continue;
    mpm::Particles<double> out[2];
    for (int t = 0; t < 2; ++t) {
      tbb::global_control threads(tbb::global_control::max_allowed_parallelism, std::size_t(t + 1));
      auto ops = mpm::make_implicit(info->name);
      ops->set_up(p, ps);
      for (int s = 0; s < 4; ++s) mpm::implicit_step(*ops, p, mpm::ImplicitSettings{});
      ops->read_particles(out[t]);
    }
    for (int f = 0; f < mpm::kNumFields; ++f)
      for (std::size_t i = 0; i < ps.size(); ++i)
        ASSERT_EQ(out[0].field(f)[i], out[1].field(f)[i]) << info->name << " field " << f << " particle " << i;
  }
}

TEST(ImplicitRegistry, UnknownVariantNamesTheOnesWithOps) {
  try {
    mpm::make_implicit("scalar-mls");
    FAIL() << "no error";
  } catch (const mpm::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("ref-mls"), std::string::npos) << e.what();
  }
}

}  // namespace

// The two-level preconditioner's coarse operator is the Galerkin product P^T (M + dt^2 H) P
// for the linear model (two_level.hpp): for a coarse vector y, r = (M + dt^2 H) P y through
// the ops (a different code path: the particles' Hessian action), and the coarse solve of
// P^T r must give back P y. With a slip boundary (fixed components) and without.
TEST(ImplicitTwoLevel, CoarseOperatorIsGalerkin) {
  for (mpm::Boundary boundary : {mpm::Boundary::none, mpm::Boundary::slip}) {
    mpm::SimParams p = mpm_test::small_params();
    p.E = 1e5;
    p.dt = 1e-2;
    p.effects.boundary = boundary;
    const mpm::Particles<double> ps = random_particles(0.05);
    auto ops = mpm::make_implicit("ref-mls");
    ops->set_up(p, ps);
    const std::size_t na = ops->begin_step();
    const std::span<const double> m = ops->node_mass();
    const std::vector<double> mask = mpm::boundary_mask(*ops, p);
    std::vector<double> v(ops->node_velocity().begin(), ops->node_velocity().end()), f(3 * na);
    ops->force(v, f);
    mpm::TwoLevel tl;
    tl.build(*ops, p, m, mask);
    ASSERT_GT(tl.coarse_unknowns(), 3u);
    std::vector<double> y(tl.coarse_unknowns()), Py(3 * na), Hp(3 * na), r(3 * na), z(3 * na, 0.0);
    for (std::size_t j = 0; j < y.size(); ++j) y[j] = std::sin(0.7 * double(j) + 0.3);
    tl.prolong(y, Py);
    ops->hessian_action(Py, Hp);
    for (std::size_t i = 0; i < 3 * na; ++i) r[i] = mask[i] * (m[i / 3] * Py[i] + p.dt * p.dt * Hp[i]);
    tl.add_coarse(r, z);
    double err = 0, norm = 0;
    for (std::size_t i = 0; i < 3 * na; ++i) {
      err = std::max(err, std::abs(z[i] - Py[i]));
      norm = std::max(norm, std::abs(Py[i]));
    }
    EXPECT_LT(err, 1e-9 * norm) << "boundary " << int(boundary) << " spacing " << tl.spacing();
  }
}
