// The materials (docs/design.md §9) as they run inside every registered variant (issue 10, item 7).
// tests/test_materials.cpp checks each model's formulas on their own; this file checks the
// plumbing: that each variant's P2G applies the scene's model with the particle's jp, that
// its G2P projects as the model says and stores F and jp back, for every model.
//
//   MaterialAgreement/*      every (variant, model) pair: a jittered block with random v, C,
//                            F and jp (some particles yield, some stay well inside) agrees
//                            with reference_for(variant) after 1 and 4 steps within
//                            tolerance_for(variant), jp included for snow and sand
//   MaterialProblem.*        that problem exercises every branch of snow's and sand's
//                            return mappings (a check of the test, not of the code)
//   MaterialPlumbing/*       per variant:
//     OneParticleStress      one particle's P2G equals the grid of a hand-computed tau for
//                            each model (independent formulas: polar and Hencky from a Jacobi
//                            eigen-decomposition, snow's hardening from the particle's jp)
//     LinearIsThePreMaterialsCode  for the scalar and reference variants, that grid is the
//                            one the pre-materials code computed (linear_kirchhoff in the
//                            variant's precision), bit for bit
//     PlasticityKeepsDetFAndJpPositive  snow and sand over 100 steps of a compressive scene
//     FluidKeepsFIsotropic   F = J^(1/3) I after every step: off-diagonals exactly 0
//     SnowWithoutHardeningOrClampIsCorotated  bit for bit, over 10 steps
//     ElasticStatesPassExactly  E = 0 (nothing moves): snow and sand states inside their
//                            yield surfaces come back bit for bit, jp too
//     ProjectionsThroughTheKernels  E = 0, F = U diag(sigma) V^T: the return mappings in
//                            singular values (sand to the tip, to the cone's surface, inside;
//                            snow clamped, with its own theta_c, theta_s), jp the volume change
//     SandInsideTheConeIsElastic  MLS schemes, E > 0: in a tiny-strain compressed scene F
//                            after G2P is exactly (I + dt C_p) F (no projection), jp stays
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <ostream>
#include <string>
#include <tuple>
#include <vector>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "mpm/physics/bspline.hpp"
#include "mpm/physics/materials/elasticity.hpp"
#include "mpm/physics/materials/model.hpp"
#include "mpm/physics/transfer_kernels.hpp"
#include "test_util.hpp"

// ctest lists the (variant, model) pairs with the model's name, not its byte.
namespace mpm {
inline void PrintTo(Model m, std::ostream* os) { *os << to_string(m); }
}  // namespace mpm

namespace {

using mpm::Mat3;
using mpm::Model;

constexpr Model kAllModels[] = {Model::linear, Model::corotated, Model::neohookean,
                                Model::fluid,  Model::snow,      Model::sand};

// --- small dense linear algebra in double, independent of svd3.hpp ---------------------

struct Rng {  // splitmix64, uniform doubles in [lo, hi)
  std::uint64_t s;
  double uniform(double lo, double hi) {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return lo + (hi - lo) * double(z >> 11) * 0x1.0p-53;
  }
};

Mat3<double> mul(const Mat3<double>& A, const Mat3<double>& B) { return mpm::matmul(A, B); }
Mat3<double> tr(const Mat3<double>& A) {
  Mat3<double> B;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) B(r, c) = A(c, r);
  return B;
}
double det3(const Mat3<double>& F) {
  return F(0, 0) * (F(1, 1) * F(2, 2) - F(1, 2) * F(2, 1)) - F(0, 1) * (F(1, 0) * F(2, 2) - F(1, 2) * F(2, 0)) +
         F(0, 2) * (F(1, 0) * F(2, 1) - F(1, 1) * F(2, 0));
}
double max_abs_diff(const Mat3<double>& A, const Mat3<double>& B) {
  double d = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(A(r, c) - B(r, c)));
  return d;
}

Mat3<double> rotation(Rng& g) {
  double q[4], n = 0;
  do {
    n = 0;
    for (double& x : q) {
      x = g.uniform(-1, 1);
      n += x * x;
    }
  } while (n < 1e-2 || n > 1);
  n = 1 / std::sqrt(n);
  return mpm::rotation_of_quaternion(q[0] * n, q[1] * n, q[2] * n, q[3] * n);
}

// s I + G with |G_ab| <= amp.
Mat3<double> near_scaled_identity(Rng& g, double s, double amp) {
  Mat3<double> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = (r == c ? s : 0.0) + g.uniform(-amp, amp);
  return F;
}

// Eigen-decomposition of a symmetric matrix by cyclic Jacobi rotations: A = Q diag(l) Q^T.
void sym_eigen(Mat3<double> A, Mat3<double>& Q, double l[3]) {
  Q = Mat3<double>::identity();
  for (int sweep = 0; sweep < 50; ++sweep) {
    const double off = A(0, 1) * A(0, 1) + A(0, 2) * A(0, 2) + A(1, 2) * A(1, 2);
    if (off < 1e-300) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (A(p, q) == 0) continue;
        const double theta = (A(q, q) - A(p, p)) / (2 * A(p, q));
        const double t = (theta >= 0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        Mat3<double> J = Mat3<double>::identity();
        J(p, p) = c, J(q, q) = c, J(p, q) = s, J(q, p) = -s;
        A = mul(tr(J), mul(A, J));
        Q = mul(Q, J);
      }
  }
  for (int i = 0; i < 3; ++i) l[i] = A(i, i);
}

