// The F16 path of the materials (kernels/mpm/simd/simd_f16_ops.hpp under svd3.hpp and
// materials.hpp): sixteen particles at once, one per lane, must give what the scalar float
// code gives for each of them (to 1e-5 relative), as tests/test_materials_avx2.cpp checks
// F8 (this file is that one's F8 half with F16 and 16 lanes):
//   MaterialsAvx512.NumberOps:            each F16 operation of number_ops.hpp's set, per lane
//   SvdAvx512.MatchesScalarFloat:         Sigma, U and V on random F (U, V up to the sign
//                                         pairs that leave U Sigma V^T alone), and on a batch
//                                         of hard lanes: Sigma, polar R, U Sigma V^T = F
//   MaterialsAvx512.TauMatchesScalarFloat: every model's tau on 16 random F (4 of them
//                                         inverted) and on the hard lanes
//   MaterialsAvx512.ProjectionsMatchScalarFloat: snow's, sand's and fluid's projections
//   MaterialsAvx512.ParticleLoadsStores:  masked 16-lane loads and stores of ParticleState
// This file is compiled with the avx512 variants' flags and MPM_TARGET_NS=avx512
// (tests/CMakeLists.txt); every test first asks mpm::isa_available (baseline code in
// mpm_core) and skips itself on a processor without AVX-512, before any code of this file
// that uses it runs. It comes last in mpm_tests' sources, for the reason
// test_materials_avx2.cpp gives (the linker keeps the baseline copy of shared inline code).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <vector>

#include "mpm/physics/materials/materials.hpp"
#include "mpm/simd/simd_f16_ops.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/particles.hpp"
#include "mpm/transfer.hpp"

namespace {

using mpm::F16;
using mpm::Mat3;

#define MPM_SKIP_WITHOUT_AVX512() \
  if (!mpm::isa_available(mpm::Isa::avx512)) GTEST_SKIP() << "processor lacks AVX-512 (F, VL, DQ, BW)"

// splitmix64: uniform doubles in [lo, hi).
struct Rng {
  std::uint64_t s;
  double uniform(double lo, double hi) {
    std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return lo + (hi - lo) * double(z >> 11) * 0x1.0p-53;
  }
};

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
  const double w = q[0] * n, x = q[1] * n, y = q[2] * n, z = q[3] * n;
  Mat3<double> R;
  R(0, 0) = 1 - 2 * (y * y + z * z), R(0, 1) = 2 * (x * y - w * z), R(0, 2) = 2 * (x * z + w * y);
  R(1, 0) = 2 * (x * y + w * z), R(1, 1) = 1 - 2 * (x * x + z * z), R(1, 2) = 2 * (y * z - w * x);
  R(2, 0) = 2 * (x * z - w * y), R(2, 1) = 2 * (y * z + w * x), R(2, 2) = 1 - 2 * (x * x + y * y);
  return R;
}

Mat3<float> with_values(Rng& g, double s0, double s1, double s2) {
  const double s[3] = {s0, s1, s2};
  const Mat3<double> A = mpm::mul_udvt(rotation(g), s, rotation(g));
  Mat3<float> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = float(A(r, c));
  return F;
}

Mat3<float> random_entries(Rng& g) {
  Mat3<float> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = float(g.uniform(-1, 1));
  return F;
}

// Strongly deformed: singular values in [0.3, 3], at least 10 % of the largest apart (so
// that U and V, and the projections built on them, are well conditioned: a singular vector
// is only as accurate as eps sigma_0 / gap); the last two lanes inverted.
void deformed_batch(Rng& g, Mat3<float> F[16]) {
  for (int l = 0; l < 16; ++l) {
    double s[3];
    for (bool apart = false; !apart;) {
      for (double& x : s) x = std::exp(g.uniform(std::log(0.3), std::log(3.0)));
      const double top = std::fmax(s[0], std::fmax(s[1], s[2]));
      apart = std::fabs(s[0] - s[1]) > 0.1 * top && std::fabs(s[0] - s[2]) > 0.1 * top &&
              std::fabs(s[1] - s[2]) > 0.1 * top;
    }
    F[l] = with_values(g, s[0], s[1], l % 8 >= 6 ? -s[2] : s[2]);
  }
}

