// The F8 path of the materials (kernels/mpm/simd/simd_f8_ops.hpp under svd3.hpp and
// materials.hpp): eight particles at once, one per lane, must give what the scalar float
// code gives for each of them (to 1e-5 relative; the checks are tests/material_lanes.hpp's,
// shared with test_materials_avx512.cpp's F16):
//   MaterialsAvx2.NumberOps:            each F8 operation of number_ops.hpp's set, per lane
//   SvdAvx2.MatchesScalarFloat:         Sigma, U and V on random F (U, V up to the sign
//                                       pairs that leave U Sigma V^T alone), and on a batch
//                                       of hard lanes: Sigma, polar R, U Sigma V^T = F
//   MaterialsAvx2.TauMatchesScalarFloat: every model's tau on 8 random F (2 of them
//                                       inverted) and on the hard lanes
//   MaterialsAvx2.ProjectionsMatchScalarFloat: snow's, sand's and fluid's projections
// and the D4 path (simd_d4_ops.hpp, four doubles: the -f64 variants) against scalar double,
// to 1e-12 relative (the same formulas; FMA contraction is the only difference):
//   MaterialsD4.NumberOps:              each D4 operation, per lane, exactly
//   MaterialsD4.SvdMatchesScalarDouble: Sigma, U Sigma V^T = F, orthonormal U, V with
//                                       det 1, polar R where it is well conditioned
//   MaterialsD4.TauMatchesScalarDouble: every model's tau (random and hard lanes)
//   MaterialsD4.ProjectionsMatchScalarDouble
// This file is compiled for baseline x86-64 with MPM_TARGET_AVX2 and MPM_TARGET_NS=avx2
// (tests/CMakeLists.txt): the checks are a region for AVX2 + FMA (kernels/mpm/target.hpp,
// mpm::avx2::material_tests), and the TESTs below it are baseline code that ask
// mpm::isa_available and skip themselves on a processor without AVX2 and FMA before they
// call into the region. GoogleTest's registration and helpers stay baseline code.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>

#include "mpm/physics/materials/materials.hpp"
#include "mpm/simd/simd_d4_ops.hpp"
#include "mpm/simd/simd_f8_ops.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/transfer.hpp"
#include "material_lanes.hpp"

