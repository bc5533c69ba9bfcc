// The materials of docs/design.md §9 (kernels/mpm/physics/materials/materials.hpp) and the 3x3 SVD and polar
// decomposition under them (kernels/mpm/physics/materials/svd3.hpp), in float and double:
//   Svd3Test:        U Sigma V^T = F, U and V orthonormal with det +1, sorted values, the
//                    sign of det F on sigma_2, finite, on random F, rotations, two and three
//                    equal singular values, a singular value 1e-6, rank 2 and rank 1,
//                    inverted F, F = 0, F = I, and F scaled by 1e-30 and 1e30; polar R is a
//                    rotation and R S = F. Each case prints its measured errors. WarmStart:
//                    every case through svd3_from from three kinds of guess, and sequences of
//                    steps each warm-started from the last, with fewer sweeps than svd3's.
//                    RotationWarmStart: rotation_from the same way, against polar()'s R.
//   MaterialsFd:     tau = (d psi / dF) F^T by a central difference of each model's energy
//                    (double; relative error <= 1e-6) near I and strongly deformed.
//   MaterialsTest:   E = 0 gives tau = 0; every model but linear is stress-free at F = R;
//                    the guards (J <= 0, sigma <= 0, a large xi) give finite stress; J - 1
//                    and ln J keep small strains; the plastic projections keep det F > 0 and jp > 0
//                    over many random steps and land on their yield surfaces; fluid's F.
// tests/test_materials_avx2.cpp checks the F8 (eight-lane) path against these.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <array>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "mpm/harness/random_matrices.hpp"
#include "mpm/physics/materials/materials.hpp"
#include "mpm/physics/materials/svd3.hpp"

namespace {

using mpm::Mat3;

template <class T>
Mat3<T> to(const Mat3<double>& A) {
  Mat3<T> B;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) B(r, c) = T(A(r, c));
  return B;
}

template <class T>
Mat3<double> to_d(const Mat3<T>& A) {
  Mat3<double> B;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) B(r, c) = double(A(r, c));
  return B;
}

double max_abs(const Mat3<double>& A) {
  double m = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m = std::max(m, std::fabs(A(r, c)));
  return m;
}

double max_diff(const Mat3<double>& A, const Mat3<double>& B) {
  double m = 0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m = std::max(m, std::fabs(A(r, c) - B(r, c)));
  return m;
}

bool finite(const Mat3<double>& A) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(A(r, c))) return false;
  return true;
}

// |A^T A - I|_max
double orthonormality(const Mat3<double>& A) {
  Mat3<double> AtA = mpm::matmul(mpm::transpose(A), A);
  return max_diff(AtA, Mat3<double>::identity());
}

// A uniformly random rotation, and R1 diag(s) R2^T: an F with known singular values s
// (mpm/harness/random_matrices.hpp).
Mat3<double> random_rotation(std::mt19937_64& rng) { return mpm::random_rotation(rng); }
Mat3<double> with_values(std::mt19937_64& rng, double s0, double s1, double s2) {
  return mpm::with_singular_values(rng, s0, s1, s2);
}

Mat3<double> random_entries(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  Mat3<double> F;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F(r, c) = u(rng);
  return F;
}

Mat3<double> near_identity(std::mt19937_64& rng, double amp) {
  Mat3<double> F = random_entries(rng, -amp, amp);
  for (int i = 0; i < 3; ++i) F(i, i) += 1.0;
  return F;
}

// Strongly deformed, det > 0: singular values in [0.3, 3], random rotations.
Mat3<double> deformed(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(std::log(0.3), std::log(3.0));
  return with_values(rng, std::exp(u(rng)), std::exp(u(rng)), std::exp(u(rng)));
}

Mat3<double> diag(double a, double b, double c) {
  Mat3<double> F = Mat3<double>::zero();
  F(0, 0) = a, F(1, 1) = b, F(2, 2) = c;
  return F;
}

template <class T>
constexpr double tol() {
  return std::is_same_v<T, float> ? 1e-5 : 1e-12;
}
template <class T>
constexpr const char* type_name() {
  return std::is_same_v<T, float> ? "float" : "double";
}

// ---------------------------------------------------------------------------------------
// SVD and polar decomposition.

struct SvdErrors {
  double recon = 0, ortho = 0, det = 0, sigma = -1, polar = 0;  // sigma < 0: not measured
  void merge(const SvdErrors& e) {
    recon = std::max(recon, e.recon);
    ortho = std::max(ortho, e.ortho);
    det = std::max(det, e.det);
    sigma = std::max(sigma, e.sigma);
    polar = std::max(polar, e.polar);
  }
};

// How check_svd decomposes: svd3 (cold), or svd3_from warm-started from the identity, from a
// rotation unrelated to F, or from its own V (a second call with the quaternion the first
// left: the guess is exact, the path of a particle whose F did not change). Svd3Test.WarmStart
// runs every case below in each warm mode.
enum class Start { cold, identity, unrelated, own };
Start g_start = Start::cold;
const char* start_name() {
  switch (g_start) {
    case Start::cold: return "";
    case Start::identity: return "warm from I: ";
    case Start::unrelated: return "warm, unrelated: ";
    case Start::own: return "warm from own V: ";
  }
  return "";
}

template <class T>
mpm::Svd3<T> decompose(const Mat3<T>& F) {
  if (g_start == Start::cold) return mpm::svd3(F);
  T q[4] = {T(1), T(0), T(0), T(0)};
  if (g_start == Start::unrelated) q[0] = q[1] = q[2] = q[3] = T(0.5);  // 120 degrees about (1, 1, 1)
  if (g_start == Start::own) (void)mpm::svd3_from(F, q);
  const mpm::Svd3<T> d = mpm::svd3_from(F, q);
  EXPECT_NEAR(double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2] + double(q[3]) * q[3], 1.0, tol<T>())
      << "the quaternion left for the next call is not unit";
  return d;
}