// Lanes that stress the SVD: I, 0, two and three equal values, inverted, a value 1e-6,
// a rotation, a reflection through -I.
void hard_batch(Rng& g, Mat3<float> F[16]) {
  for (int h = 0; h < 16; h += 8) {
    F[h + 0] = Mat3<float>::identity();
    F[h + 1] = Mat3<float>::zero();
    F[h + 2] = with_values(g, 2, 2, 0.5);
    F[h + 3] = with_values(g, 1.5, 1.5, 1.5);
    F[h + 4] = with_values(g, 1.2, 0.8, -0.5);
    F[h + 5] = with_values(g, 1, 0.5, 1e-6);
    F[h + 6] = with_values(g, 1, 1, 1);
    F[h + 7] = with_values(g, 1, 1, -1);
  }
}

F16 lanes_of(const float v[16]) { return _mm512_loadu_ps(v); }

Mat3<F16> pack(const Mat3<float> F[16]) {
  Mat3<F16> P;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      float a[16];
      for (int l = 0; l < 16; ++l) a[l] = F[l](r, c);
      P(r, c) = lanes_of(a);
    }
  return P;
}

float lane(F16 x, int l) {
  alignas(64) float a[16];
  _mm512_store_ps(a, x.v);
  return a[l];
}

Mat3<float> lane(const Mat3<F16>& P, int l) {
  Mat3<float> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = lane(P(r, c), l);
  return F;
}

double max_abs(const Mat3<float>& A) {
  double m = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m = std::fmax(m, std::fabs(double(A(r, c))));
  return m;
}

double max_diff(const Mat3<float>& A, const Mat3<float>& B) {
  double m = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m = std::fmax(m, std::fabs(double(A(r, c)) - double(B(r, c))));
  return m;
}

constexpr double kTol = 1e-5;

[[gnu::noinline]] void check_number_ops() {
  Rng g{21};
  for (int batch = 0; batch < 100; ++batch) {
    float a[16], b[16];
    for (int l = 0; l < 16; ++l) {
      a[l] = float(g.uniform(-10, 10));
      b[l] = float(g.uniform(-10, 10));
    }
    a[0] = 0.0f, a[1] = -0.0f, b[2] = a[2];  // zeros, a tie
    const F16 x = lanes_of(a), y = lanes_of(b);
    const F16 sel = mpm::select(x < y, x, y), sel_le = mpm::select(x <= y, x, y), sel_gt = mpm::select(x > y, x, y),
             sel_ge = mpm::select(x >= y, x, y);
    const F16 ax = mpm::abs_of(x), mx = mpm::max_of(x, y), mn = mpm::min_of(x, y);
    const F16 sq = mpm::sqrt_of(ax), rs = mpm::rsqrt_of(mpm::max_of(ax, mpm::min_normal(ax)));
    const F16 lg = mpm::log_of(mpm::max_of(ax, F16(1e-6))), ex = mpm::exp_of(x), cb = mpm::cbrt_of(x);
    for (int l = 0; l < 16; ++l) {
      const float p = a[l], q = b[l], ap = std::fabs(p);
      EXPECT_EQ(lane(sel, l), p < q ? p : q) << l;
      EXPECT_EQ(lane(sel_le, l), p <= q ? p : q) << l;
      EXPECT_EQ(lane(sel_gt, l), p > q ? p : q) << l;
      EXPECT_EQ(lane(sel_ge, l), p >= q ? p : q) << l;
      EXPECT_EQ(lane(ax, l), ap);
      EXPECT_EQ(lane(mx, l), std::fmax(p, q));
      EXPECT_EQ(lane(mn, l), std::fmin(p, q));
      EXPECT_EQ(lane(sq, l), std::sqrt(ap));
      const double r_exact = 1 / std::sqrt(double(std::fmax(ap, std::numeric_limits<float>::min())));
      EXPECT_LE(std::fabs(lane(rs, l) - r_exact), 1e-6 * r_exact) << ap;
      EXPECT_EQ(lane(lg, l), std::log(std::fmax(ap, 1e-6f)));
      EXPECT_EQ(lane(ex, l), std::exp(p));
      EXPECT_EQ(lane(cb, l), std::cbrt(p));  // negative lanes too
    }
  }
}