// f(A) = Q diag(f(l)) Q^T for symmetric A.
template <class Fn>
Mat3<double> sym_function(const Mat3<double>& A, Fn f) {
  Mat3<double> Q;
  double l[3];
  sym_eigen(A, Q, l);
  Mat3<double> D = Mat3<double>::zero();
  for (int i = 0; i < 3; ++i) D(i, i) = f(l[i]);
  return mul(Q, mul(D, tr(Q)));
}

// The rotation of the polar decomposition F = R S (det F > 0): R = F (F^T F)^(-1/2).
Mat3<double> polar_rotation(const Mat3<double>& F) {
  return mul(F, sym_function(mul(tr(F), F), [](double l) { return 1 / std::sqrt(l); }));
}

// --- the models' Kirchhoff stresses, written out independently of materials.hpp ---------

double lame_mu(const mpm::SimParams& p) { return p.E / (2 * (1 + p.nu)); }
double lame_lambda(const mpm::SimParams& p) { return p.E * p.nu / ((1 + p.nu) * (1 - 2 * p.nu)); }

Mat3<double> hand_tau(const mpm::SimParams& p, const Mat3<double>& F, double jp) {
  const double mu = lame_mu(p), lambda = lame_lambda(p), J = det3(F);
  Mat3<double> tau = Mat3<double>::zero();
  const auto add_identity = [&](double s) {
    for (int i = 0; i < 3; ++i) tau(i, i) += s;
  };
  switch (p.material.model) {
    case Model::linear: {  // P = mu (F + F^T - 2I) + lambda (tr F - 3) I, tau = P F^T
      Mat3<double> P;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          P(r, c) = mu * (F(r, c) + F(c, r) - 2.0 * (r == c)) + (r == c) * lambda * (F(0, 0) + F(1, 1) + F(2, 2) - 3);
      tau = mul(P, tr(F));
      break;
    }
    case Model::corotated:
    case Model::snow: {  // 2 mu (F - R) F^T + lambda (J - 1) J I, snow's mu, lambda hardened
      const double h = p.material.model == Model::snow ? std::exp(p.material.hardening * (1 - jp)) : 1.0;
      const Mat3<double> R = polar_rotation(F);
      Mat3<double> D;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) D(r, c) = 2 * mu * h * (F(r, c) - R(r, c));
      tau = mul(D, tr(F));
      add_identity(lambda * h * (J - 1) * J);
      break;
    }
    case Model::neohookean: {  // mu (F F^T - I) + lambda ln J I
      tau = mul(F, tr(F));
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) tau(r, c) = mu * (tau(r, c) - (r == c));
      add_identity(lambda * std::log(J));
      break;
    }
    case Model::fluid:  // K J (J - 1) I
      add_identity(p.E / (3 * (1 - 2 * p.nu)) * J * (J - 1));
      break;
    case Model::sand: {  // Hencky: eps = ln Sigma, tau = U (2 mu eps + lambda tr eps I) U^T = mu ln b + lambda/2 tr(ln b) I
      const Mat3<double> lnb = sym_function(mul(F, tr(F)), [](double l) { return std::log(l); });
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) tau(r, c) = mu * lnb(r, c);
      add_identity(0.5 * lambda * (lnb(0, 0) + lnb(1, 1) + lnb(2, 2)));
      break;
    }
  }
  return tau;
}

// --- the problems ------------------------------------------------------------------------

Mat3<double> F_of(const mpm::Particles<double>& ps, std::size_t i) {
  Mat3<double> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = ps.F(r, c)[i];
  return F;
}
void set_F(mpm::Particles<double>& ps, std::size_t i, const Mat3<double>& F) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) ps.F(r, c)[i] = F(r, c);
}

// dx = 1/16 on [0, 1]^3, E 1e3, nu 0.3, dt 5e-4, gravity, a slip boundary that the stencils
// of the outer particles reach; the model's keys at their defaults.
mpm::SimParams material_params(Model m) {
  mpm::SimParams p = mpm_test::small_params();
  p.dt = 5e-4;
  p.gravity = {0.0, -9.8, 0.0};
  p.effects.gravity = true;
  p.effects.boundary = mpm::Boundary::slip;
  p.material.model = m;
  return p;
}

// 512 jittered, shuffled particles in cells 4..7 per axis (x in [0.25, 0.5)), with random v
// and C, jp in [0.9, 1.1], and F in four classes, by index mod 4:
//   0: I + G, |G_ab| <= 0.05           random: snow clamps most, sand yields (tip or cone)
//   1: 0.99 I + G, |G_ab| <= 1e-3      well inside both yield surfaces
//   2: 1.03 I + G, |G_ab| <= 1e-3      stretched: snow clamps to 1 + theta_s, sand to the tip
//   3: R (0.95 I + G), |G_ab| <= 0.15  compressed and sheared, rotated: snow clamps to
//                                      1 - theta_c, sand inside the cone or onto it
// cells = 3: 216 particles in cells 4..6 (x in [0.25, 0.4375)).
mpm::Particles<double> mixed_block(std::uint64_t seed = 11, int cells = 4) {
  mpm::LatticeSpec spec = mpm_test::small_lattice(mpm::Arrangement::shuffled, seed);
  spec.cell_hi = {4 + cells, 4 + cells, 4 + cells};
  mpm::Particles<double> ps = mpm::make_lattice(spec, 1.0 / 16.0);
  mpm::randomize_state(ps, seed + 1, 0.5, 1.0, 0.0);
  Rng g{seed + 2};
  for (std::size_t i = 0; i < ps.size(); ++i) {
    Mat3<double> F;
    switch (i % 4) {
      case 0: F = near_scaled_identity(g, 1.0, 0.05); break;
      case 1: F = near_scaled_identity(g, 0.99, 1e-3); break;
      case 2: F = near_scaled_identity(g, 1.03, 1e-3); break;
      default: F = mul(rotation(g), near_scaled_identity(g, 0.95, 0.15)); break;
    }
    set_F(ps, i, F);
    ps.jp()[i] = g.uniform(0.9, 1.1);
  }
  return ps;
}