// Checks one F (given in double, rounded to T); `expected`, if given, the exact singular
// values of the double F. Errors are relative to max|F_ij| (sigma: to sigma_0).
template <class T>
SvdErrors check_svd(const Mat3<double>& F_exact, const double* expected = nullptr) {
  const Mat3<T> Ft = to<T>(F_exact);
  const Mat3<double> F = to_d(Ft);  // the matrix actually decomposed
  const double scale = std::max(max_abs(F), std::numeric_limits<double>::min());
  const mpm::Svd3<T> d = decompose(Ft);
  const Mat3<double> U = to_d(d.U), V = to_d(d.V);
  const double s[3] = {double(d.sigma[0]), double(d.sigma[1]), double(d.sigma[2])};
  SvdErrors e;
  EXPECT_TRUE(finite(U) && finite(V) && std::isfinite(s[0]) && std::isfinite(s[1]) && std::isfinite(s[2]));
  e.recon = max_diff(mpm::mul_udvt(U, s, V), F) / scale;
  e.ortho = std::max(orthonormality(U), orthonormality(V));
  e.det = std::max(std::fabs(mpm::det(U) - 1), std::fabs(mpm::det(V) - 1));
  const double t = tol<T>();
  EXPECT_LE(e.recon, t);
  EXPECT_LE(e.ortho, t);
  EXPECT_LE(e.det, t);
  // Sorted: sigma_0 >= sigma_1 >= |sigma_2|; sigma_0, sigma_1 >= 0.
  EXPECT_GE(s[1], -t * scale);
  EXPECT_GE(s[0] - s[1], -t * scale);
  EXPECT_GE(s[1] - std::fabs(s[2]), -t * scale);
  // det F's sign on sigma_2, where det F is clearly away from 0.
  const double detF = mpm::det(F);
  if (std::fabs(detF) > 1e-3 * scale * scale * scale) {
    EXPECT_EQ(detF < 0, s[2] < 0) << "det F = " << detF;
  }
  if (expected) {
    const double s0 = std::max(std::fabs(expected[0]), std::numeric_limits<double>::min());
    e.sigma = 0;
    for (int i = 0; i < 3; ++i) e.sigma = std::max(e.sigma, std::fabs(s[i] - expected[i]) / s0);
    EXPECT_LE(e.sigma, t);
  }
  // Polar: R a rotation, S symmetric, R S = F.
  const mpm::Polar3<T> p = mpm::polar(Ft);
  const Mat3<double> R = to_d(p.R), S = to_d(p.S);
  EXPECT_TRUE(finite(R) && finite(S));
  e.polar = std::max({orthonormality(R), std::fabs(mpm::det(R) - 1), max_diff(mpm::matmul(R, S), F) / scale,
                      max_diff(S, mpm::transpose(S)) / scale});
  EXPECT_LE(e.polar, t);
  return e;
}

template <class T>
void report(const char* what, const SvdErrors& e) {
  char sigma[16] = "   -   ";
  if (e.sigma >= 0) std::snprintf(sigma, sizeof sigma, "%.1e", e.sigma);
  const std::string label = std::string(start_name()) + what;
  std::printf("  svd %-6s %-50s recon %.1e ortho %.1e det %.1e sigma %s polar %.1e\n", type_name<T>(), label.c_str(), e.recon,
              e.ortho, e.det, sigma, e.polar);
}

template <class T>
class Svd3Test : public ::testing::Test {};
using Types = ::testing::Types<float, double>;
TYPED_TEST_SUITE(Svd3Test, Types);

template <class TypeParam>
void svd_case_random_f() {
  std::mt19937_64 rng(1);
  SvdErrors all;
  for (int i = 0; i < 20000; ++i) all.merge(check_svd<TypeParam>(random_entries(rng, -1, 1)));
  report<TypeParam>("random entries in [-1, 1]", all);
  SvdErrors known;
  for (int i = 0; i < 2000; ++i) {
    std::uniform_real_distribution<double> u(0.1, 3.0);
    double s[3] = {u(rng), u(rng), u(rng)};
    std::sort(s, s + 3, std::greater<>());
    if (i % 2) s[2] = -s[2];  // inverted
    known.merge(check_svd<TypeParam>(with_values(rng, s[0], s[1], s[2]), s));
  }
  report<TypeParam>("known values in [0.1, 3], +- det", known);
}
TYPED_TEST(Svd3Test, RandomF) { svd_case_random_f<TypeParam>(); }

template <class TypeParam>
void svd_case_rotations() {
  std::mt19937_64 rng(2);
  SvdErrors all;
  const double one[3] = {1, 1, 1};
  for (int i = 0; i < 2000; ++i) {
    const Mat3<double> R = random_rotation(rng);
    all.merge(check_svd<TypeParam>(R, one));
    // The polar decomposition of a rotation is (R, I).
    const mpm::Polar3<TypeParam> p = mpm::polar(to<TypeParam>(R));
    EXPECT_LE(max_diff(to_d(p.R), to_d(to<TypeParam>(R))), tol<TypeParam>());
    EXPECT_LE(max_diff(to_d(p.S), Mat3<double>::identity()), tol<TypeParam>());
  }
  report<TypeParam>("rotations", all);
}
TYPED_TEST(Svd3Test, Rotations) { svd_case_rotations<TypeParam>(); }