// The SVD of each lane against svd3<float>. U and V are unique only up to flipping the
// signs of u_i, v_i together in two columns, and a column only where its singular value is
// apart from the others (it is then as accurate as eps sigma_0 / gap): compare columns
// whose gap is >= 5 % of sigma_0, after matching those signs. Polar R is compared where it
// is well conditioned: sigma_1 + sigma_2 (det F > 0), sigma_1 - |sigma_2| (det F < 0)
// >= 5 % of sigma_0.
void compare_svd_lane(const Mat3<float>& F, const mpm::Svd3<F16>& d16, int l, double& worst_sigma, double& worst_uv,
                      double& worst_polar, int& columns) {
  const mpm::Svd3<float> d = mpm::svd3(F);
  const Mat3<float> U16 = lane(d16.U, l), V16 = lane(d16.V, l);
  const float s16[3] = {lane(d16.sigma[0], l), lane(d16.sigma[1], l), lane(d16.sigma[2], l)};
  const double scale = std::fmax(max_abs(F), 1e-30), s0 = std::fmax(double(d.sigma[0]), 1e-30);
  for (int i = 0; i < 3; ++i) {
    const double e = std::fabs(double(s16[i]) - double(d.sigma[i])) / s0;
    EXPECT_LE(e, kTol) << "lane " << l << " sigma " << i;
    worst_sigma = std::fmax(worst_sigma, e);
  }
  // The F16 result on its own: reconstruction and orthonormality.
  EXPECT_LE(max_diff(mpm::mul_udvt(U16, s16, V16), F) / scale, kTol) << "lane " << l;
  EXPECT_LE(max_diff(mpm::matmul(mpm::transpose(U16), U16), Mat3<float>::identity()), kTol) << "lane " << l;
  EXPECT_LE(max_diff(mpm::matmul(mpm::transpose(V16), V16), Mat3<float>::identity()), kTol) << "lane " << l;
  EXPECT_NEAR(mpm::det(U16), 1.0f, kTol) << "lane " << l;
  EXPECT_NEAR(mpm::det(V16), 1.0f, kTol) << "lane " << l;
  for (int c = 0; c < 3; ++c) {
    double gap = 1e30;
    for (int j = 0; j < 3; ++j)
      if (j != c) gap = std::fmin(gap, std::fabs(std::fabs(double(d.sigma[c])) - std::fabs(double(d.sigma[j]))));
    if (gap < 0.05 * s0) continue;
    ++columns;
    double dot = 0;
    for (int r = 0; r < 3; ++r) dot += double(V16(r, c)) * double(d.V(r, c));
    const double sign = dot < 0 ? -1 : 1;
    for (int r = 0; r < 3; ++r) {
      const double e = std::fmax(std::fabs(double(U16(r, c)) - sign * double(d.U(r, c))),
                                 std::fabs(double(V16(r, c)) - sign * double(d.V(r, c))));
      EXPECT_LE(e, kTol) << "lane " << l << " column " << c;
      worst_uv = std::fmax(worst_uv, e);
    }
  }
  const double polar_gap = d.sigma[2] >= 0 ? double(d.sigma[1]) + double(d.sigma[2])
                                           : double(d.sigma[1]) - std::fabs(double(d.sigma[2]));
  if (polar_gap >= 0.05 * s0) {
    const double e = max_diff(mpm::mul_abt(U16, V16), mpm::mul_abt(d.U, d.V));
    EXPECT_LE(e, kTol) << "lane " << l;
    worst_polar = std::fmax(worst_polar, e);
  }
}

[[gnu::noinline]] void check_svd() {
  Rng g{22};
  double ws = 0, wuv = 0, wp = 0;
  int columns = 0;
  Mat3<float> F[16];
  for (int batch = 0; batch < 500; ++batch) {
    for (auto& f : F) f = random_entries(g);
    const mpm::Svd3<F16> d16 = mpm::svd3(pack(F));
    for (int l = 0; l < 16; ++l) compare_svd_lane(F[l], d16, l, ws, wuv, wp, columns);
  }
  EXPECT_TRUE(columns > 500 * 16 * 3 / 2) << columns;  // most columns are compared
  std::printf("  F16 svd, random:     sigma %.1e  U, V %.1e (%d of %d columns)  polar R %.1e (vs scalar float)\n", ws,
              wuv, columns, 500 * 16 * 3, wp);
  ws = wuv = wp = 0;
  columns = 0;
  for (int batch = 0; batch < 100; ++batch) {
    hard_batch(g, F);
    const mpm::Svd3<F16> d16 = mpm::svd3(pack(F));
    for (int l = 0; l < 16; ++l) compare_svd_lane(F[l], d16, l, ws, wuv, wp, columns);
  }
  std::printf("  F16 svd, hard lanes: sigma %.1e  U, V %.1e (%d columns)  polar R %.1e (vs scalar float)\n", ws, wuv,
              columns, wp);
}