mpm::Particles<double> run(const mpm::VariantInfo& v, const mpm::SimParams& p, const mpm::Particles<double>& initial,
                           int steps) {
  auto t = mpm::make_variant(v);
  t->set_up(p, initial);
  for (int s = 0; s < steps; ++s) t->step();
  mpm::Particles<double> out;
  t->read_particles(out);
  return out;
}

// compare.hpp's measure for jp alone: largest difference over the largest reference value.
double jp_deviation(const mpm::Particles<double>& a, const mpm::Particles<double>& r) {
  double diff = 0, scale = mpm::kScaleFloor;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = std::abs(a.jp()[i] - r.jp()[i]);
    diff = std::isnan(d) ? INFINITY : std::max(diff, d);
    scale = std::max(scale, std::abs(r.jp()[i]));
  }
  return diff / scale;
}

// A value as the variant holds it: float variants round their input once.
double held(double v, const mpm::VariantInfo& info) {
  return info.precision == mpm::Precision::f32 ? double(float(v)) : v;
}

std::string sanitized(std::string s) {
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

// --- 1. every (variant, model) pair against its reference --------------------------------

using VariantModel = std::tuple<std::string, Model>;

class MaterialAgreement : public testing::TestWithParam<VariantModel> {};

TEST_P(MaterialAgreement, MatchesReferenceAfterOneAndFourSteps) {
  const std::string name = std::get<0>(GetParam());
  const Model model = std::get<1>(GetParam());
  if (!mpm::model_built(model)) GTEST_SKIP() << "model not in this build (MPM_MODELS)";
  MPM_MAKE_OR_SKIP(t, name);
  const mpm::VariantInfo& ref_info = mpm::reference_for(*t_info);  // a reference meets itself: determinism
  const double tol = mpm::tolerance_for(*t_info);
  const mpm::SimParams p = material_params(model);
  const mpm::Particles<double> initial = mixed_block();
  auto ref = mpm::make_variant(ref_info);
  t->set_up(p, initial);
  ref->set_up(p, initial);
  mpm::Particles<double> a, r;
  for (int s = 1; s <= 4; ++s) {
    t->step();
    ref->step();
    if (s != 1 && s != 4) continue;
    t->read_particles(a);
    ref->read_particles(r);
    const mpm::Deviation d = mpm::compare_particles(a, r);
    EXPECT_LE(d.max(), tol) << "after " << s << " step(s): x " << d.x << ", v " << d.v << ", C " << d.C << ", F "
                            << d.F;
    if (mpm::is_plastic(model)) {
      EXPECT_LE(jp_deviation(a, r), tol) << "jp after " << s << " step(s)";
    }
  }
}

std::vector<VariantModel> all_pairs() {
  std::vector<VariantModel> out;
  for (const std::string& v : mpm_test::all_variant_names())
    for (Model m : kAllModels) out.emplace_back(v, m);
  return out;
}

INSTANTIATE_TEST_SUITE_P(AllVariantsAllModels, MaterialAgreement, testing::ValuesIn(all_pairs()),
                         [](const testing::TestParamInfo<VariantModel>& info) {
                           return sanitized(std::get<0>(info.param)) + "__" +
                                  std::string(mpm::to_string(std::get<1>(info.param)));
                         });

// The agreement problem reaches every branch of the return mappings (else the test above
// would not look at them): the double projections of the models, on the initial F.
TEST(MaterialProblem, ExercisesEveryBranchOfThePlasticModels) {
  const mpm::Particles<double> ps = mixed_block();
  const mpm::SimParams p = material_params(Model::snow);
  const mpm::SnowMaterial<double> snow(p.E, p.nu, p.material.theta_c, p.material.theta_s, p.material.hardening);
  const mpm::SandMaterial<double> sand(p.E, p.nu, p.material.friction_angle);
  int snow_inside = 0, snow_clamped = 0, sand_inside = 0, sand_cone = 0, sand_tip = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Mat3<double> F = F_of(ps, i);
    const auto s = snow.project(F, ps.jp()[i]);
    (max_abs_diff(s.F, F) == 0 ? snow_inside : snow_clamped)++;
    const auto d = sand.project(F, ps.jp()[i]);
    if (max_abs_diff(d.F, F) == 0)
      ++sand_inside;
    else if (d.jp != ps.jp()[i])
      ++sand_tip;
    else
      ++sand_cone;
  }
  const int n = int(ps.size());
  EXPECT_GE(snow_inside, n / 5) << snow_inside;
  EXPECT_GE(snow_clamped, n / 5) << snow_clamped;
  EXPECT_GE(sand_inside, n / 5) << sand_inside;
  EXPECT_GE(sand_cone, n / 20) << sand_cone;
  EXPECT_GE(sand_tip, n / 5) << sand_tip;
  // The tolerances could see a variant that ignored jp or skipped the projection: the
  // reference differs from such runs by far more than a float variant may.
  const mpm::VariantInfo& ref = mpm::reference_for(mpm::Scheme::mls);
  mpm::Particles<double> unit_jp = ps;
  for (std::size_t i = 0; i < ps.size(); ++i) unit_jp.jp()[i] = 1.0;
  EXPECT_GT(mpm::compare_particles(run(ref, material_params(Model::snow), ps, 4),
                                   run(ref, material_params(Model::snow), unit_jp, 4)).max(), 1e-2);
  mpm::SimParams unhardened = material_params(Model::snow);
  unhardened.material.hardening = 0.0;
  EXPECT_GT(mpm::compare_particles(run(ref, unhardened, ps, 4), run(ref, material_params(Model::corotated), ps, 4)).max(),
            1e-2);
  // And one step of the MLS reference changes jp for some particles and keeps it for others.
  for (Model m : {Model::snow, Model::sand}) {
    const mpm::Particles<double> out = run(mpm::reference_for(mpm::Scheme::mls), material_params(m), ps, 1);
    int changed = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) changed += out.jp()[i] != ps.jp()[i];
    EXPECT_GT(changed, n / 10) << mpm::to_string(m);
    EXPECT_LT(changed, n - n / 10) << mpm::to_string(m);
  }
}