template <class TypeParam>
void svd_case_repeated_values() {
  std::mt19937_64 rng(3);
  const double cases[][3] = {{2, 2, 0.5}, {2, 0.5, 0.5}, {1.5, 1.5, 1.5}, {1, 1, -1}, {2, 2, -2}, {1, 1e-6, 1e-6}};
  for (const auto& s : cases) {
    // Diagonal (no rotation to find) and rotated.
    SvdErrors e = check_svd<TypeParam>(diag(s[0], s[1], s[2]), s);
    for (int i = 0; i < 500; ++i) e.merge(check_svd<TypeParam>(with_values(rng, s[0], s[1], s[2]), s));
    char what[64];
    std::snprintf(what, sizeof what, "repeated (%g, %g, %g)", s[0], s[1], s[2]);
    report<TypeParam>(what, e);
  }
  // Diagonal permutations and signs.
  const double two[3] = {2, 2, 0.5};
  check_svd<TypeParam>(diag(0.5, 2, 2), two);
  const double minus[3] = {2, 2, -0.5};
  check_svd<TypeParam>(diag(2, -0.5, 2), minus);
  check_svd<TypeParam>(diag(-2, -0.5, -2), minus);
}
TYPED_TEST(Svd3Test, RepeatedValues) { svd_case_repeated_values<TypeParam>(); }

template <class TypeParam>
void svd_case_near_singular_and_singular() {
  std::mt19937_64 rng(4);
  const double cases[][3] = {{1, 0.5, 1e-6}, {1, 0.5, -1e-6}, {1, 0.5, 0}, {1, 0, 0}, {3, 1e-6, 0}};
  for (const auto& s : cases) {
    SvdErrors e;
    for (int i = 0; i < 1000; ++i) {
      // The values are known to the accuracy of F^T F: about eps sigma_0 absolute.
      const Mat3<double> F = with_values(rng, s[0], s[1], s[2]);
      e.merge(check_svd<TypeParam>(F));
      const mpm::Svd3<TypeParam> d = mpm::svd3(to<TypeParam>(F));
      for (int k = 0; k < 3; ++k) e.sigma = std::max(e.sigma, std::fabs(double(d.sigma[k]) - s[k]) / s[0]);  // from -1
    }
    EXPECT_LE(e.sigma, tol<TypeParam>());
    char what[64];
    std::snprintf(what, sizeof what, "singular (%g, %g, %g)", s[0], s[1], s[2]);
    report<TypeParam>(what, e);
  }
}
TYPED_TEST(Svd3Test, NearSingularAndSingular) { svd_case_near_singular_and_singular<TypeParam>(); }

template <class TypeParam>
void svd_case_inverted_f() {
  std::mt19937_64 rng(5);
  SvdErrors e;
  for (int i = 0; i < 2000; ++i) {
    Mat3<double> F = random_entries(rng, -1, 1);
    if (mpm::det(F) > 0)
      for (int c = 0; c < 3; ++c) F(0, c) = -F(0, c);
    e.merge(check_svd<TypeParam>(F));
    EXPECT_LT(double(mpm::svd3(to<TypeParam>(F)).sigma[2]), 0.0);
  }
  const double m[3] = {1, 1, -1};
  e.merge(check_svd<TypeParam>(diag(-1, -1, -1), m));
  e.merge(check_svd<TypeParam>(diag(-1, 1, 1), m));
  e.merge(check_svd<TypeParam>(diag(1, 1, -1), m));
  report<TypeParam>("inverted (det < 0)", e);
}
TYPED_TEST(Svd3Test, InvertedF) { svd_case_inverted_f<TypeParam>(); }

template <class TypeParam>
void svd_case_zero_and_identity() {
  const double zero[3] = {0, 0, 0}, one[3] = {1, 1, 1};
  using T = TypeParam;
  SvdErrors e = check_svd<T>(Mat3<double>::zero(), zero);
  const mpm::Svd3<T> z = mpm::svd3(Mat3<T>::zero());
  for (int i = 0; i < 3; ++i) EXPECT_EQ(z.sigma[i], T(0));
  e.merge(check_svd<T>(Mat3<double>::identity(), one));
  // F = I: nothing to rotate, so U = V = I to rounding and Sigma = I.
  const mpm::Svd3<T> d = mpm::svd3(Mat3<T>::identity());
  EXPECT_LE(max_diff(to_d(d.U), Mat3<double>::identity()), tol<T>());
  EXPECT_LE(max_diff(to_d(d.V), Mat3<double>::identity()), tol<T>());
  report<T>("F = 0 and F = I", e);
}
TYPED_TEST(Svd3Test, ZeroAndIdentity) { svd_case_zero_and_identity<TypeParam>(); }

template <class TypeParam>
void svd_case_scale_invariance() {
  // Without the scaling step F^T F would underflow (1e-30^2 in float) or overflow.
  std::mt19937_64 rng(6);
  SvdErrors e;
  for (double k : {1e-30, 1e30}) {
    for (int i = 0; i < 500; ++i) {
      Mat3<double> F = random_entries(rng, -1, 1);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) F(r, c) *= k;
      e.merge(check_svd<TypeParam>(F));
    }
  }
  report<TypeParam>("scaled by 1e-30 and 1e30", e);
}
TYPED_TEST(Svd3Test, ScaleInvariance) { svd_case_scale_invariance<TypeParam>(); }