// tau of a model per lane, F16 against float: |difference| / max(max|tau|, E). The floor E
// (the modulus) measures lanes where tau ~ 0 (F = I, F = R) by the stress scale. Lanes with
// skip[l] set are only checked to be finite.
template <template <class> class Model>
double tau_lanes(const char* name, const Mat3<float> F[16], const float* jp, const bool* skip, double E, double nu) {
  const Model<F16> m16(E, nu);
  const Model<float> m(E, nu);
  const Mat3<F16> F16s = pack(F);
  constexpr bool plastic = requires { m.tau(F[0], 1.0f); };
  Mat3<F16> t16;
  if constexpr (plastic)
    t16 = m16.tau(F16s, lanes_of(jp));
  else
    t16 = m16.tau(F16s);
  double worst = 0;
  for (int l = 0; l < 16; ++l) {
    Mat3<float> t;
    if constexpr (plastic)
      t = m.tau(F[l], jp[l]);
    else
      t = m.tau(F[l]);
    const Mat3<float> t16l = lane(t16, l);
    EXPECT_TRUE(std::isfinite(max_abs(t16l))) << name << " lane " << l;
    if (skip && skip[l]) continue;
    const double e = max_diff(t16l, t) / std::fmax(max_abs(t), E);
    EXPECT_LE(e, kTol) << name << " lane " << l;
    worst = std::fmax(worst, e);
  }
  return worst;
}

[[gnu::noinline]] void check_tau() {
  Rng g{23};
  const double E = 10, nu = 0.3;
  double w[6] = {0, 0, 0, 0, 0, 0};
  Mat3<float> F[16];
  float jp[16];
  // Hard lanes where tau is no function of F or not one float can resolve: the reflection
  // (lanes 7, 15, sigma = (1, 1, -1): which axis is inverted is arbitrary, so R is) for the
  // models through the polar decomposition; and for sand also sigma = 1e-6 (lanes 5, 13: ln sigma
  // of a value float knows only to about 1e-7 absolute).
  const bool skip_polar[16] = {false, false, false, false, false, false, false, true,
                               false, false, false, false, false, false, false, true};
  const bool skip_sand[16] = {false, false, false, false, false, true, false, true,
                              false, false, false, false, false, true, false, true};
  for (int batch = 0; batch < 200; ++batch) {
    const bool hard = batch % 4 == 3;
    if (hard)
      hard_batch(g, F);
    else
      deformed_batch(g, F);
    for (float& j : jp) j = float(g.uniform(0.8, 1.2));
    const bool* sp = hard ? skip_polar : nullptr;
    w[0] = std::fmax(w[0], tau_lanes<mpm::LinearMaterial>("linear", F, jp, nullptr, E, nu));
    w[1] = std::fmax(w[1], tau_lanes<mpm::CorotatedMaterial>("corotated", F, jp, sp, E, nu));
    w[2] = std::fmax(w[2], tau_lanes<mpm::NeoHookeanMaterial>("neohookean", F, jp, nullptr, E, nu));
    w[3] = std::fmax(w[3], tau_lanes<mpm::FluidMaterial>("fluid", F, jp, nullptr, E, nu));
    w[4] = std::fmax(w[4], tau_lanes<mpm::SnowMaterial>("snow", F, jp, sp, E, nu));
    w[5] = std::fmax(w[5], tau_lanes<mpm::SandMaterial>("sand", F, jp, hard ? skip_sand : nullptr, E, nu));
  }
  std::printf("  F16 tau vs scalar float: linear %.1e corotated %.1e neohookean %.1e fluid %.1e snow %.1e sand %.1e\n",
              w[0], w[1], w[2], w[3], w[4], w[5]);
}

[[gnu::noinline]] void check_projections() {
  Rng g{24};
  const mpm::SnowMaterial<F16> snow16(10, 0.3);
  const mpm::SnowMaterial<float> snow(10, 0.3);
  const mpm::SandMaterial<F16> sand16(10, 0.3);
  const mpm::SandMaterial<float> sand(10, 0.3);
  const mpm::FluidMaterial<F16> fluid16(10, 0.3);
  const mpm::FluidMaterial<float> fluid(10, 0.3);
  double wf = 0, wj = 0;
  Mat3<float> F[16];
  float jp[16];
  for (int batch = 0; batch < 200; ++batch) {
    deformed_batch(g, F);
    for (float& j : jp) j = float(g.uniform(0.5, 2));
    const Mat3<F16> P = pack(F);
    const F16 J = lanes_of(jp);
    const mpm::PlasticState<F16> s16 = snow16.project(P, J), d16 = sand16.project(P, J);
    const Mat3<F16> f16 = fluid16.project(P);
    for (int l = 0; l < 16; ++l) {
      const mpm::PlasticState<float> s = snow.project(F[l], jp[l]), d = sand.project(F[l], jp[l]);
      const double es = max_diff(lane(s16.F, l), s.F) / max_abs(s.F), ed = max_diff(lane(d16.F, l), d.F) / max_abs(d.F);
      const double ef = max_diff(lane(f16, l), fluid.project(F[l])) / max_abs(fluid.project(F[l]));
      const double js = std::fabs(lane(s16.jp, l) - s.jp) / s.jp, jd = std::fabs(lane(d16.jp, l) - d.jp) / d.jp;
      EXPECT_LE(es, kTol) << "snow F, lane " << l;
      EXPECT_LE(ed, kTol) << "sand F, lane " << l;
      EXPECT_LE(ef, kTol) << "fluid F, lane " << l;
      EXPECT_LE(js, kTol) << "snow jp, lane " << l;
      EXPECT_LE(jd, kTol) << "sand jp, lane " << l;
      wf = std::fmax(wf, std::fmax(es, std::fmax(ed, ef)));
      wj = std::fmax(wj, std::fmax(js, jd));
    }
  }
  std::printf("  F16 projections vs scalar float: F %.1e  jp %.1e\n", wf, wj);
}