// --- 2. per variant: the plumbing and the invariants -------------------------------------

class MaterialPlumbing : public testing::TestWithParam<std::string> {};

// One particle at rest (v = 0, C = 0) with a general F: its P2G is the stress term alone.
// The hand grid: MLS (and PolyPIC, whose higher modes start at 0) (mv)_i = N_i Q (x_i - x_p),
// Q = -dt V M^-1 tau; APIC and PIC (mv)_i = -dt V tau gradN_i; m_i = N_i m.
template <int Order>
void hand_grid(const mpm::VariantInfo& v, const mpm::SimParams& p, const mpm::Particles<double>& one,
               const Mat3<double>& tau, mpm::DenseGrid<double>& g) {
  g.allocate(p.domain, p.dx);
  const double x[3] = {one.x(0)[0], one.x(1)[0], one.x(2)[0]};
  const mpm::Stencil<double, Order> s = mpm::stencil_at<Order>(x, p.inv_dx());
  const double m_inv = mpm::BSpline<Order>::kMInvFactor * p.inv_dx() * p.inv_dx();
  const double V = one.volume()[0], m = one.mass()[0];
  constexpr int W = mpm::BSpline<Order>::width;
  for (int a = 0; a < W; ++a)
    for (int b = 0; b < W; ++b)
      for (int c = 0; c < W; ++c) {
        const double N = s.w[0][a] * s.w[1][b] * s.w[2][c];
        const double dpos[3] = {(a - s.fx[0]) * p.dx, (b - s.fx[1]) * p.dx, (c - s.fx[2]) * p.dx};
        const double gN[3] = {p.inv_dx() * s.dw[0][a] * s.w[1][b] * s.w[2][c],
                              p.inv_dx() * s.w[0][a] * s.dw[1][b] * s.w[2][c],
                              p.inv_dx() * s.w[0][a] * s.w[1][b] * s.dw[2][c]};
        double* node = g.node(g.id(s.base[0] + a, s.base[1] + b, s.base[2] + c));
        for (int r = 0; r < 3; ++r)
          for (int k = 0; k < 3; ++k)
            node[r] += mpm::uses_grad_n(v.scheme) ? -p.dt * V * tau(r, k) * gN[k] : N * -p.dt * V * m_inv * tau(r, k) * dpos[k];
        node[3] += N * m;
      }
}

// Largest difference of the grids' momentum (and, separately, mass) over the largest value.
double grid_deviation(const mpm::DenseGrid<double>& a, const mpm::DenseGrid<double>& h) {
  double diff = 0, scale = 0, mdiff = 0, mscale = 0;
  for (int i = h.lo()[0]; i < h.lo()[0] + h.n()[0]; ++i)
    for (int j = h.lo()[1]; j < h.lo()[1] + h.n()[1]; ++j)
      for (int k = h.lo()[2]; k < h.lo()[2] + h.n()[2]; ++k) {
        const double* x = a.node(a.id(i, j, k));
        const double* y = h.node(h.id(i, j, k));
        for (int r = 0; r < 3; ++r) {
          diff = std::max(diff, std::abs(x[r] - y[r]));
          scale = std::max(scale, std::abs(y[r]));
        }
        mdiff = std::max(mdiff, std::abs(x[3] - y[3]));
        mscale = std::max(mscale, std::abs(y[3]));
      }
  return std::max(diff / scale, mdiff / mscale);
}

mpm::Particles<double> one_particle(const Mat3<double>& F, double jp) {
  mpm::Particles<double> one(1);
  const double dx = 1.0 / 16.0;
  one.x(0)[0] = 0.5 + 0.3 * dx;
  one.x(1)[0] = 0.5 + 0.1 * dx;
  one.x(2)[0] = 0.5 + 0.7 * dx;
  set_F(one, 0, F);
  one.volume()[0] = dx * dx * dx / 8;
  one.mass()[0] = one.volume()[0] * 400.0;
  one.jp()[0] = jp;
  return one;
}