// svd3_from (the warm start of sand's G2P): every case above from each kind of guess, and a
// particle's sequence of steps F <- (I + E) F, E up to 1e-3, each SVD warm-started from the
// last one's quaternion, against the cold svd3 of the same F.
TYPED_TEST(Svd3Test, WarmStart) {
  using T = TypeParam;
  for (Start s : {Start::identity, Start::unrelated, Start::own}) {
    g_start = s;
    svd_case_random_f<T>();
    svd_case_rotations<T>();
    svd_case_repeated_values<T>();
    svd_case_near_singular_and_singular<T>();
    svd_case_inverted_f<T>();
    svd_case_zero_and_identity<T>();
    svd_case_scale_invariance<T>();
  }
  g_start = Start::cold;
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> e(-1e-3, 1e-3);
  SvdErrors all;
  int sweeps_total = 0, calls = 0;
  for (int body = 0; body < 200; ++body) {
    Mat3<double> F = body % 2 ? random_entries(rng, -1, 1) : with_values(rng, 1.01, 0.99, 0.98);
    T q[4] = {T(1), T(0), T(0), T(0)};
    for (int step = 0; step < 20; ++step) {
      Mat3<double> E = Mat3<double>::identity();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) E(r, c) += e(rng);
      F = to_d(to<T>(mpm::matmul(E, F)));
      const Mat3<T> Ft = to<T>(F);
      int sweeps = 0;
      const mpm::Svd3<T> w = mpm::svd3_from(Ft, q, &sweeps), c = mpm::svd3(Ft);
      sweeps_total += step > 0 ? sweeps : 0;
      calls += step > 0;
      const double scale = max_abs(F);
      const double s[3] = {double(w.sigma[0]), double(w.sigma[1]), double(w.sigma[2])};
      SvdErrors err;
      err.recon = max_diff(mpm::mul_udvt(to_d(w.U), s, to_d(w.V)), F) / scale;
      err.ortho = std::max(orthonormality(to_d(w.U)), orthonormality(to_d(w.V)));
      err.sigma = 0;
      for (int i = 0; i < 3; ++i) err.sigma = std::max(err.sigma, std::fabs(s[i] - double(c.sigma[i])) / double(c.sigma[0]));
      EXPECT_LE(err.recon, tol<T>());
      EXPECT_LE(err.ortho, tol<T>());
      EXPECT_LE(err.sigma, tol<T>());
      all.merge(err);
    }
  }
  // The point of the warm start: after the first step, fewer sweeps than svd3's four.
  const double mean = double(sweeps_total) / calls;
  EXPECT_LE(mean, 2.5) << "the warm start does not save sweeps";
  char what[80];
  std::snprintf(what, sizeof what, "warm, steps of 1e-3 (%.2f sweeps a call)", mean);
  report<T>(what, all);
}

// rotation_of (Newton's polar iteration, the SVD for det F <= 0 and what does not converge)
// against polar()'s R from the SVD: the same rotation to rounding, on every kind of F the
// SVD is tested on, with the iterations it took.
TYPED_TEST(Svd3Test, PolarNewton) {
  using T = TypeParam;
  std::mt19937_64 rng(7);
  struct Case {
    const char* what;
    Mat3<double> (*make)(std::mt19937_64&);
  };
  const Case cases[] = {
      {"near I (+-1e-3)", [](std::mt19937_64& g) { return near_identity(g, 1e-3); }},
      {"elastic (sigma in [0.7, 1.4])",
       [](std::mt19937_64& g) {
         std::uniform_real_distribution<double> u(std::log(0.7), std::log(1.4));
         return with_values(g, std::exp(u(g)), std::exp(u(g)), std::exp(u(g)));
       }},
      {"deformed (sigma in [0.3, 3])", deformed},
      {"strong (sigma in [0.05, 20])",
       [](std::mt19937_64& g) {
         std::uniform_real_distribution<double> u(std::log(0.05), std::log(20.0));
         return with_values(g, std::exp(u(g)), std::exp(u(g)), std::exp(u(g)));
       }},
      {"random entries in [-1, 1]", [](std::mt19937_64& g) { return random_entries(g, -1, 1); }},
      {"rotations", random_rotation},
      {"repeated (2, 2, 0.5)", [](std::mt19937_64& g) { return with_values(g, 2, 2, 0.5); }},
      {"near singular (1, 0.5, 1e-6)", [](std::mt19937_64& g) { return with_values(g, 1, 0.5, 1e-6); }},
      {"rank 1 (1, 0, 0)", [](std::mt19937_64& g) { return with_values(g, 1, 0, 0); }},
      {"scaled by 1e30", [](std::mt19937_64& g) { return with_values(g, 1e30, 2e30, 0.7e30); }},
      {"scaled by 1e-30", [](std::mt19937_64& g) { return with_values(g, 1e-30, 2e-30, 0.7e-30); }},
  };
  for (const Case& c : cases) {
    double err = 0, ortho = 0;
    int most = 0, svd_lanes = 0;
    for (int i = 0; i < 2000; ++i) {
      const Mat3<T> F = to<T>(c.make(rng));
      int it = 0;
      const Mat3<double> R = to_d(mpm::rotation_of(F, &it));
      const Mat3<double> Rs = to_d(mpm::polar(F).R);
      ASSERT_TRUE(finite(R)) << c.what;
      // Where the singular values are not distinct enough to fix R (rank 1), both are some
      // rotation; elsewhere they are the same one.
      const bool unique = mpm::svd3(to_d(F)).sigma[1] > 1e-3 * mpm::svd3(to_d(F)).sigma[0];
      if (unique) err = std::max(err, max_diff(R, Rs));
      ortho = std::max({ortho, orthonormality(R), std::fabs(mpm::det(R) - 1)});
      most = std::max(most, it);
      svd_lanes += mpm::det(to_d(F)) <= 0 ? 1 : 0;
    }
    // R is well conditioned in F where sigma_1 + sigma_2 is not small against sigma_0 (the
    // near-singular case: 1e-6 changes R by ~1e-6 relative), so the same tolerance holds.
    EXPECT_LE(err, 20 * tol<T>()) << c.what;
    EXPECT_LE(ortho, tol<T>()) << c.what;
    std::printf("  rotation_of %-6s %-32s |R - R_svd| %.1e ortho %.1e iterations <= %d (%d of 2000 det <= 0)\n",
                type_name<T>(), c.what, err, ortho, most, svd_lanes);
  }
  // Inverted F: the SVD's R (det U = det V = 1, the sign on sigma_2), exactly.
  Mat3<T> inv = to<T>(diag(1, 1, -1));
  EXPECT_EQ(max_diff(to_d(mpm::rotation_of(inv)), to_d(mpm::polar(inv).R)), 0.0);
  // Rest: F = I gives R = I in one iteration.
  int it = 0;
  EXPECT_LE(max_diff(to_d(mpm::rotation_of(Mat3<T>::identity(), &it)), Mat3<double>::identity()), 2 * tol<T>() * 1e-3);
  EXPECT_EQ(it, 1);
}