TEST(MaterialsAvx512, NumberOps) {
  MPM_SKIP_WITHOUT_AVX512();
  check_number_ops();
}

TEST(SvdAvx512, MatchesScalarFloat) {
  MPM_SKIP_WITHOUT_AVX512();
  check_svd();
}

TEST(MaterialsAvx512, TauMatchesScalarFloat) {
  MPM_SKIP_WITHOUT_AVX512();
  check_tau();
}

TEST(MaterialsAvx512, ProjectionsMatchScalarFloat) {
  MPM_SKIP_WITHOUT_AVX512();
  check_projections();
}

// load_particles16 / store_particles16 with a mask of m lanes: the first m particles from
// i come in, lanes m..15 are zero; stores write exactly the first m particles' x, v, C, F
// (and jp when plastic) and leave the neighbours alone.
[[gnu::noinline]] void check_loads_stores() {
  const std::size_t n = 40;
  mpm::Particles<float> ps(n);
  auto value = [](int field, std::size_t p) { return float(field * 100 + int(p)) + 0.25f; };
  auto fields = [](mpm::Particles<float>& q) {
    std::vector<float*> f;
    for (int d = 0; d < 3; ++d) f.push_back(q.x(d)), f.push_back(q.v(d));
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) f.push_back(q.C(r, c)), f.push_back(q.F(r, c));
    f.push_back(q.jp());
    return f;
  };
  const std::vector<float*> fs = fields(ps);
  for (std::size_t k = 0; k < fs.size(); ++k)
    for (std::size_t p = 0; p < n; ++p) fs[k][p] = value(int(k), p);
  for (std::size_t p = 0; p < n; ++p) ps.mass()[p] = value(90, p), ps.volume()[p] = value(91, p);
  for (int m : {16, 9, 8, 1}) {
    const std::size_t i = 7;
    const __mmask16 mask = mpm::lane_mask16(m);
    const mpm::ParticleState<F16> p = mpm::load_particles16<true>(ps, i, mask);
    for (int l = 0; l < 16; ++l) {
      const float expect_x = l < m ? value(0, i + l) : 0.0f;
      EXPECT_EQ(lane(p.x[0], l), expect_x) << "m " << m << " lane " << l;
      EXPECT_EQ(lane(p.F(2, 1), l), l < m ? value(6 + 2 * 7 + 1, i + l) : 0.0f) << "m " << m << " lane " << l;
      EXPECT_EQ(lane(p.mass, l), l < m ? value(90, i + l) : 0.0f) << "m " << m << " lane " << l;
      EXPECT_EQ(lane(p.jp, l), l < m ? value(24, i + l) : 0.0f) << "m " << m << " lane " << l;
    }
    mpm::Particles<float> out(n);
    const std::vector<float*> fo = fields(out);
    for (float* f : fo)
      for (std::size_t q = 0; q < n; ++q) f[q] = -1.0f;
    mpm::store_particles16<true>(out, i, mask, p);
    for (std::size_t k = 0; k < fo.size(); ++k)
      for (std::size_t q = 0; q < n; ++q) {
        const bool inside = q >= i && q < i + std::size_t(m);
        EXPECT_EQ(fo[k][q], inside ? value(int(k), q) : -1.0f) << "m " << m << " field " << k << " particle " << q;
      }
  }
}

TEST(MaterialsAvx512, ParticleLoadsStores) {
  MPM_SKIP_WITHOUT_AVX512();
  check_loads_stores();
}

}  // namespace
