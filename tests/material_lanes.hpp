// The lane-by-lane checks of a float SIMD type's material code against scalar float, shared
// by tests/test_materials_avx2.cpp (F8) and tests/test_materials_avx512.cpp (F16): one
// particle per lane must give what the scalar code gives for it, to 1e-5 relative:
//   check_number_ops<L>   each operation of number_ops.hpp's set, per lane
//   check_svd<L>          Sigma, U and V on random F (U, V up to the sign pairs that leave
//                         U Sigma V^T alone), and on batches of hard lanes: Sigma, polar R,
//                         U Sigma V^T = F
//   check_tau<L>          every model's tau on random strongly deformed F (2 of every 8
//                         lanes inverted) and on the hard lanes
//   check_projections<L>  snow's, sand's and fluid's projections
// L describes the lanes: `using V` (the SIMD type), `n` (its lanes), `name` (for the
// printed summary) and `static V load(const float*)` (n unaligned floats).
// Everything here is code of the including file's target: a region (kernels/mpm/target.hpp)
// in mpm::avx2::material_lanes or mpm::avx512::material_lanes, so that no code of one file
// can be shared with another, or with baseline code, at link time.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>

#include "mpm/physics/materials/materials.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/target.hpp"

namespace mpm {
MPM_TARGET_BEGIN
namespace material_lanes {

using mpm::Mat3;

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
  return mpm::rotation_of_quaternion(q[0] * n, q[1] * n, q[2] * n, q[3] * n);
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
template <int N>
void deformed_batch(Rng& g, Mat3<float> (&F)[N]) {
  for (int l = 0; l < N; ++l) {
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
template <int N>
void hard_batch(Rng& g, Mat3<float> (&F)[N]) {
  for (int h = 0; h < N; h += 8) {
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

template <class L>
typename L::V lanes_of(const float* v) {
  return L::load(v);
}

template <class L>
Mat3<typename L::V> pack(const Mat3<float>* F) {
  Mat3<typename L::V> P;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      float a[L::n];
      for (int l = 0; l < L::n; ++l) a[l] = F[l](r, c);
      P(r, c) = L::load(a);
    }
  return P;
}

template <class V>
float lane(V x, int l) {
  alignas(64) float a[sizeof(V) / sizeof(float)];
  std::memcpy(a, &x, sizeof(V));
  return a[l];
}

template <class V>
Mat3<float> lane(const Mat3<V>& P, int l) {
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

// |got - exact| in units of the last place of float at exact (exact from double, whose
// rounding is 2^-29 of a float ulp).
inline double ulps_off(float got, double exact) {
  const float e = float(exact);
  const double ulp = double(std::nextafter(std::fabs(e), std::numeric_limits<float>::infinity())) - std::fabs(e);
  if (!std::isfinite(exact)) return got == e ? 0.0 : std::numeric_limits<double>::infinity();
  return std::fabs(double(got) - exact) / ulp;
}

// log, exp and cbrt (SLEEF, simd/vector_math.hpp) over the ranges the models use, every
// 1/512 of an octave (log-spaced), against double: ln of J and of singular values in
// [1e-6, 1e4] (kStrainFloor up), exp on [-80, 80] (kExpCap: snow's hardening, sand's volume
// and singular values), cbrt of J on [-1e4, -1e-6] and [1e-6, 1e4]. The largest error
// measured is printed; SLEEF's bound for these functions is 1.0 ulp.
template <class L>
[[gnu::noinline]] void check_transcendental_ranges() {
  using V = typename L::V;
  const auto scan = [](const char* what, double lo, double hi, bool geometric, auto fn, auto ref) {
    double worst = 0, at = 0;
    float x[L::n];
    int n = 0;
    const int steps = geometric ? int(512 * std::log2(hi / lo)) : 40000;
    for (int i = 0; i <= steps; ++i) {
      const double t = double(i) / steps;
      x[n++] = float(geometric ? lo * std::pow(hi / lo, t) : lo + (hi - lo) * t);
      if (n < L::n && i < steps) continue;
      const V y = fn(lanes_of<L>(x));
      for (int l = 0; l < n; ++l) {
        const double u = ulps_off(lane(y, l), ref(double(x[l])));
        if (u > worst) worst = u, at = x[l];
      }
      n = 0;
    }
    EXPECT_LE(worst, 1.0) << what << " at " << at;
    std::printf("  %s %-28s max error %.3f ulp (at %.6g)\n", L::name, what, worst, at);
  };
  scan("log on [1e-6, 1e4]", 1e-6, 1e4, true, [](V v) { return mpm::log_of(v); }, [](double v) { return std::log(v); });
  scan("exp on [-80, 80]", -80, 80, false, [](V v) { return mpm::exp_of(v); }, [](double v) { return std::exp(v); });
  scan("cbrt on [1e-6, 1e4]", 1e-6, 1e4, true, [](V v) { return mpm::cbrt_of(v); }, [](double v) { return std::cbrt(v); });
  scan("cbrt on [-1e4, -1e-6]", -1e4, -1e-6, false, [](V v) { return mpm::cbrt_of(v); },
       [](double v) { return std::cbrt(v); });
}

template <class L>
[[gnu::noinline]] void check_number_ops() {
  using V = typename L::V;
  Rng g{21};
  for (int batch = 0; batch < 100; ++batch) {
    float a[L::n], b[L::n];
    for (int l = 0; l < L::n; ++l) {
      a[l] = float(g.uniform(-10, 10));
      b[l] = float(g.uniform(-10, 10));
    }
    a[0] = 0.0f, a[1] = -0.0f, b[2] = a[2];  // zeros, a tie
    const V x = lanes_of<L>(a), y = lanes_of<L>(b);
    const V sel = mpm::select(x < y, x, y), sel_le = mpm::select(x <= y, x, y), sel_gt = mpm::select(x > y, x, y),
             sel_ge = mpm::select(x >= y, x, y);
    const V ax = mpm::abs_of(x), mx = mpm::max_of(x, y), mn = mpm::min_of(x, y);
    const V sq = mpm::sqrt_of(ax), rs = mpm::rsqrt_of(mpm::max_of(ax, mpm::min_normal(ax)));
    const V lg = mpm::log_of(mpm::max_of(ax, V(1e-6))), ex = mpm::exp_of(x), cb = mpm::cbrt_of(x);
    for (int l = 0; l < L::n; ++l) {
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
      EXPECT_LE(ulps_off(lane(lg, l), std::log(double(std::fmax(ap, 1e-6f)))), 1.0);
      EXPECT_LE(ulps_off(lane(ex, l), std::exp(double(p))), 1.0);
      EXPECT_LE(ulps_off(lane(cb, l), std::cbrt(double(p))), 1.0);  // negative lanes too
    }
  }
  check_transcendental_ranges<L>();
}

// The SVD of each lane against svd3<float>. U and V are unique only up to flipping the
// signs of u_i, v_i together in two columns, and a column only where its singular value is
// apart from the others (it is then as accurate as eps sigma_0 / gap): compare columns
// whose gap is >= 5 % of sigma_0, after matching those signs. Polar R is compared where it
// is well conditioned: sigma_1 + sigma_2 (det F > 0), sigma_1 - |sigma_2| (det F < 0)
// >= 5 % of sigma_0.
template <class V>
void compare_svd_lane(const Mat3<float>& F, const mpm::Svd3<V>& dv, int l, double& worst_sigma, double& worst_uv,
                      double& worst_polar, int& columns) {
  const mpm::Svd3<float> d = mpm::svd3(F);
  const Mat3<float> Uv = lane(dv.U, l), Vv = lane(dv.V, l);
  const float sv[3] = {lane(dv.sigma[0], l), lane(dv.sigma[1], l), lane(dv.sigma[2], l)};
  const double scale = std::fmax(max_abs(F), 1e-30), s0 = std::fmax(double(d.sigma[0]), 1e-30);
  for (int i = 0; i < 3; ++i) {
    const double e = std::fabs(double(sv[i]) - double(d.sigma[i])) / s0;
    EXPECT_LE(e, kTol) << "lane " << l << " sigma " << i;
    worst_sigma = std::fmax(worst_sigma, e);
  }
  // The SIMD result on its own: reconstruction and orthonormality.
  EXPECT_LE(max_diff(mpm::mul_udvt(Uv, sv, Vv), F) / scale, kTol) << "lane " << l;
  EXPECT_LE(max_diff(mpm::matmul(mpm::transpose(Uv), Uv), Mat3<float>::identity()), kTol) << "lane " << l;
  EXPECT_LE(max_diff(mpm::matmul(mpm::transpose(Vv), Vv), Mat3<float>::identity()), kTol) << "lane " << l;
  EXPECT_NEAR(mpm::det(Uv), 1.0f, kTol) << "lane " << l;
  EXPECT_NEAR(mpm::det(Vv), 1.0f, kTol) << "lane " << l;
  for (int c = 0; c < 3; ++c) {
    double gap = 1e30;
    for (int j = 0; j < 3; ++j)
      if (j != c) gap = std::fmin(gap, std::fabs(std::fabs(double(d.sigma[c])) - std::fabs(double(d.sigma[j]))));
    if (gap < 0.05 * s0) continue;
    ++columns;
    double dot = 0;
    for (int r = 0; r < 3; ++r) dot += double(Vv(r, c)) * double(d.V(r, c));
    const double sign = dot < 0 ? -1 : 1;
    for (int r = 0; r < 3; ++r) {
      const double e = std::fmax(std::fabs(double(Uv(r, c)) - sign * double(d.U(r, c))),
                                 std::fabs(double(Vv(r, c)) - sign * double(d.V(r, c))));
      EXPECT_LE(e, kTol) << "lane " << l << " column " << c;
      worst_uv = std::fmax(worst_uv, e);
    }
  }
  const double polar_gap = d.sigma[2] >= 0 ? double(d.sigma[1]) + double(d.sigma[2])
                                           : double(d.sigma[1]) - std::fabs(double(d.sigma[2]));
  if (polar_gap >= 0.05 * s0) {
    const double e = max_diff(mpm::mul_abt(Uv, Vv), mpm::mul_abt(d.U, d.V));
    EXPECT_LE(e, kTol) << "lane " << l;
    worst_polar = std::fmax(worst_polar, e);
  }
}

template <class L>
[[gnu::noinline]] void check_svd() {
  using V = typename L::V;
  Rng g{22};
  double ws = 0, wuv = 0, wp = 0;
  int columns = 0;
  Mat3<float> F[L::n];
  for (int batch = 0; batch < 500; ++batch) {
    for (auto& f : F) f = random_entries(g);
    const mpm::Svd3<V> dv = mpm::svd3(pack<L>(F));
    for (int l = 0; l < L::n; ++l) compare_svd_lane(F[l], dv, l, ws, wuv, wp, columns);
  }
  EXPECT_TRUE(columns > 500 * L::n * 3 / 2) << columns;  // most columns are compared
  std::printf("  %s svd, random:     sigma %.1e  U, V %.1e (%d of %d columns)  polar R %.1e (vs scalar float)\n", L::name,
              ws, wuv, columns, 500 * L::n * 3, wp);
  ws = wuv = wp = 0;
  columns = 0;
  for (int batch = 0; batch < 100; ++batch) {
    hard_batch(g, F);
    const mpm::Svd3<V> dv = mpm::svd3(pack<L>(F));
    for (int l = 0; l < L::n; ++l) compare_svd_lane(F[l], dv, l, ws, wuv, wp, columns);
  }
  std::printf("  %s svd, hard lanes: sigma %.1e  U, V %.1e (%d columns)  polar R %.1e (vs scalar float)\n", L::name, ws,
              wuv, columns, wp);
}

// The SVD warm-started from the last one's V (svd3_from), as sand's G2P runs it: every lane
// of F_next = (I + E) F, E up to 1e-3, from the quaternion of F's SVD, against scalar float's
// cold svd3 of F_next; random and hard lanes, and guesses of the identity and of an unrelated
// rotation. Then the lanes' independence: a lane's factors are the same bits whether its
// batch mates converged with it or swept on (a hard lane 0 that needs every sweep).
// One step of a warm-start check: F_next = (I + E) F, E's entries uniform in [-1e-3, 1e-3].
inline Mat3<float> stepped(Rng& g, const Mat3<float>& A) {
  Mat3<float> E = Mat3<float>::identity();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) E(r, c) += float(g.uniform(-1e-3, 1e-3));
  return mpm::matmul(E, A);
}

// The warm-start checks' batch number `batch`: hard lanes every third, else random entries or
// elastic singular values.
template <int N>
void warm_batch(Rng& g, int batch, Mat3<float> (&F)[N]) {
  if (batch % 3 == 2)
    hard_batch(g, F);
  else
    for (auto& f : F) f = batch % 3 ? random_entries(g) : with_values(g, g.uniform(0.7, 1.4), g.uniform(0.7, 1.4), g.uniform(0.7, 1.4));
}

template <class L>
[[gnu::noinline]] void check_warm_svd() {
  using V = typename L::V;
  Rng g{23};
  double ws = 0, wuv = 0, wp = 0;
  int columns = 0, sweeps_warm = 0, batches = 0;
  Mat3<float> F[L::n], Fn[L::n];
  for (int batch = 0; batch < 300; ++batch) {
    warm_batch(g, batch, F);
    for (int l = 0; l < L::n; ++l) Fn[l] = stepped(g, F[l]);
    V q[4] = {V(1.0f), V(0.0f), V(0.0f), V(0.0f)};
    if (batch % 10 == 9) {  // a guess unrelated to F: any rotation is a valid start
      const float h = 0.5f;
      q[0] = q[1] = q[2] = q[3] = V(h);
    } else {
      (void)mpm::svd3_from(pack<L>(F), q);  // the cold start, leaving F's V in q
    }
    int sweeps = 0;
    const mpm::Svd3<V> dv = mpm::svd3_from(pack<L>(Fn), q, &sweeps);
    sweeps_warm += sweeps;
    ++batches;
    for (int l = 0; l < L::n; ++l) {
      compare_svd_lane(Fn[l], dv, l, ws, wuv, wp, columns);
      const double qn = double(lane(q[0], l)) * lane(q[0], l) + double(lane(q[1], l)) * lane(q[1], l) +
                        double(lane(q[2], l)) * lane(q[2], l) + double(lane(q[3], l)) * lane(q[3], l);
      EXPECT_NEAR(qn, 1.0, 1e-6) << "lane " << l << ": the quaternion left for the next step is not unit";
    }
  }
  std::printf("  %s warm svd:        sigma %.1e  U, V %.1e (%d columns)  polar R %.1e (vs scalar float), %.2f sweeps a batch\n",
              L::name, ws, wuv, columns, wp, double(sweeps_warm) / batches);

  // Independence of the lanes.
  for (auto& f : F) f = with_values(g, g.uniform(0.7, 1.4), g.uniform(0.7, 1.4), g.uniform(0.7, 1.4));
  V q[4] = {V(1.0f), V(0.0f), V(0.0f), V(0.0f)};
  (void)mpm::svd3_from(pack<L>(F), q);
  for (int l = 0; l < L::n; ++l) Fn[l] = stepped(g, F[l]);
  Mat3<float> Fa[L::n], Fb[L::n];
  alignas(64) float qa[4][L::n], qb[4][L::n];
  for (int l = 0; l < L::n; ++l) {
    Fa[l] = Fb[l] = Fn[l];
    for (int e = 0; e < 4; ++e) qa[e][l] = qb[e][l] = lane(q[e], l);
  }
  Fa[0] = random_entries(g);  // lane 0 of batch a: a cold start that needs every sweep
  for (int e = 0; e < 4; ++e) qa[e][0] = e == 0 ? 1.0f : 0.0f;
  Fb[0] = Fn[1];  // batch b: lane 0 a copy of lane 1, everything near convergence
  for (int e = 0; e < 4; ++e) qb[e][0] = qb[e][1];
  V va[4], vb[4];
  for (int e = 0; e < 4; ++e) va[e] = lanes_of<L>(qa[e]), vb[e] = lanes_of<L>(qb[e]);
  int sa = 0, sb = 0;
  const mpm::Svd3<V> da = mpm::svd3_from(pack<L>(Fa), va, &sa), db = mpm::svd3_from(pack<L>(Fb), vb, &sb);
  EXPECT_GT(sa, sb) << "batch a should sweep longer than batch b: the check tests nothing";
  for (int l = 1; l < L::n; ++l) {
    EXPECT_EQ(max_diff(lane(da.U, l), lane(db.U, l)), 0.0) << "lane " << l;
    EXPECT_EQ(max_diff(lane(da.V, l), lane(db.V, l)), 0.0) << "lane " << l;
    for (int i = 0; i < 3; ++i) EXPECT_EQ(lane(da.sigma[i], l), lane(db.sigma[i], l)) << "lane " << l;
    for (int e = 0; e < 4; ++e) EXPECT_EQ(lane(va[e], l), lane(vb[e], l)) << "lane " << l;
  }
}

// rotation_from per lane (corotated's rotation in a layout that carries it): one step
// F_next = (I + E) F, E up to 1e-3, from the quaternion of F's rotation, against scalar
// float's rotation_of of F_next; random and hard lanes (inverted, singular, scaled: the
// fallback), and guesses of the identity and of an unrelated rotation. Then the lanes'
// independence: a lane's R and quaternion are the same bits whether its batch mates stopped
// with it or iterated on (a lane 0 from a far guess).
template <class L>
[[gnu::noinline]] void check_warm_rotation() {
  using V = typename L::V;
  Rng g{29};
  double worst = 0;
  int iterations = 0, batches = 0;
  Mat3<float> F[L::n], Fn[L::n];
  for (int batch = 0; batch < 300; ++batch) {
    warm_batch(g, batch, F);
    for (int l = 0; l < L::n; ++l) Fn[l] = stepped(g, F[l]);
    V q[4] = {V(1.0f), V(0.0f), V(0.0f), V(0.0f)};
    if (batch % 10 == 9) {
      q[0] = q[1] = q[2] = q[3] = V(0.5f);
    } else {
      (void)mpm::rotation_from(pack<L>(F), q);  // from the identity, leaving F's R in q
    }
    int it = 0;
    const Mat3<V> Rv = mpm::rotation_from(pack<L>(Fn), q, &it);
    iterations += it;
    ++batches;
    for (int l = 0; l < L::n; ++l) {
      const Mat3<float> R = lane(Rv, l);
      const Mat3<float> Rs = mpm::rotation_of(Fn[l]);
      Mat3<double> Fd;
      for (int e = 0; e < 9; ++e) Fd(e / 3, e % 3) = Fn[l](e / 3, e % 3);
      const mpm::Svd3<double> d = mpm::svd3(Fd);
      EXPECT_TRUE(std::isfinite(max_abs(R))) << "lane " << l;
      // R is fixed by F where no pair sigma_i + sigma_j (sigma_2 signed) is near 0; its rounding
      // grows as 1 / (sigma_1 + sigma_2) (the inverted lanes near (1, 1, -1): 1e-3 gives 7e-5).
      if (d.sigma[1] + d.sigma[2] > 1e-2 * d.sigma[0]) {
        const double e = max_diff(R, Rs);
        EXPECT_LE(e, 2e-4) << "lane " << l;
        worst = std::max(worst, e);
      }
      const double qn = double(lane(q[0], l)) * lane(q[0], l) + double(lane(q[1], l)) * lane(q[1], l) +
                        double(lane(q[2], l)) * lane(q[2], l) + double(lane(q[3], l)) * lane(q[3], l);
      EXPECT_NEAR(qn, 1.0, 1e-6) << "lane " << l << ": the quaternion left for the next step is not unit";
    }
  }
  std::printf("  %s warm rotation:   R %.1e (vs scalar float rotation_of), %.2f iterations a batch\n", L::name, worst,
              double(iterations) / batches);

  // Independence of the lanes.
  for (auto& f : F) f = with_values(g, g.uniform(0.7, 1.4), g.uniform(0.7, 1.4), g.uniform(0.7, 1.4));
  V q[4] = {V(1.0f), V(0.0f), V(0.0f), V(0.0f)};
  (void)mpm::rotation_from(pack<L>(F), q);
  for (int l = 0; l < L::n; ++l) Fn[l] = stepped(g, F[l]);
  alignas(64) float qa[4][L::n], qb[4][L::n];
  for (int l = 0; l < L::n; ++l)
    for (int e = 0; e < 4; ++e) qa[e][l] = qb[e][l] = lane(q[e], l);
  for (int e = 0; e < 4; ++e) qa[e][0] = 0.5f;  // lane 0 of batch a: 120 degrees off, many iterations
  V va[4], vb[4];
  for (int e = 0; e < 4; ++e) va[e] = lanes_of<L>(qa[e]), vb[e] = lanes_of<L>(qb[e]);
  int ia = 0, ib = 0;
  const Mat3<V> Ra = mpm::rotation_from(pack<L>(Fn), va, &ia), Rb = mpm::rotation_from(pack<L>(Fn), vb, &ib);
  EXPECT_GT(ia, ib) << "batch a should iterate longer than batch b: the check tests nothing";
  for (int l = 1; l < L::n; ++l) {
    EXPECT_EQ(max_diff(lane(Ra, l), lane(Rb, l)), 0.0) << "lane " << l;
    for (int e = 0; e < 4; ++e) EXPECT_EQ(lane(va[e], l), lane(vb[e], l)) << "lane " << l;
  }
}

// tau of a model per lane, SIMD against float: |difference| / max(max|tau|, E). The floor E
// (the modulus) measures lanes where tau ~ 0 (F = I, F = R) by the stress scale. Lanes with
// skip[l] set are only checked to be finite.
template <class L, template <class> class Model>
double tau_lanes(const char* name, const Mat3<float>* F, const float* jp, const bool* skip, double E, double nu) {
  using V = typename L::V;
  const Model<V> mv(E, nu);
  const Model<float> m(E, nu);
  const Mat3<V> Fv = pack<L>(F);
  constexpr bool plastic = requires { m.tau(F[0], 1.0f); };
  Mat3<V> tv;
  if constexpr (plastic)
    tv = mv.tau(Fv, lanes_of<L>(jp));
  else
    tv = mv.tau(Fv);
  double worst = 0;
  for (int l = 0; l < L::n; ++l) {
    Mat3<float> t;
    if constexpr (plastic)
      t = m.tau(F[l], jp[l]);
    else
      t = m.tau(F[l]);
    const Mat3<float> tvl = lane(tv, l);
    EXPECT_TRUE(std::isfinite(max_abs(tvl))) << name << " lane " << l;
    if (skip && skip[l]) continue;
    const double e = max_diff(tvl, t) / std::fmax(max_abs(t), E);
    EXPECT_LE(e, kTol) << name << " lane " << l;
    worst = std::fmax(worst, e);
  }
  return worst;
}

template <class L>
[[gnu::noinline]] void check_tau() {
  Rng g{23};
  const double E = 10, nu = 0.3;
  double w[6] = {0, 0, 0, 0, 0, 0};
  Mat3<float> F[L::n];
  float jp[L::n];
  // Hard lanes where tau is no function of F or not one float can resolve: the reflection
  // (lane 7 of every 8, sigma = (1, 1, -1): which axis is inverted is arbitrary, so R is)
  // for the models through the polar decomposition; and for sand also sigma = 1e-6 (lane 5
  // of every 8: ln sigma of a value float knows only to about 1e-7 absolute).
  bool skip_polar[L::n], skip_sand[L::n];
  for (int l = 0; l < L::n; ++l) {
    skip_polar[l] = l % 8 == 7;
    skip_sand[l] = l % 8 == 7 || l % 8 == 5;
  }
  for (int batch = 0; batch < 200; ++batch) {
    const bool hard = batch % 4 == 3;
    if (hard)
      hard_batch(g, F);
    else
      deformed_batch(g, F);
    for (float& j : jp) j = float(g.uniform(0.8, 1.2));
    const bool* sp = hard ? skip_polar : nullptr;
    w[0] = std::fmax(w[0], tau_lanes<L, mpm::LinearMaterial>("linear", F, jp, nullptr, E, nu));
    w[1] = std::fmax(w[1], tau_lanes<L, mpm::CorotatedMaterial>("corotated", F, jp, sp, E, nu));
    w[2] = std::fmax(w[2], tau_lanes<L, mpm::NeoHookeanMaterial>("neohookean", F, jp, nullptr, E, nu));
    w[3] = std::fmax(w[3], tau_lanes<L, mpm::FluidMaterial>("fluid", F, jp, nullptr, E, nu));
    w[4] = std::fmax(w[4], tau_lanes<L, mpm::SnowMaterial>("snow", F, jp, sp, E, nu));
    w[5] = std::fmax(w[5], tau_lanes<L, mpm::SandMaterial>("sand", F, jp, hard ? skip_sand : nullptr, E, nu));
  }
  std::printf("  %s tau vs scalar float: linear %.1e corotated %.1e neohookean %.1e fluid %.1e snow %.1e sand %.1e\n",
              L::name, w[0], w[1], w[2], w[3], w[4], w[5]);
}

template <class L>
[[gnu::noinline]] void check_projections() {
  using V = typename L::V;
  Rng g{24};
  const mpm::SnowMaterial<V> snow_v(10, 0.3);
  const mpm::SnowMaterial<float> snow(10, 0.3);
  const mpm::SandMaterial<V> sand_v(10, 0.3);
  const mpm::SandMaterial<float> sand(10, 0.3);
  const mpm::FluidMaterial<V> fluid_v(10, 0.3);
  const mpm::FluidMaterial<float> fluid(10, 0.3);
  double wf = 0, wj = 0;
  Mat3<float> F[L::n];
  float jp[L::n];
  for (int batch = 0; batch < 200; ++batch) {
    deformed_batch(g, F);
    for (float& j : jp) j = float(g.uniform(0.5, 2));
    const Mat3<V> P = pack<L>(F);
    const V J = lanes_of<L>(jp);
    const mpm::PlasticState<V> sv = snow_v.project(P, J), dv = sand_v.project(P, J);
    const Mat3<V> fv = fluid_v.project(P);
    for (int l = 0; l < L::n; ++l) {
      const mpm::PlasticState<float> s = snow.project(F[l], jp[l]), d = sand.project(F[l], jp[l]);
      const double es = max_diff(lane(sv.F, l), s.F) / max_abs(s.F), ed = max_diff(lane(dv.F, l), d.F) / max_abs(d.F);
      const double ef = max_diff(lane(fv, l), fluid.project(F[l])) / max_abs(fluid.project(F[l]));
      const double js = std::fabs(lane(sv.jp, l) - s.jp) / s.jp, jd = std::fabs(lane(dv.jp, l) - d.jp) / d.jp;
      EXPECT_LE(es, kTol) << "snow F, lane " << l;
      EXPECT_LE(ed, kTol) << "sand F, lane " << l;
      EXPECT_LE(ef, kTol) << "fluid F, lane " << l;
      EXPECT_LE(js, kTol) << "snow jp, lane " << l;
      EXPECT_LE(jd, kTol) << "sand jp, lane " << l;
      wf = std::fmax(wf, std::fmax(es, std::fmax(ed, ef)));
      wj = std::fmax(wj, std::fmax(js, jd));
    }
  }
  std::printf("  %s projections vs scalar float: F %.1e  jp %.1e\n", L::name, wf, wj);
}

}  // namespace material_lanes
MPM_TARGET_END
}  // namespace mpm

// The four lane tests of a SIMD type as baseline TESTs (outside the region) that ask the
// processor first and skip where it lacks `isa`: suite.NumberOps, svd_suite.MatchesScalarFloat,
// suite.TauMatchesScalarFloat, suite.ProjectionsMatchScalarFloat.
#define MPM_MATERIAL_LANE_TEST(suite, name, check, lanes, isa, why) \
  TEST(suite, name) {                                              \
    if (!mpm::isa_available(isa)) GTEST_SKIP() << why;             \
    mpm::material_lanes::check<lanes>();                           \
  }
#define MPM_MATERIAL_LANE_TESTS(suite, svd_suite, lanes, isa, why)                             \
  MPM_MATERIAL_LANE_TEST(suite, NumberOps, check_number_ops, lanes, isa, why)                  \
  MPM_MATERIAL_LANE_TEST(svd_suite, MatchesScalarFloat, check_svd, lanes, isa, why)            \
  MPM_MATERIAL_LANE_TEST(svd_suite, WarmStartMatchesScalarFloat, check_warm_svd, lanes, isa, why) \
  MPM_MATERIAL_LANE_TEST(svd_suite, WarmRotationMatchesScalarFloat, check_warm_rotation, lanes, isa, why) \
  MPM_MATERIAL_LANE_TEST(suite, TauMatchesScalarFloat, check_tau, lanes, isa, why)             \
  MPM_MATERIAL_LANE_TEST(suite, ProjectionsMatchScalarFloat, check_projections, lanes, isa, why)