// quaternion_of_rotation inverts rotation_of_quaternion (up to the sign of q), on every branch
// of Shepperd's choice: random rotations, half turns about each axis (w = 0) and I.
TYPED_TEST(Svd3Test, QuaternionOfRotation) {
  using T = TypeParam;
  std::mt19937_64 rng(11);
  std::vector<std::array<double, 4>> qs = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}, {0, 0.6, 0.8, 0}};
  for (int i = 0; i < 2000; ++i) qs.push_back(mpm::random_unit_quaternion(rng));
  double worst = 0;
  for (const auto& q : qs) {
    const Mat3<T> R = to<T>(mpm::rotation_of_quaternion(q[0], q[1], q[2], q[3]));
    T p[4];
    mpm::quaternion_of_rotation(R, p);
    const double sign = double(p[0]) * q[0] + double(p[1]) * q[1] + double(p[2]) * q[2] + double(p[3]) * q[3] < 0 ? -1 : 1;
    for (int e = 0; e < 4; ++e) worst = std::max(worst, std::fabs(sign * double(p[e]) - q[e]));
  }
  EXPECT_LE(worst, 4 * tol<T>());
  std::printf("  quaternion_of_rotation %-6s max |q - q_exact| %.1e over %zu rotations\n", type_name<T>(), worst, qs.size());
}

// rotation_from (corotated's rotation in a layout that carries it, warm-started from the last
// step's R) against polar()'s R from the SVD, on every kind of F of PolarNewton, from four
// guesses: the identity, a rotation unrelated to F (120 degrees about (1, 1, 1)), F's own R
// (the quaternion a first call left: the path of a particle whose F did not change), and a
// random one (far guesses may end on the fallback, never on a wrong rotation). Then a
// particle's sequence of steps F <- (I + E) F, each from the last step's quaternion, with
// fewer iterations than Newton's polar iteration takes.
TYPED_TEST(Svd3Test, RotationWarmStart) {
  using T = TypeParam;
  std::mt19937_64 rng(9);
  const auto elastic = [](std::mt19937_64& g) {
    std::uniform_real_distribution<double> u(std::log(0.7), std::log(1.4));
    return with_values(g, std::exp(u(g)), std::exp(u(g)), std::exp(u(g)));
  };
  struct Case {
    const char* what;
    std::function<Mat3<double>(std::mt19937_64&)> make;
  };
  const Case cases[] = {
      {"near I (+-1e-3)", [](std::mt19937_64& g) { return near_identity(g, 1e-3); }},
      {"elastic (sigma in [0.7, 1.4])", elastic},
      {"deformed (sigma in [0.3, 3])", deformed},
      {"random entries in [-1, 1]", [](std::mt19937_64& g) { return random_entries(g, -1, 1); }},
      {"rotations", random_rotation},
      {"repeated (2, 2, 0.5)", [](std::mt19937_64& g) { return with_values(g, 2, 2, 0.5); }},
      {"near singular (1, 0.5, 1e-6)", [](std::mt19937_64& g) { return with_values(g, 1, 0.5, 1e-6); }},
      {"rank 1 (1, 0, 0)", [](std::mt19937_64& g) { return with_values(g, 1, 0, 0); }},
      {"zero", [](std::mt19937_64&) { return Mat3<double>::zero(); }},
      {"scaled by 1e30", [](std::mt19937_64& g) { return with_values(g, 1e30, 2e30, 0.7e30); }},
      {"scaled by 1e-30", [](std::mt19937_64& g) { return with_values(g, 1e-30, 2e-30, 0.7e-30); }},
  };
  for (const Case& c : cases)
    for (int guess = 0; guess < 4; ++guess) {
      double err = 0, ortho = 0, qerr = 0;
      for (int i = 0; i < 500; ++i) {
        const Mat3<T> F = to<T>(c.make(rng));
        T q[4] = {T(1), T(0), T(0), T(0)};
        if (guess == 1) q[0] = q[1] = q[2] = q[3] = T(0.5);
        if (guess == 2) (void)mpm::rotation_from(F, q);
        if (guess == 3) {
          const std::array<double, 4> r = mpm::random_unit_quaternion(rng);
          for (int e = 0; e < 4; ++e) q[e] = T(r[e]);
        }
        const Mat3<double> R = to_d(mpm::rotation_from(F, q));
        ASSERT_TRUE(finite(R)) << c.what;
        const mpm::Svd3<double> d = mpm::svd3(to_d(F));
        // R is fixed by F where no pair sigma_i + sigma_j (sigma_2 signed) is near 0.
        if (d.sigma[1] + d.sigma[2] > 1e-3 * d.sigma[0]) err = std::max(err, max_diff(R, to_d(mpm::polar(F).R)));
        ortho = std::max({ortho, orthonormality(R), std::fabs(mpm::det(R) - 1)});
        // The quaternion left for the next call is R's, and unit.
        const double n = double(q[0]) * q[0] + double(q[1]) * q[1] + double(q[2]) * q[2] + double(q[3]) * q[3];
        qerr = std::max({qerr, std::fabs(n - 1),
                         max_diff(mpm::rotation_of_quaternion(double(q[0]), double(q[1]), double(q[2]), double(q[3])), R)});
      }
      EXPECT_LE(err, 20 * tol<T>()) << c.what << ", guess " << guess;
      EXPECT_LE(ortho, tol<T>()) << c.what << ", guess " << guess;
      EXPECT_LE(qerr, 4 * tol<T>()) << c.what << ", guess " << guess;
      if (guess == 2)
        std::printf("  rotation_from %-6s %-32s |R - R_svd| %.1e ortho %.1e |q - R| %.1e\n", type_name<T>(), c.what, err,
                    ortho, qerr);
    }
  // An exact guess at rest: one iteration, R = I.
  {
    T q[4] = {T(1), T(0), T(0), T(0)};
    int it = 0;
    EXPECT_LE(max_diff(to_d(mpm::rotation_from(Mat3<T>::identity(), q, &it)), Mat3<double>::identity()), 2 * tol<T>() * 1e-3);
    EXPECT_EQ(it, 1);
  }
  // Steps: a spinning, straining body, F <- (I + E) F with E's entries up to 1e-3 (skew part
  // included), each rotation from the last one's quaternion.
  std::uniform_real_distribution<double> e(-1e-3, 1e-3);
  double err = 0;
  int iterations = 0, newton = 0, calls = 0;
  for (int body = 0; body < 200; ++body) {
    Mat3<double> F = body % 2 ? elastic(rng) : with_values(rng, 1.01, 0.99, 0.98);
    T q[4] = {T(1), T(0), T(0), T(0)};
    (void)mpm::rotation_from(to<T>(F), q);
    for (int step = 0; step < 20; ++step) {
      Mat3<double> E = Mat3<double>::identity();
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) E(r, c) += e(rng);
      F = to_d(to<T>(mpm::matmul(E, F)));
      const Mat3<T> Ft = to<T>(F);
      int it = 0, itn = 0;
      const Mat3<double> R = to_d(mpm::rotation_from(Ft, q, &it));
      err = std::max(err, max_diff(R, to_d(mpm::rotation_of(Ft, &itn))));
      iterations += it, newton += itn, ++calls;
    }
  }
  EXPECT_LE(err, 20 * tol<T>());
  const double mean = double(iterations) / calls, mean_newton = double(newton) / calls;
  EXPECT_LE(mean, 2.5) << "the warm start does not save iterations";
  EXPECT_LT(mean, mean_newton);
  std::printf("  rotation_from %-6s steps of 1e-3: |R - R_newton| %.1e, %.2f iterations a call (Newton's polar: %.2f)\n",
              type_name<T>(), err, mean, mean_newton);
}