TEST_P(MaterialPlumbing, OneParticleStress) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (t_info->order == mpm::kCompactOrder)
    GTEST_SKIP() << "the hand grid is a B-spline's; Compact/CompactVariant.OneParticleStressOfEveryModel "
                    "recovers the compact kernel's stress from its pair of grids";
  Rng g{5};
  const double sv[3] = {1.06, 0.97, 0.91};
  const Mat3<double> F = mpm::mul_udvt(rotation(g), sv, rotation(g));
  const mpm::Particles<double> one = one_particle(F, 0.93);
  const double tol = t_info->precision == mpm::Precision::f64 ? 1e-12 : 2e-5;
  for (Model m : kAllModels) {
    if (!mpm::model_built(m)) continue;
    SCOPED_TRACE(std::string(mpm::to_string(m)));
    mpm::SimParams p = mpm_test::small_params();
    p.material.model = m;
    t->set_up(p, one);
    t->p2g();
    mpm::DenseGrid<double> got, want;
    t->read_grid(got);
    const Mat3<double> tau = hand_tau(p, F, one.jp()[0]);
    if (t_info->order == 3)
      hand_grid<3>(*t_info, p, one, tau, want);
    else
      hand_grid<2>(*t_info, p, one, tau, want);
    EXPECT_LE(grid_deviation(got, want), tol);
  }
  // jp reaches snow's stress: a different jp gives a different grid.
  mpm::SimParams p = mpm_test::small_params();
  p.material.model = Model::snow;
  if (!mpm::model_built(Model::snow)) return;
  mpm::DenseGrid<double> g1, g2;
  t->set_up(p, one);
  t->p2g();
  t->read_grid(g1);
  t->set_up(p, one_particle(F, 1.0));
  t->p2g();
  t->read_grid(g2);
  EXPECT_GT(grid_deviation(g1, g2), 0.5);  // exp(10 * 0.07) = 2.0: the stress doubles
}

// The pre-materials P2G of one particle in the variant's precision T: tau from
// linear_kirchhoff (elasticity.hpp, unchanged since before the materials), then the
// kernel's own sequence of operations (transfer_kernels.hpp p2g_terms, for_each_node).
template <class T, int Order>
void pre_materials_grid(mpm::Scheme scheme, const mpm::SimParams& p, const mpm::Particles<double>& one,
                        mpm::DenseGrid<double>& g) {
  g.allocate(p.domain, p.dx);
  const T dx = T(p.dx), inv_dx = T(p.inv_dx()), dt = T(p.dt), mu = T(p.mu()), lambda = T(p.lambda());
  const T m_inv = T(mpm::BSpline<Order>::kMInvFactor * p.inv_dx() * p.inv_dx());
  const T x[3] = {T(one.x(0)[0]), T(one.x(1)[0]), T(one.x(2)[0])};
  Mat3<T> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = T(one.F(r, c)[0]);
  const T V = T(one.volume()[0]), m = T(one.mass()[0]);
  const Mat3<T> tau = mpm::linear_kirchhoff(F, mu, lambda);
  Mat3<T> A, Sf;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      if (!mpm::uses_grad_n(scheme)) {
        A(r, c) = (-dt * V * m_inv) * tau(r, c) + m * T(0);
      } else {
        A(r, c) = scheme == mpm::Scheme::pic ? T(0) : m * T(0);
        Sf(r, c) = (-dt * V) * tau(r, c);
      }
    }
  const mpm::Stencil<T, Order> s = mpm::stencil_at<Order>(x, inv_dx);
  constexpr int W = mpm::BSpline<Order>::width;
  const T mv[3] = {m * T(0), m * T(0), m * T(0)};
  for (int a = 0; a < W; ++a) {
    const T d0 = (T(a) - s.fx[0]) * dx;
    for (int b = 0; b < W; ++b) {
      const T d1 = (T(b) - s.fx[1]) * dx;
      const T wab = s.w[0][a] * s.w[1][b];
      for (int c = 0; c < W; ++c) {
        const T d2 = (T(c) - s.fx[2]) * dx;
        const T N = wab * s.w[2][c];
        const T gN[3] = {inv_dx * s.dw[0][a] * s.w[1][b] * s.w[2][c], inv_dx * s.w[0][a] * s.dw[1][b] * s.w[2][c],
                         inv_dx * wab * s.dw[2][c]};
        T dmv[3];
        for (int r = 0; r < 3; ++r)
          dmv[r] = scheme == mpm::Scheme::pic ? N * mv[r] : N * (mv[r] + A(r, 0) * d0 + A(r, 1) * d1 + A(r, 2) * d2);
        if (mpm::uses_grad_n(scheme))
          for (int r = 0; r < 3; ++r) dmv[r] = dmv[r] + Sf(r, 0) * gN[0] + Sf(r, 1) * gN[1] + Sf(r, 2) * gN[2];
        double* node = g.node(g.id(s.base[0] + a, s.base[1] + b, s.base[2] + c));
        for (int r = 0; r < 3; ++r) node[r] = double(T(0) + dmv[r]);
        node[3] = double(T(0) + N * m);
      }
    }
  }
}

TEST_P(MaterialPlumbing, LinearIsThePreMaterialsCode) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const std::string_view impl = t_info->impl;
  // The scalar loops (no FMA, no vectorization) give the same rounding as the hand code;
  // the SIMD variants' stress is checked to tolerance by OneParticleStress.
  if ((impl != "ref" && impl != "scalar") || t_info->scheme == mpm::Scheme::polypic || t_info->order == mpm::kCompactOrder)
    GTEST_SKIP() << "bit-for-bit only for the scalar and reference B-spline MLS, APIC and PIC code";
  Rng g{8};
  const double sv[3] = {1.04, 0.99, 0.93};
  const mpm::Particles<double> one = one_particle(mpm::mul_udvt(rotation(g), sv, rotation(g)), 1.0);
  mpm::SimParams p = mpm_test::small_params();
  p.material.model = Model::linear;
  t->set_up(p, one);
  t->p2g();
  mpm::DenseGrid<double> got, want;
  t->read_grid(got);
  const bool f64 = t_info->precision == mpm::Precision::f64;
  if (t_info->order == 3)
    f64 ? pre_materials_grid<double, 3>(t_info->scheme, p, one, want) : pre_materials_grid<float, 3>(t_info->scheme, p, one, want);
  else
    f64 ? pre_materials_grid<double, 2>(t_info->scheme, p, one, want) : pre_materials_grid<float, 2>(t_info->scheme, p, one, want);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < 4 * want.nodes(); ++i) differ += got.data()[i] != want.data()[i];
  EXPECT_EQ(differ, 0u) << "grid values that differ from the pre-materials code";
  EXPECT_LE(grid_deviation(got, want), f64 ? 1e-15 : 1e-7);
}