namespace mpm {
MPM_TARGET_BEGIN
namespace material_tests {

using mpm::F8;
using mpm::Mat3;

// The lanes of F8 for tests/material_lanes.hpp, whose checks this file and
// test_materials_avx512.cpp (F16) share.
struct F8Lanes {
  using V = F8;
  static constexpr int n = 8;
  static constexpr const char* name = "F8";
  static V load(const float* v) { return _mm256_loadu_ps(v); }
};
using material_lanes::lane;
using material_lanes::max_abs;
using material_lanes::max_diff;
using material_lanes::rotation;
using material_lanes::Rng;

// --- D4: four doubles per register, against scalar double ---------------------------------

using mpm::D4;

constexpr double kTol4 = 1e-12;

D4 lanes4(const double v[4]) { return _mm256_loadu_pd(v); }
double lane4(D4 x, int l) {
  alignas(32) double a[4];
  _mm256_store_pd(a, x.v);
  return a[l];
}
Mat3<D4> pack4(const Mat3<double> F[4]) {
  Mat3<D4> P;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      double a[4];
      for (int l = 0; l < 4; ++l) a[l] = F[l](r, c);
      P(r, c) = lanes4(a);
    }
  return P;
}
Mat3<double> lane4(const Mat3<D4>& P, int l) {
  Mat3<double> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = lane4(P(r, c), l);
  return F;
}
double max_abs(const Mat3<double>& A) {
  double m = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m = std::fmax(m, std::fabs(A(r, c)));
  return m;
}
double max_diff(const Mat3<double>& A, const Mat3<double>& B) {
  double m = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m = std::fmax(m, std::fabs(A(r, c) - B(r, c)));
  return m;
}
Mat3<double> with_values_d(Rng& g, double s0, double s1, double s2) {
  const double s[3] = {s0, s1, s2};
  return mpm::mul_udvt(rotation(g), s, rotation(g));
}
// deformed_batch's singular values (apart by 10 %, in [0.3, 3]), the last lane inverted.
void deformed_batch4(Rng& g, Mat3<double> F[4]) {
  for (int l = 0; l < 4; ++l) {
    double s[3];
    for (bool apart = false; !apart;) {
      for (double& x : s) x = std::exp(g.uniform(std::log(0.3), std::log(3.0)));
      const double top = std::fmax(s[0], std::fmax(s[1], s[2]));
      apart = std::fabs(s[0] - s[1]) > 0.1 * top && std::fabs(s[0] - s[2]) > 0.1 * top &&
              std::fabs(s[1] - s[2]) > 0.1 * top;
    }
    F[l] = with_values_d(g, s[0], s[1], l == 3 ? -s[2] : s[2]);
  }
}
// hard_batch's eight lanes, four at a time (half = 0: I, 0, two equal, three equal;
// half = 1: inverted, a value 1e-6, a rotation, a reflection through -I).
void hard_batch4(Rng& g, int half, Mat3<double> F[4]) {
  if (half == 0) {
    F[0] = Mat3<double>::identity();
    F[1] = Mat3<double>::zero();
    F[2] = with_values_d(g, 2, 2, 0.5);
    F[3] = with_values_d(g, 1.5, 1.5, 1.5);
  } else {
    F[0] = with_values_d(g, 1.2, 0.8, -0.5);
    F[1] = with_values_d(g, 1, 0.5, 1e-6);
    F[2] = with_values_d(g, 1, 1, 1);
    F[3] = with_values_d(g, 1, 1, -1);
  }
}

[[gnu::noinline]] void check_d4_number_ops() {
  Rng g{31};
  for (int batch = 0; batch < 200; ++batch) {
    double a[4], b[4];
    for (int l = 0; l < 4; ++l) {
      a[l] = g.uniform(-10, 10);
      b[l] = g.uniform(-10, 10);
    }
    if (batch % 2 == 0) a[0] = 0.0, a[1] = -0.0, b[2] = a[2];  // zeros, a tie
    const D4 x = lanes4(a), y = lanes4(b);
    const D4 sel = mpm::select(x < y, x, y), sel_le = mpm::select(x <= y, x, y), sel_gt = mpm::select(x > y, x, y),
             sel_ge = mpm::select(x >= y, x, y);
    const D4 ax = mpm::abs_of(x), mx = mpm::max_of(x, y), mn = mpm::min_of(x, y);
    const D4 sq = mpm::sqrt_of(ax), rs = mpm::rsqrt_of(mpm::max_of(ax, mpm::min_normal(ax)));
    const D4 lg = mpm::log_of(mpm::max_of(ax, D4(1e-6))), ex = mpm::exp_of(x), cb = mpm::cbrt_of(x);
    for (int l = 0; l < 4; ++l) {
      const double p = a[l], q = b[l], ap = std::fabs(p);
      EXPECT_EQ(lane4(sel, l), p < q ? p : q) << l;
      EXPECT_EQ(lane4(sel_le, l), p <= q ? p : q) << l;
      EXPECT_EQ(lane4(sel_gt, l), p > q ? p : q) << l;
      EXPECT_EQ(lane4(sel_ge, l), p >= q ? p : q) << l;
      EXPECT_EQ(lane4(ax, l), ap);
      EXPECT_EQ(lane4(mx, l), std::fmax(p, q));
      EXPECT_EQ(lane4(mn, l), std::fmin(p, q));
      EXPECT_EQ(lane4(sq, l), std::sqrt(ap));
      EXPECT_EQ(lane4(rs, l), 1.0 / std::sqrt(std::fmax(ap, std::numeric_limits<double>::min()))) << ap;
      // SLEEF's double functions (1.0 ulp bound) against long double.
      const auto ulps = [](double got, long double exact) {
        const double e = double(exact);
        const double ulp = std::nextafter(std::fabs(e), std::numeric_limits<double>::infinity()) - std::fabs(e);
        return double(std::fabs((long double)got - exact) / ulp);
      };
      EXPECT_LE(ulps(lane4(lg, l), std::log((long double)std::fmax(ap, 1e-6))), 1.0);
      EXPECT_LE(ulps(lane4(ex, l), std::exp((long double)p)), 1.0);
      EXPECT_LE(ulps(lane4(cb, l), std::cbrt((long double)p)), 1.0);  // negative lanes too
    }
  }
  EXPECT_EQ(lane4(mpm::min_normal(D4(1.0)), 2), std::numeric_limits<double>::min());
}

// Sigma per lane against svd3<double>; the D4 factors on their own (reconstruction,
// orthonormality, det 1); polar R against the scalar one where well conditioned (as
// compare_svd_lane says for F8).
[[gnu::noinline]] void check_d4_svd() {
  Rng g{32};
  double ws = 0, wr = 0, wp = 0;
  Mat3<double> F[4];
  for (int batch = 0; batch < 600; ++batch) {
    if (batch % 6 == 4)
      hard_batch4(g, 0, F);
    else if (batch % 6 == 5)
      hard_batch4(g, 1, F);
    else
      for (auto& f : F)
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) f(r, c) = g.uniform(-1, 1);
    const mpm::Svd3<D4> d4 = mpm::svd3(pack4(F));
    for (int l = 0; l < 4; ++l) {
      const mpm::Svd3<double> d = mpm::svd3(F[l]);
      const Mat3<double> U = lane4(d4.U, l), V = lane4(d4.V, l);
      const double s[3] = {lane4(d4.sigma[0], l), lane4(d4.sigma[1], l), lane4(d4.sigma[2], l)};
      const double scale = std::fmax(max_abs(F[l]), 1e-300), s0 = std::fmax(d.sigma[0], 1e-300);
      for (int i = 0; i < 3; ++i) {
        const double e = std::fabs(s[i] - d.sigma[i]) / s0;
        EXPECT_LE(e, kTol4) << "batch " << batch << " lane " << l << " sigma " << i;
        ws = std::fmax(ws, e);
      }
      const double er = max_diff(mpm::mul_udvt(U, s, V), F[l]) / scale;
      EXPECT_LE(er, kTol4) << "batch " << batch << " lane " << l;
      wr = std::fmax(wr, er);
      EXPECT_LE(max_diff(mpm::matmul(mpm::transpose(U), U), Mat3<double>::identity()), kTol4) << "lane " << l;
      EXPECT_LE(max_diff(mpm::matmul(mpm::transpose(V), V), Mat3<double>::identity()), kTol4) << "lane " << l;
      EXPECT_NEAR(mpm::det(U), 1.0, kTol4) << "lane " << l;
      EXPECT_NEAR(mpm::det(V), 1.0, kTol4) << "lane " << l;
      const double polar_gap = d.sigma[2] >= 0 ? d.sigma[1] + d.sigma[2] : d.sigma[1] - std::fabs(d.sigma[2]);
      if (polar_gap >= 0.05 * s0) {
        const double e = max_diff(mpm::mul_abt(U, V), mpm::mul_abt(d.U, d.V));
        EXPECT_LE(e, kTol4) << "batch " << batch << " lane " << l;
        wp = std::fmax(wp, e);
      }
    }
  }
  std::printf("  D4 svd vs scalar double: sigma %.1e  U Sigma V^T - F %.1e  polar R %.1e\n", ws, wr, wp);
}