// ---------------------------------------------------------------------------------------
// Stress = derivative of energy (double).

constexpr double kE = 10.0, kNu = 0.3;

// max|tau - (d psi / dF)_fd F^T| / max|tau_fd|, central differences with step h.
template <class Psi>
double fd_error(const Mat3<double>& F, const Mat3<double>& tau, Psi psi) {
  const double h = 1e-5;
  Mat3<double> P;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      Mat3<double> Fp = F, Fm = F;
      Fp(r, c) += h;
      Fm(r, c) -= h;
      P(r, c) = (psi(Fp) - psi(Fm)) / (2 * h);
    }
  const Mat3<double> tau_fd = mpm::mul_abt(P, F);
  return max_diff(tau, tau_fd) / std::max(max_abs(tau_fd), 1e-300);
}

template <class Model, class... Jp>
void check_fd(const char* name, const Model& m, Jp... jp) {
  std::mt19937_64 rng(7);
  double near = 0, strong = 0;
  for (int i = 0; i < 300; ++i) {
    const Mat3<double> F1 = near_identity(rng, 0.1), F2 = deformed(rng);
    near = std::max(near, fd_error(F1, m.tau(F1, jp...), [&](const Mat3<double>& G) { return m.energy(G, jp...); }));
    strong = std::max(strong, fd_error(F2, m.tau(F2, jp...), [&](const Mat3<double>& G) { return m.energy(G, jp...); }));
  }
  std::printf("  fd %-22s near I %.1e   deformed %.1e\n", name, near, strong);
  EXPECT_LE(near, 1e-6) << name;
  EXPECT_LE(strong, 1e-6) << name;
}

TEST(MaterialsFd, StressIsEnergyDerivative) {
  check_fd("linear", mpm::LinearMaterial<double>(kE, kNu));
  check_fd("corotated", mpm::CorotatedMaterial<double>(kE, kNu));
  check_fd("neohookean", mpm::NeoHookeanMaterial<double>(kE, kNu));
  check_fd("fluid", mpm::FluidMaterial<double>(kE, kNu));
  const mpm::SnowMaterial<double> snow(kE, kNu);
  check_fd("snow jp = 1", snow, 1.0);
  check_fd("snow jp = 0.9", snow, 0.9);
  check_fd("snow jp = 1.05", snow, 1.05);
  check_fd("sand", mpm::SandMaterial<double>(kE, kNu));
}

// ---------------------------------------------------------------------------------------
// Coefficients, rest states, guards, plasticity (float and double).

template <class T>
class MaterialsTest : public ::testing::Test {};
TYPED_TEST_SUITE(MaterialsTest, Types);

// Calls fn(name, tau_of(F)) for every model with E, nu.
template <class T, class Fn>
void for_each_model(double E, double nu, Fn fn) {
  const T jp(0.9);
  fn("linear", [m = mpm::LinearMaterial<T>(E, nu)](const Mat3<T>& F) { return m.tau(F); });
  fn("corotated", [m = mpm::CorotatedMaterial<T>(E, nu)](const Mat3<T>& F) { return m.tau(F); });
  fn("neohookean", [m = mpm::NeoHookeanMaterial<T>(E, nu)](const Mat3<T>& F) { return m.tau(F); });
  fn("fluid", [m = mpm::FluidMaterial<T>(E, nu)](const Mat3<T>& F) { return m.tau(F); });
  fn("snow", [m = mpm::SnowMaterial<T>(E, nu), jp](const Mat3<T>& F) { return m.tau(F, jp); });
  fn("sand", [m = mpm::SandMaterial<T>(E, nu)](const Mat3<T>& F) { return m.tau(F); });
}