// A compressive scene: the mixed block of 216 particles moving inward (v = -8 (x - centre),
// C = -8 I, plus its random parts) under gravity, inside sticky walls (domain [0, 0.75]^3)
// for 100 steps. Snow and sand keep
// det F > 0 and jp > 0 (and everything finite) after every step, and flow plastically.
TEST_P(MaterialPlumbing, PlasticityKeepsDetFAndJpPositive) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (Model m : {Model::snow, Model::sand}) {
    if (!mpm::model_built(m)) continue;
    SCOPED_TRACE(std::string(mpm::to_string(m)));
    mpm::SimParams p = material_params(m);
    p.E = 500;
    p.effects.boundary = mpm::Boundary::sticky;
    p.domain.size = {0.75, 0.75, 0.75};
    mpm::Particles<double> ps = mixed_block(21, 3);
    for (std::size_t i = 0; i < ps.size(); ++i)
      for (int a = 0; a < 3; ++a) {
        ps.v(a)[i] = 0.2 * ps.v(a)[i] - 8.0 * (ps.x(a)[i] - 0.34375);
        ps.C(a, a)[i] -= 8.0;
      }
    t->set_up(p, ps);
    mpm::Particles<double> out;
    int first_bad_step = 0;
    std::string what;
    for (int s = 1; s <= 100 && !first_bad_step; ++s) {
      t->step();
      t->read_particles(out);
      for (std::size_t i = 0; i < out.size() && !first_bad_step; ++i) {
        for (int f = 0; f < mpm::kNumFields; ++f)
          if (!std::isfinite(out.field(f)[i])) what = std::string(mpm::kFieldNames[f]) + " not finite";
        const double J = det3(F_of(out, i));
        if (!(J > 0)) what = "det F = " + std::to_string(J);
        if (!(out.jp()[i] > 0)) what = "jp = " + std::to_string(out.jp()[i]);
        if (!what.empty()) {
          first_bad_step = s;
          what = "particle " + std::to_string(i) + ": " + what;
        }
      }
    }
    EXPECT_EQ(first_bad_step, 0) << "step " << first_bad_step << ", " << what;
    int changed = 0;
    for (std::size_t i = 0; i < out.size(); ++i) changed += out.jp()[i] != held(ps.jp()[i], *t_info);
    EXPECT_GT(changed, int(out.size()) / 4) << "the scene should make the material flow";
  }
}

// The fluid forgets shear: after every step F = J^(1/3) I, off-diagonals exactly 0.
TEST_P(MaterialPlumbing, FluidKeepsFIsotropic) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (!mpm::model_built(Model::fluid)) GTEST_SKIP() << "fluid not in this build";
  t->set_up(material_params(Model::fluid), mixed_block(31));
  mpm::Particles<double> out;
  std::size_t bad = 0;
  for (int s = 1; s <= 20; ++s) {
    t->step();
    t->read_particles(out);
    for (std::size_t i = 0; i < out.size(); ++i) {
      const Mat3<double> F = F_of(out, i);
      const bool iso = F(0, 1) == 0 && F(0, 2) == 0 && F(1, 0) == 0 && F(1, 2) == 0 && F(2, 0) == 0 && F(2, 1) == 0 &&
                       F(0, 0) == F(1, 1) && F(1, 1) == F(2, 2) && F(0, 0) > 0;
      if (!iso && bad++ == 0)
        ADD_FAILURE() << "step " << s << ", particle " << i << ": F = [" << F(0, 0) << " " << F(0, 1) << " " << F(0, 2)
                      << "; " << F(1, 0) << " " << F(1, 1) << " " << F(1, 2) << "; " << F(2, 0) << " " << F(2, 1) << " "
                      << F(2, 2) << "]";
    }
  }
  EXPECT_EQ(bad, 0u);
}

// Snow with hardening 0 (mu, lambda unchanged: exp(0) = 1) and a clamp interval that the
// scene never reaches ([0.01, 1001]) is fixed corotated, bit for bit over 10 steps, in every
// variant whose F update is the shared g2p_finish. baseline-apic's Eigen F update is
// contracted into FMAs differently by gcc in its two instantiations (measured: x, v, C equal
// and F 1 ulp apart after one step, and bit for bit when the file is compiled with
// -ffp-contract=off), so there: equal up to F's rounding after one step, and within the
// variant's tolerance after 10.
TEST_P(MaterialPlumbing, SnowWithoutHardeningOrClampIsCorotated) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (!mpm::model_built(Model::snow) || !mpm::model_built(Model::corotated)) GTEST_SKIP() << "model not built";
  const mpm::Particles<double> ps = mixed_block(41);
  mpm::SimParams snow = material_params(Model::snow);
  snow.material.hardening = 0.0;
  snow.material.theta_c = 0.99;
  snow.material.theta_s = 1000.0;
  const bool own_f_update = std::string_view(t_info->impl) == "baseline";
  if (own_f_update) {
    const mpm::Deviation d1 =
        mpm::compare_particles(run(*t_info, snow, ps, 1), run(*t_info, material_params(Model::corotated), ps, 1));
    EXPECT_EQ(d1.x, 0.0);
    EXPECT_EQ(d1.v, 0.0);
    EXPECT_EQ(d1.C, 0.0);
    EXPECT_LE(d1.F, 2.5e-7) << "more than F's rounding after one step";
  }
  const mpm::Particles<double> a = run(*t_info, snow, ps, 10);
  const mpm::Particles<double> b = run(*t_info, material_params(Model::corotated), ps, 10);
  const mpm::Deviation d = mpm::compare_particles(a, b);
  EXPECT_LE(d.max(), own_f_update ? mpm::tolerance_for(*t_info) : 0.0)
      << "x " << d.x << ", v " << d.v << ", C " << d.C << ", F " << d.F;
  for (std::size_t i = 0; i < ps.size(); ++i) ASSERT_EQ(a.jp()[i], held(ps.jp()[i], *t_info)) << i;
}