template <template <class> class Model>
double tau_lanes4(const char* name, const Mat3<double> F[4], const double* jp, const bool* skip, double E, double nu) {
  const Model<D4> m4(E, nu);
  const Model<double> m(E, nu);
  constexpr bool plastic = requires { m.tau(F[0], 1.0); };
  Mat3<D4> t4;
  if constexpr (plastic)
    t4 = m4.tau(pack4(F), lanes4(jp));
  else
    t4 = m4.tau(pack4(F));
  double worst = 0;
  for (int l = 0; l < 4; ++l) {
    Mat3<double> t;
    if constexpr (plastic)
      t = m.tau(F[l], jp[l]);
    else
      t = m.tau(F[l]);
    const Mat3<double> t4l = lane4(t4, l);
    EXPECT_TRUE(std::isfinite(max_abs(t4l))) << name << " lane " << l;
    if (skip && skip[l]) continue;
    const double e = max_diff(t4l, t) / std::fmax(max_abs(t), E);
    EXPECT_LE(e, kTol4) << name << " lane " << l;
    worst = std::fmax(worst, e);
  }
  return worst;
}

[[gnu::noinline]] void check_d4_tau() {
  Rng g{33};
  const double E = 10, nu = 0.3;
  double w[6] = {0, 0, 0, 0, 0, 0};
  Mat3<double> F[4];
  double jp[4];
  // As check_tau: the reflection (second half, lane 3) for the polar models; for sand also
  // sigma = 1e-6 (second half, lane 1).
  const bool skip_polar[4] = {false, false, false, true};
  const bool skip_sand[4] = {false, true, false, true};
  for (int batch = 0; batch < 300; ++batch) {
    const int hard = batch % 4 == 2 ? 0 : batch % 4 == 3 ? 1 : -1;
    if (hard >= 0)
      hard_batch4(g, hard, F);
    else
      deformed_batch4(g, F);
    for (double& j : jp) j = g.uniform(0.8, 1.2);
    const bool* sp = hard == 1 ? skip_polar : nullptr;
    w[0] = std::fmax(w[0], tau_lanes4<mpm::LinearMaterial>("linear", F, jp, nullptr, E, nu));
    w[1] = std::fmax(w[1], tau_lanes4<mpm::CorotatedMaterial>("corotated", F, jp, sp, E, nu));
    w[2] = std::fmax(w[2], tau_lanes4<mpm::NeoHookeanMaterial>("neohookean", F, jp, nullptr, E, nu));
    w[3] = std::fmax(w[3], tau_lanes4<mpm::FluidMaterial>("fluid", F, jp, nullptr, E, nu));
    w[4] = std::fmax(w[4], tau_lanes4<mpm::SnowMaterial>("snow", F, jp, sp, E, nu));
    w[5] = std::fmax(w[5], tau_lanes4<mpm::SandMaterial>("sand", F, jp, hard == 1 ? skip_sand : nullptr, E, nu));
  }
  std::printf("  D4 tau vs scalar double: linear %.1e corotated %.1e neohookean %.1e fluid %.1e snow %.1e sand %.1e\n",
              w[0], w[1], w[2], w[3], w[4], w[5]);
}