TYPED_TEST(MaterialsTest, ZeroYoungsModulusGivesZeroStress) {
  using T = TypeParam;
  std::mt19937_64 rng(8);
  for_each_model<T>(0.0, kNu, [&](const char* name, auto tau_of) {
    for (int i = 0; i < 100; ++i) {
      Mat3<double> F = i % 2 ? deformed(rng) : random_entries(rng, -1, 1);
      EXPECT_EQ(max_abs(to_d(tau_of(to<T>(F)))), 0.0) << name;
    }
  });
}

TYPED_TEST(MaterialsTest, RestStateIsStressFree) {
  using T = TypeParam;
  std::mt19937_64 rng(9);
  // At F = I every model; at a rotation every model but linear (not rotation invariant).
  for_each_model<T>(kE, kNu, [&](const char* name, auto tau_of) {
    EXPECT_EQ(max_abs(to_d(tau_of(Mat3<T>::identity()))), 0.0) << name;
    if (std::string(name) == "linear") return;
    double worst = 0;
    for (int i = 0; i < 200; ++i) worst = std::max(worst, max_abs(to_d(tau_of(to<T>(random_rotation(rng))))));
    EXPECT_LE(worst, 10 * tol<T>() * kE) << name;  // rounding of F - R: ~eps E
  });
}

TYPED_TEST(MaterialsTest, GuardsKeepStressFinite) {
  using T = TypeParam;
  std::mt19937_64 rng(10);
  // J <= 0, J subnormal, sigma <= 0, F = 0: every stress finite.
  std::vector<Mat3<double>> Fs = {Mat3<double>::zero(), diag(1, 1, -0.5), diag(1, 1, 0), diag(1e-20, 1e-20, 1e-20),
                                  diag(-1, -1, -1), diag(1, 1e-30, 1e-30)};
  for (int i = 0; i < 50; ++i) Fs.push_back(random_entries(rng, -1, 1));
  for_each_model<T>(kE, kNu, [&](const char* name, auto tau_of) {
    for (const auto& F : Fs) EXPECT_TRUE(finite(to_d(tau_of(to<T>(F))))) << name;
  });
  // Snow's hardening with a huge xi and a tiny jp: the capped exp keeps it finite.
  const mpm::SnowMaterial<T> snow(kE, kNu, 2.5e-2, 7.5e-3, 1000.0);
  EXPECT_TRUE(std::isfinite(double(snow.hardening(T(1e-6)))));
  EXPECT_TRUE(finite(to_d(snow.tau(to<T>(near_identity(rng, 0.1)), T(1e-6)))));
}

TYPED_TEST(MaterialsTest, LogJKeepsSmallStrains) {
  using T = TypeParam;
  // ln J from J - 1: where 1 + (J - 1) rounds, ln(1 + (J - 1)) would lose it; log1p does not.
  for (double x : {1e-9, -3e-8, 1e-7, 4.4e-6, -2e-4, 0.3, -0.45}) {
    const double got = double(mpm::material_detail::log_j(T(x)));
    EXPECT_LE(std::fabs(got - std::log1p(double(T(x)))), 4 * std::numeric_limits<T>::epsilon() * std::fabs(std::log1p(x)))
        << x;
  }
  // Floors: J <= 0 gives ln(1e-6).
  EXPECT_NEAR(double(mpm::material_detail::log_j(T(-1.5))), std::log(1e-6), 1e-5);
  EXPECT_NEAR(double(mpm::material_detail::log_j(T(-1))), std::log(1e-6), 1e-5);
}

TYPED_TEST(MaterialsTest, DetMinusOneKeepsSmallStrains) {
  using T = TypeParam;
  std::mt19937_64 rng(14);
  double worst = 0, naive = 0;
  for (int i = 0; i < 1000; ++i) {
    const Mat3<T> F = to<T>(near_identity(rng, 1e-6));
    // The exact J - 1 of the T matrix, from its double copy (exact products to 1e-16).
    const double exact = mpm::det_minus_one(to_d(F));
    // Relative to the strain's size (J - 1 itself may cancel to ~0).
    worst = std::max(worst, std::fabs(double(mpm::det_minus_one(F)) - exact) / 1e-6);
    naive = std::max(naive, std::fabs(double(mpm::det(F) - T(1)) - exact) / 1e-6);
  }
  std::printf("  J - 1 at strains ~1e-6 (%s): error / 1e-6: det_minus_one %.1e, det - 1 %.1e\n", type_name<T>(), worst,
              naive);
  EXPECT_LE(worst, (std::is_same_v<T, float> ? 1e-5 : 1e-9));
}