// With E = 0, v = 0, C = 0 and no gravity nothing moves and F only passes through the
// projection: states inside the yield surfaces come back bit for bit (F and jp).
mpm::SimParams still_params(Model m) {
  mpm::SimParams p = mpm_test::small_params();
  p.E = 0.0;
  p.material.model = m;
  return p;
}
mpm::Particles<double> still_block(std::uint64_t seed) {
  mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::shuffled, seed), 1.0 / 16.0);
  Rng g{seed};
  for (std::size_t i = 0; i < ps.size(); ++i) ps.jp()[i] = g.uniform(0.8, 1.2);
  return ps;
}

TEST_P(MaterialPlumbing, ElasticStatesPassExactly) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  for (Model m : {Model::snow, Model::sand}) {
    if (!mpm::model_built(m)) continue;
    SCOPED_TRACE(std::string(mpm::to_string(m)));
    mpm::Particles<double> ps = still_block(51);
    Rng g{52};
    // Inside: snow's singular values in [0.975, 1.0075]; sand compressed with a small deviator.
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const double sv[3] = {m == Model::snow ? 1.005 : 0.985, 0.99, 0.98};
      set_F(ps, i, mpm::mul_udvt(rotation(g), sv, rotation(g)));
    }
    const mpm::Particles<double> out = run(*t_info, still_params(m), ps, 3);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      for (int f = mpm::kF; f < mpm::kF + 9; ++f) differ += out.field(f)[i] != held(ps.field(f)[i], *t_info);
      differ += out.jp()[i] != held(ps.jp()[i], *t_info);
    }
    EXPECT_EQ(differ, 0u) << "F or jp values changed by a projection that should leave them alone";
  }
}

// E = 0 again, one step, so that F before the projection is the input F exactly:
// F = U diag(sigma) V^T (U, V random rotations, per particle) must come back as
// U diag(sigma') V^T and jp as jp prod(sigma) / prod(sigma'), with sigma' the return mapping
// of docs/design.md §9 in singular values, written out here:
//   snow:  sigma' = clamp(sigma, 1 - theta_c, 1 + theta_s)
//   sand:  eps = ln sigma, eps^ = eps - tr(eps) / 3, alpha = sqrt(2/3) 2 sin(phi) / (3 - sin(phi)),
//          dgamma = |eps^| + (1 + nu) / (1 - 2 nu) tr(eps) alpha; dgamma <= 0: sigma' = sigma;
//          tr(eps) > 0: sigma' = 1 (the tip); else ln sigma' = eps - dgamma eps^ / |eps^|
// The cases cover each branch and the model's keys (theta_c, theta_s, friction_angle), so a
// variant that took a key from elsewhere or dropped jp would fail.
std::array<double, 3> return_mapping(const mpm::SimParams& p, const double sv[3]) {
  std::array<double, 3> out{sv[0], sv[1], sv[2]};
  const mpm::MaterialKeys& k = p.material;
  if (k.model == Model::snow) {
    for (double& x : out) x = std::clamp(x, 1 - k.theta_c, 1 + k.theta_s);
    return out;
  }
  double eps[3], dev[3], tr = 0, norm = 0;
  for (int i = 0; i < 3; ++i) tr += eps[i] = std::log(sv[i]);
  for (int i = 0; i < 3; ++i) {
    dev[i] = eps[i] - tr / 3;
    norm += dev[i] * dev[i];
  }
  norm = std::sqrt(norm);
  const double sphi = std::sin(k.friction_angle * std::numbers::pi / 180);
  const double alpha = std::sqrt(2.0 / 3.0) * 2 * sphi / (3 - sphi);
  const double dgamma = norm + (1 + p.nu) / (1 - 2 * p.nu) * tr * alpha;
  if (dgamma <= 0) return out;
  for (int i = 0; i < 3; ++i) out[i] = tr > 0 ? 1.0 : std::exp(eps[i] - dgamma * dev[i] / norm);
  return out;
}