[[gnu::noinline]] void check_d4_projections() {
  Rng g{34};
  const mpm::SnowMaterial<D4> snow4(10, 0.3);
  const mpm::SnowMaterial<double> snow(10, 0.3);
  const mpm::SandMaterial<D4> sand4(10, 0.3);
  const mpm::SandMaterial<double> sand(10, 0.3);
  const mpm::FluidMaterial<D4> fluid4(10, 0.3);
  const mpm::FluidMaterial<double> fluid(10, 0.3);
  double wf = 0, wj = 0;
  Mat3<double> F[4];
  double jp[4];
  for (int batch = 0; batch < 300; ++batch) {
    deformed_batch4(g, F);
    if (batch % 3 == 0)  // lanes inside the yield surfaces too: they must come back unchanged
      for (int l = 0; l < 2; ++l) F[l] = with_values_d(g, 1.005, 0.99, 0.98);
    for (double& j : jp) j = g.uniform(0.5, 2);
    const Mat3<D4> P = pack4(F);
    const D4 J = lanes4(jp);
    const mpm::PlasticState<D4> s4 = snow4.project(P, J), d4 = sand4.project(P, J);
    const Mat3<D4> f4 = fluid4.project(P);
    for (int l = 0; l < 4; ++l) {
      const mpm::PlasticState<double> s = snow.project(F[l], jp[l]), d = sand.project(F[l], jp[l]);
      const double es = max_diff(lane4(s4.F, l), s.F) / max_abs(s.F), ed = max_diff(lane4(d4.F, l), d.F) / max_abs(d.F);
      const double ef = max_diff(lane4(f4, l), fluid.project(F[l])) / max_abs(fluid.project(F[l]));
      const double js = std::fabs(lane4(s4.jp, l) - s.jp) / s.jp, jd = std::fabs(lane4(d4.jp, l) - d.jp) / d.jp;
      EXPECT_LE(es, kTol4) << "snow F, lane " << l;
      EXPECT_LE(ed, kTol4) << "sand F, lane " << l;
      EXPECT_LE(ef, kTol4) << "fluid F, lane " << l;
      EXPECT_LE(js, kTol4) << "snow jp, lane " << l;
      EXPECT_LE(jd, kTol4) << "sand jp, lane " << l;
      if (max_diff(s.F, F[l]) == 0) {  // inside for scalar double: F and jp exactly as given
        EXPECT_EQ(max_diff(lane4(s4.F, l), F[l]), 0.0) << "snow, lane " << l;
        EXPECT_EQ(lane4(s4.jp, l), jp[l]) << "snow, lane " << l;
      }
      if (max_diff(d.F, F[l]) == 0) {
        EXPECT_EQ(max_diff(lane4(d4.F, l), F[l]), 0.0) << "sand, lane " << l;
        EXPECT_EQ(lane4(d4.jp, l), jp[l]) << "sand, lane " << l;
      }
      wf = std::fmax(wf, std::fmax(es, std::fmax(ed, ef)));
      wj = std::fmax(wj, std::fmax(js, jd));
    }
  }
  std::printf("  D4 projections vs scalar double: F %.1e  jp %.1e\n", wf, wj);
}

}  // namespace material_tests
MPM_TARGET_END
}  // namespace mpm

// The tests: baseline code that asks the processor before it calls into the region above.
namespace {

using namespace mpm::material_tests;

#define MPM_SKIP_WITHOUT_AVX2() \
  if (!mpm::isa_available(mpm::Isa::avx2)) GTEST_SKIP() << "processor lacks AVX2 and FMA"

MPM_MATERIAL_LANE_TESTS(MaterialsAvx2, SvdAvx2, F8Lanes, mpm::Isa::avx2, "processor lacks AVX2 and FMA")

TEST(MaterialsD4, NumberOps) {
  MPM_SKIP_WITHOUT_AVX2();
  check_d4_number_ops();
}

TEST(MaterialsD4, SvdMatchesScalarDouble) {
  MPM_SKIP_WITHOUT_AVX2();
  check_d4_svd();
}

TEST(MaterialsD4, TauMatchesScalarDouble) {
  MPM_SKIP_WITHOUT_AVX2();
  check_d4_tau();
}

TEST(MaterialsD4, ProjectionsMatchScalarDouble) {
  MPM_SKIP_WITHOUT_AVX2();
  check_d4_projections();
}

}  // namespace