// Many steps of F <- (I + G) F with random G, each followed by the projection; and direct
// projections of random (also inverted) F.
TYPED_TEST(MaterialsTest, PlasticityKeepsFInvertibleAndJpPositive) {
  using T = TypeParam;
  const double t = tol<T>();
  std::mt19937_64 rng(11);
  const mpm::SnowMaterial<T> snow(kE, kNu);
  const mpm::SandMaterial<T> sand(kE, kNu);
  const double lo = 1 - 2.5e-2, hi = 1 + 7.5e-3;
  // The cone condition of a state (<= 0 inside or on the surface).
  auto dgamma = [&](const Mat3<T>& F) {
    const mpm::Svd3<double> d = mpm::svd3(to_d(F));
    double eps[3], tr = 0, dn = 0;
    for (int i = 0; i < 3; ++i) tr += (eps[i] = std::log(d.sigma[i]));
    for (int i = 0; i < 3; ++i) dn += (eps[i] - tr / 3) * (eps[i] - tr / 3);
    return std::sqrt(dn) + double(sand.dp_factor) * tr * double(sand.alpha);
  };
  Mat3<T> Fs = Mat3<T>::identity(), Fd = Mat3<T>::identity();
  T jps(1), jpd(1);
  double worst_snow = 0, worst_cone = 0, worst_volume = 0;
  for (int step = 0; step < 3000; ++step) {
    const Mat3<double> G = near_identity(rng, step % 100 == 99 ? 0.5 : 0.02);  // now and then a violent step
    const Mat3<T> Ts = mpm::matmul(to<T>(G), Fs), Td = mpm::matmul(to<T>(G), Fd);
    const mpm::PlasticState<T> s = snow.project(Ts, jps), d = sand.project(Td, jpd);
    // Snow: the singular values inside [1 - theta_c, 1 + theta_s]; det(F_E) jp is kept.
    const mpm::Svd3<double> sv = mpm::svd3(to_d(s.F));
    worst_snow = std::max({worst_snow, lo - sv.sigma[2], sv.sigma[0] - hi});
    if (mpm::det(to_d(Ts)) > 0)
      worst_volume = std::max(worst_volume, std::fabs(mpm::det(to_d(s.F)) * double(s.jp) /
                                                          (mpm::det(to_d(Ts)) * double(jps)) - 1));
    worst_cone = std::max(worst_cone, dgamma(d.F));
    Fs = s.F, jps = s.jp, Fd = d.F, jpd = d.jp;
    ASSERT_GT(mpm::det(to_d(Fs)), 0.0) << "snow, step " << step;
    ASSERT_GT(mpm::det(to_d(Fd)), 0.0) << "sand, step " << step;
    ASSERT_TRUE(double(jps) > 0 && std::isfinite(double(jps))) << "snow, step " << step;
    ASSERT_TRUE(double(jpd) > 0 && std::isfinite(double(jpd))) << "sand, step " << step;
  }
  EXPECT_LE(worst_snow, 10 * t);
  EXPECT_LE(worst_cone, 100 * t);
  EXPECT_LE(worst_volume, 100 * t);
  // Direct projections of arbitrary F (half of them inverted, some singular).
  for (int i = 0; i < 3000; ++i) {
    Mat3<double> F = i % 7 == 0 ? with_values(rng, 1, 0.5, 0) : random_entries(rng, -1.5, 1.5);
    const T jp(std::uniform_real_distribution<double>(0.5, 2)(rng));
    const mpm::PlasticState<T> s = snow.project(to<T>(F), jp), d = sand.project(to<T>(F), jp);
    EXPECT_GT(mpm::det(to_d(s.F)), 0.0);
    EXPECT_GT(mpm::det(to_d(d.F)), 0.0);
    EXPECT_TRUE(double(s.jp) > 0 && std::isfinite(double(s.jp)));
    EXPECT_TRUE(double(d.jp) > 0 && std::isfinite(double(d.jp)));
  }
  std::printf("  plasticity %-6s snow sigma overshoot %.1e, det(F_E) jp kept to %.1e, sand cone %.1e\n",
              type_name<T>(), worst_snow, worst_volume, worst_cone);
}

TYPED_TEST(MaterialsTest, ElasticStatesAreLeftExactlyAlone) {
  using T = TypeParam;
  std::mt19937_64 rng(12);
  const mpm::SnowMaterial<T> snow(kE, kNu);
  const mpm::SandMaterial<T> sand(kE, kNu);
  for (int i = 0; i < 200; ++i) {
    const Mat3<T> F = to<T>(near_identity(rng, 1e-3));  // inside snow's interval
    const mpm::PlasticState<T> s = snow.project(F, T(0.8));
    EXPECT_EQ(max_diff(to_d(s.F), to_d(F)), 0.0);
    EXPECT_EQ(s.jp, T(0.8));
    // Uniform compression is inside sand's cone.
    Mat3<T> C = F;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) C(r, c) = C(r, c) * T(0.9);
    const mpm::PlasticState<T> d = sand.project(C, T(1.2));
    EXPECT_EQ(max_diff(to_d(d.F), to_d(C)), 0.0);
    EXPECT_EQ(d.jp, T(1.2));
  }
  // Sand expanding: projected to the tip, Sigma = I, so F becomes a rotation, and jp takes J.
  const Mat3<double> F = with_values(rng, 1.2, 1.1, 1.05);
  const mpm::PlasticState<T> d = sand.project(to<T>(F), T(1));
  EXPECT_LE(orthonormality(to_d(d.F)), 10 * tol<T>());
  EXPECT_NEAR(double(d.jp), 1.2 * 1.1 * 1.05, 10 * tol<T>());
}

TYPED_TEST(MaterialsTest, FluidForgetsShear) {
  using T = TypeParam;
  const mpm::FluidMaterial<T> fluid(kE, kNu);
  std::mt19937_64 rng(13);
  for (int i = 0; i < 200; ++i) {
    const Mat3<double> F = to_d(to<T>(random_entries(rng, -1, 1)));  // half of them J < 0
    const Mat3<double> G = to_d(fluid.project(to<T>(F)));
    // G = g I with g^3 = J (to the rounding of J in T: cbrt's slope is unbounded at 0).
    const double J = mpm::det(F), g = G(0, 0);
    EXPECT_TRUE(finite(G));
    EXPECT_EQ(max_diff(G, diag(g, g, g)), 0.0);
    EXPECT_LE(std::fabs(g * g * g - J), 10 * tol<T>()) << "J = " << J;
  }
  // The pressure: tau = K J (J - 1) I, K = E / (3 (1 - 2 nu)).
  const Mat3<T> tau = fluid.tau(to<T>(diag(1.1, 1, 1)));
  EXPECT_NEAR(double(tau(0, 0)), kE / (3 * (1 - 2 * kNu)) * 1.1 * 0.1, 10 * tol<T>());
  EXPECT_EQ(double(tau(0, 1)), 0.0);
}

}  // namespace