TEST_P(MaterialPlumbing, ProjectionsThroughTheKernels) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const bool f32 = t_info->precision == mpm::Precision::f32;
  // float: the F8 SVD's singular values are good to about 1e-6 (rsqrt with one Newton
  // step), and jp multiplies three ratios of them.
  const double tol = f32 ? 5e-6 : 1e-13;
  struct Case {
    Model model;
    double sv[3];
    double theta_c, theta_s, friction_angle;
    const char* what;
  };
  const mpm::MaterialKeys d{};
  const Case cases[] = {
      {Model::sand, {1.04, 1.02, 1.01}, d.theta_c, d.theta_s, d.friction_angle, "expanded: to the tip"},
      {Model::sand, {1.05, 1.0, 0.97}, d.theta_c, d.theta_s, d.friction_angle, "tr eps > 0, one axis compressed: tip"},
      {Model::sand, {1.0, 0.97, 0.95}, d.theta_c, d.theta_s, 5.0, "compressed, sheared, narrow cone: to its surface"},
      {Model::sand, {1.0, 0.97, 0.95}, d.theta_c, d.theta_s, d.friction_angle, "the same inside the 30 degree cone"},
      {Model::snow, {1.05, 1.03, 1.02}, d.theta_c, d.theta_s, d.friction_angle, "stretched: all to 1 + theta_s"},
      {Model::snow, {0.95, 0.94, 0.93}, d.theta_c, d.theta_s, d.friction_angle, "compressed: all to 1 - theta_c"},
      {Model::snow, {1.03, 1.0, 0.98}, 0.01, 0.02, d.friction_angle, "own theta_c, theta_s: two of three clamped"},
  };
  for (const Case& c : cases) {
    if (!mpm::model_built(c.model)) continue;
    SCOPED_TRACE(std::string(mpm::to_string(c.model)) + ", " + c.what);
    mpm::SimParams p = still_params(c.model);
    p.material.theta_c = c.theta_c;
    p.material.theta_s = c.theta_s;
    p.material.friction_angle = c.friction_angle;
    const std::array<double, 3> sv2 = return_mapping(p, c.sv);
    if (std::string_view(c.what).find("surface") != std::string_view::npos) {  // the case is what it says
      ASSERT_TRUE(sv2[0] != c.sv[0] && sv2[0] != 1.0);
    }
    mpm::Particles<double> ps = still_block(61);
    Rng g{62};
    std::vector<Mat3<double>> want(ps.size());
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const Mat3<double> U = rotation(g), V = rotation(g);
      set_F(ps, i, mpm::mul_udvt(U, c.sv, V));
      want[i] = mpm::mul_udvt(U, sv2.data(), V);
    }
    const mpm::Particles<double> out = run(*t_info, p, ps, 1);
    double f_err = 0, jp_err = 0;
    const double volume_ratio = (c.sv[0] * c.sv[1] * c.sv[2]) / (sv2[0] * sv2[1] * sv2[2]);
    for (std::size_t i = 0; i < ps.size(); ++i) {
      f_err = std::max(f_err, max_abs_diff(F_of(out, i), want[i]));
      const double jp_want = ps.jp()[i] * volume_ratio;
      jp_err = std::max(jp_err, std::abs(out.jp()[i] - jp_want) / jp_want);
    }
    EXPECT_LE(f_err, tol);
    EXPECT_LE(jp_err, tol);
  }
}

// Sand with a wide cone (friction angle 80 degrees) in a tiny-strain compressed scene with
// E = 100: nothing reaches the yield surface, so after each step F is exactly the MLS update
// (I + dt C_p) F of the step's C_p (no projection: the elastic Hencky solid), and jp stays.
// MLS schemes only (APIC's F update uses sum v_i gradN_i^T, which the particles do not keep).
TEST_P(MaterialPlumbing, SandInsideTheConeIsElastic) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  if (mpm::uses_grad_n(t_info->scheme)) GTEST_SKIP() << "the F update of APIC + gradN is not recoverable from C_p";
  if (!mpm::model_built(Model::sand)) GTEST_SKIP() << "sand not in this build";
  mpm::SimParams p = material_params(Model::sand);
  p.E = 100;  // soft enough that the block's free faces barely relax in 5 steps
  p.material.friction_angle = 80.0;
  mpm::Particles<double> ps = mixed_block(71);
  Rng g{72};
  for (std::size_t i = 0; i < ps.size(); ++i) {
    set_F(ps, i, near_scaled_identity(g, 0.98, 2e-4));
    for (int a = 0; a < 3; ++a) ps.v(a)[i] *= 0.1;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) ps.C(r, c)[i] *= 0.1;
  }
  const mpm::SandMaterial<double> sand(p.E, p.nu, p.material.friction_angle);
  const bool f32 = t_info->precision == mpm::Precision::f32;
  t->set_up(p, ps);
  mpm::Particles<double> before, after;
  t->read_particles(before);  // the state as the variant holds it (float variants round it)
  double worst = 0;
  for (int s = 1; s <= 5; ++s) {
    t->step();
    t->read_particles(after);
    for (std::size_t i = 0; i < ps.size(); ++i) {
      // g2p_finish's order of operations: dF = dt C, F + dF F.
      const Mat3<double> F0 = F_of(before, i);
      const double x0[3] = {before.x(0)[i], before.x(1)[i], before.x(2)[i]};
      Mat3<double> dF = mpm_test::gradient_at_gather(*t_info, after, i, x0, p.dx);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) dF(r, c) *= p.dt;
      const Mat3<double> dFF = mul(dF, F0);
      Mat3<double> F = F0;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) F(r, c) = F0(r, c) + dFF(r, c);
      // The scene is what this test says it is: the updated F is inside the cone.
      ASSERT_EQ(max_abs_diff(sand.project(F, 1.0).F, F), 0.0) << "step " << s << ", particle " << i << " yields";
      worst = std::max(worst, max_abs_diff(F_of(after, i), F));
      ASSERT_EQ(after.jp()[i], before.jp()[i]) << "step " << s << ", particle " << i;
    }
    before = after;
  }
  // Double: the same arithmetic up to FMA contraction; float: F's rounding (|F| ~ 1).
  EXPECT_LE(worst, f32 ? 3e-7 : 1e-15);
}

INSTANTIATE_TEST_SUITE_P(AllVariants, MaterialPlumbing, testing::ValuesIn(mpm_test::all_variant_names()),
                         mpm_test::param_name);

}  // namespace
