// A robust 3x3 singular value decomposition F = U Sigma V^T and the polar decomposition
// F = R S built on it, generic on the number type T (float, double, F8 for eight particles
// at once, a counting type), for the materials of docs/design.md §9 (materials.hpp).
//
// Conventions (docs/design.md §9, "corotated": "signs fixed so that det U = det V = 1"):
//   det U = det V = +1, sigma_0 >= sigma_1 >= |sigma_2|, and sigma_2 < 0 exactly when
//   det F < 0 (an inverted element); polar: R = U V^T (a rotation), S = V Sigma V^T.
//
// The method follows McAdams, Selle, Tamstorf, Teran and Sifakis, "Computing the Singular
// Value Decomposition of 3x3 matrices with minimal branching and elementary floating point
// operations" (UW-Madison tech. report 1690, 2011), written here from its description:
//   0. Scale: F^ = F / max|F_ij| (floored at the smallest normal number), so that every
//      threshold below is relative and F^T F neither overflows nor underflows for any F
//      with finite entries; Sigma is scaled back at the end.
//   1. Jacobi eigenanalysis of the symmetric S = F^^T F^: kSvdSweeps cyclic sweeps over the
//      pairs (0,1), (1,2), (2,0), each a Givens rotation Q about the third axis,
//      S <- Q^T S Q, accumulated as a quaternion V <- V Q (normalized once at the end, so V
//      is a rotation to rounding however the rotations round).
//      One change from the paper: the rotation is the exact Jacobi rotation (one sqrt, one
//      division, one rsqrt: jacobi_cos_sin), not the paper's approximate one (cos, sin of the
//      half angle proportional to (2 (S_pp - S_qq), S_pq), the rotation by pi/4 where that
//      half angle would exceed pi/8); the quaternion's half angle follows from it, off the
//      sweeps' chain of dependent rotations, which is what the SVD's time is (latency-bound:
//      results/MATERIALS.md, section 10). Measured on 100,000 random F with entries in [-1, 1], in double:
//      with approximate rotations the largest reconstruction error is 1e-2 after 4 sweeps,
//      1e-5 after 5, 9e-15 after 6; with exact ones 1.5e-5 after 3 and 2.6e-15 after 4
//      (and in float 1.3e-6 after 4, no better after more). Four exact sweeps cost fewer
//      operations than six approximate ones and serve float and double alike.
//   2. B = F^ V; its columns are sorted by decreasing norm with conditional swaps (a swap
//      negates one of the two columns, of B and of V alike, to keep det V = +1).
//      Not in the paper: then one one-sided Jacobi rotation of B's two smallest columns
//      (from their own dot products, which resolve what S's rounding cannot when two
//      singular values are small), and the conditional swap of those two again. Without
//      it, sigma = (3, 1e-6, 0) reconstructs to only 1e-10 in double.
//   3. QR of B by three Givens rotations (zeroing B_10, B_20, B_21), (c, s) = (a1, a2) / rho
//      each. U is their product, Sigma the diagonal of R. The first two diagonal entries come out
//      >= 0, so det F's sign lands on sigma_2.
// Every step is branch-free: masks from comparisons go to select (number_ops.hpp), and
// the number of sweeps is fixed, so eight lanes of F8 run the same instructions.
//
// Guards (results/ROBUSTNESS.md, "The hunt", SVD): every rsqrt argument is floored at the
// smallest normal number (min_normal). A Jacobi rotation whose tan theta has a denominator
// |h| + sqrt(h^2 + b^2) <= min_normal has S_pp - S_qq and S_pq below it (F^ is O(1)): the
// pair is diagonal far below rounding and the rotation is the identity. That is also the
// case of repeated eigenvalues with a zero coupling (F = I, F = 0, F = diag(a, a, b)): V
// stays exactly I there, where tan theta would be 0 / 0. A QR rotation
// with a1^2 + a2^2 <= min_normal has nothing to zero and is the identity. The scale's
// reciprocal is of a number >= min_normal. No division by a difference or sum of singular
// values occurs (the SVD's derivative, which a later issue may need, has those). Input with
// an inf or NaN entry gives NaN out: the caller's to refuse.
//
// Accuracy (tests/test_materials.cpp, Svd3Test prints it per case): U Sigma V^T reconstructs
// F to 1.3e-6 of max|F_ij| in float, 2.6e-15 in double (about 11 and 12 ulps of 1), in every
// hard case too; U and V are orthonormal with det 1 to 1.1e-6 and 2.2e-15. As for any method
// through F^T F, a singular value much smaller than the largest is accurate to about
// eps sigma_0 in absolute terms, not to eps relative.
#pragma once

#include "mpm/math.hpp"
#include "mpm/number_ops.hpp"
#include "mpm/target.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// Cyclic Jacobi sweeps (3 rotations each); see step 1 above for the measurement.
inline constexpr int kSvdSweeps = 4;

template <class T>
struct Svd3 {
  Mat3<T> U, V;
  T sigma[3];  // sigma[0] >= sigma[1] >= |sigma[2]|; sigma[2] < 0 for det F < 0
};

template <class T>
struct Polar3 {
  Mat3<T> R, S;  // F = R S, R a rotation, S = S^T
};

// Small matrix helpers of the materials and tests.
template <class T>
Mat3<T> transpose(const Mat3<T>& A) {
  Mat3<T> B;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) B(r, c) = A(c, r);
  return B;
}

// A B^T
template <class T>
Mat3<T> mul_abt(const Mat3<T>& A, const Mat3<T>& B) {
  Mat3<T> C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = A(r, 0) * B(c, 0) + A(r, 1) * B(c, 1) + A(r, 2) * B(c, 2);
  return C;
}

// U diag(d) V^T
template <class T>
Mat3<T> mul_udvt(const Mat3<T>& U, const T d[3], const Mat3<T>& V) {
  Mat3<T> C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = U(r, 0) * d[0] * V(c, 0) + U(r, 1) * d[1] * V(c, 1) + U(r, 2) * d[2] * V(c, 2);
  return C;
}

template <class T>
T det(const Mat3<T>& F) {
  return F(0, 0) * (F(1, 1) * F(2, 2) - F(1, 2) * F(2, 1)) - F(0, 1) * (F(1, 0) * F(2, 2) - F(1, 2) * F(2, 0)) +
         F(0, 2) * (F(1, 0) * F(2, 1) - F(1, 1) * F(2, 0));
}

// det F - 1 without the cancellation of computing det F first: with H = F - I (whose
// diagonal F_ii - 1 is exact for F_ii in [0.5, 2]), det(I + H) - 1 = tr H + (the sum of
// H's principal 2x2 minors) + det H. At strains of 1e-6 in float, det F - 1 is off by up
// to 12 % of the strain, this by 1e-7 of it (MaterialsTest.DetMinusOneKeepsSmallStrains).
// From H = F - I itself (det_minus_one's, or a strain carried beside F).
template <class T>
T det_minus_one_of_strain(const Mat3<T>& H) {
  const T minors = (H(0, 0) * H(1, 1) - H(0, 1) * H(1, 0)) + (H(0, 0) * H(2, 2) - H(0, 2) * H(2, 0)) +
                   (H(1, 1) * H(2, 2) - H(1, 2) * H(2, 1));
  return (H(0, 0) + H(1, 1) + H(2, 2)) + minors + det(H);
}

// F - I (exact in floating point for F's diagonal in [0.5, 2]).
template <class T>
Mat3<T> strain_of(const Mat3<T>& F) {
  Mat3<T> H = F;
  for (int i = 0; i < 3; ++i) H(i, i) = F(i, i) - T(1);
  return H;
}

template <class T>
T det_minus_one(const Mat3<T>& F) {
  return det_minus_one_of_strain(strain_of(F));
}

// The rotation of the unit quaternion (w, x, y, z).
template <class T>
Mat3<T> rotation_of_quaternion(T w, T x, T y, T z) {
  Mat3<T> R;
  R(0, 0) = T(1) - T(2) * (y * y + z * z);
  R(0, 1) = T(2) * (x * y - w * z);
  R(0, 2) = T(2) * (x * z + w * y);
  R(1, 0) = T(2) * (x * y + w * z);
  R(1, 1) = T(1) - T(2) * (x * x + z * z);
  R(1, 2) = T(2) * (y * z - w * x);
  R(2, 0) = T(2) * (x * z - w * y);
  R(2, 1) = T(2) * (y * z + w * x);
  R(2, 2) = T(1) - T(2) * (x * x + y * y);
  return R;
}

namespace svd_detail {

// F / max|F_ij| (step 0), with scale = max|F_ij| floored at the smallest normal number.
template <class T>
inline Mat3<T> scaled_to_unit(const Mat3<T>& F, T& scale) {
  scale = abs_of(F(0, 0));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) scale = max_of(scale, abs_of(F(r, c)));
  scale = max_of(scale, min_normal(scale));
  const T inv_scale = T(1) / scale;
  Mat3<T> Fs;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) Fs(r, c) = F(r, c) * inv_scale;
  return Fs;
}

// The Jacobi rotation (c, s) = (cos, sin) theta that diagonalizes [[a, b], [b, d]]:
// tan(2 theta) = 2 b / (a - d), |theta| <= pi/4. With h = (a - d) / 2, the root without
// cancellation gives tan theta = t = sgn(h) b / (|h| + sqrt(h^2 + b^2)), and then
// c = 1 / sqrt(1 + t^2), s = t c (t is returned too, for the rotated pair); sgn(0) = +1
// (theta = pi/4 for a = d). h = b = 0 (to below rounding: the denominator under
// min_normal, so |b| is too) gives t = 0, the identity: also the case of repeated
// eigenvalues with a zero coupling (F = I, F = 0, F = diag(a, a, b)).
// The sweeps are a chain of dependent rotations (each needs the S the last one left), so
// this is written for the chain's length: one sqrt, one division and one rsqrt deep.
template <class T>
inline void jacobi_cos_sin(T a, T d, T b, T& c, T& s, T& t) {
  const T h = T(0.5) * (a - d);
  const T den = abs_of(h) + sqrt_of(h * h + b * b);
  t = select(h < T(0), -b, b) / max_of(den, min_normal(den));
  c = rsqrt_of(T(1) + t * t);
  s = t * c;
}

// One Jacobi rotation on the pair (p, q) = (k+1, k+2) mod 3, about axis k (step 1).
// Q e_p = c e_p + s e_q. S <- Q^T S Q, quaternion qv <- qv (x) (ch, sh e_k), with the half
// angle from c, s: ch = sqrt((1 + c) / 2), sh = s / (2 ch) (c >= cos(pi/4): no cancellation).
// The half angle is off the chain of the sweeps: only the quaternion, a chain of its own,
// waits for it.
template <class T>
inline void jacobi_rotation(Mat3<T>& S, T& qw, T qv[3], int k) {
  const int p = (k + 1) % 3, q = (k + 2) % 3;
  const T a = S(p, p), d = S(q, q), b = S(p, q);
  T c, s, t;
  jacobi_cos_sin(a, d, b, c, s, t);
  // The rotated pair, in the form that needs only t (Rutishauser's): the Jacobi rotation
  // makes S_pq zero, and then S_pp = a + t b, S_qq = d - t b exactly in real arithmetic.
  const T Spk = S(p, k), Sqk = S(q, k);
  S(p, p) = a + t * b;
  S(q, q) = d - t * b;
  S(p, q) = S(q, p) = T(0);
  S(p, k) = S(k, p) = c * Spk + s * Sqk;
  S(q, k) = S(k, q) = c * Sqk - s * Spk;

  const T half = T(0.5) * (T(1) + c);  // cos^2(theta / 2), in [0.85, 1]
  const T u = rsqrt_of(half);
  const T ch = half * u, sh = T(0.5) * s * u;
  // (qw, qv) (x) (ch, sh e_k) = (qw ch - sh qv_k, qw sh e_k + ch qv + sh qv x e_k),
  // (qv x e_k) = (.., qv_q at p, -qv_p at q).
  const T w0 = qw, vp = qv[p], vq = qv[q], vk = qv[k];
  qw = w0 * ch - sh * vk;
  qv[k] = w0 * sh + ch * vk;
  qv[p] = ch * vp + sh * vq;
  qv[q] = ch * vq - sh * vp;
}

// Swaps columns i and j of B and V where m is set, negating the new column j (step 2).
template <class T, class M>
inline void cond_swap(M m, Mat3<T>& B, Mat3<T>& V, T n[3], int i, int j) {
  for (int r = 0; r < 3; ++r) {
    const T bi = B(r, i), bj = B(r, j), vi = V(r, i), vj = V(r, j);
    B(r, i) = select(m, bj, bi);
    B(r, j) = select(m, -bi, bj);
    V(r, i) = select(m, vj, vi);
    V(r, j) = select(m, -vi, vj);
  }
  const T ni = n[i], nj = n[j];
  n[i] = select(m, nj, ni);
  n[j] = select(m, ni, nj);
}

// One one-sided Jacobi rotation of columns 1 and 2 of B (the two smallest), and of V
// (step 2b): it makes b_1 . b_2 zero relative to |b_1| |b_2|, where step 1 could only make it
// zero relative to |S| ~ sigma_0^2. Without it, two small singular values (F near rank 1)
// leave R_12 ~ eps sigma_0^2 / sigma_1 in the dropped upper triangle of the QR: measured
// 1e-10 relative reconstruction error in double for sigma = (3, 1e-6, 0).
template <class T>
inline void polish_small_pair(Mat3<T>& B, Mat3<T>& V, T n[3]) {
  const T b = B(0, 1) * B(0, 2) + B(1, 1) * B(1, 2) + B(2, 1) * B(2, 2);
  T c, s, t;
  jacobi_cos_sin(n[1], n[2], b, c, s, t);
  for (int r = 0; r < 3; ++r) {
    const T b1 = B(r, 1), b2 = B(r, 2), v1 = V(r, 1), v2 = V(r, 2);
    B(r, 1) = c * b1 + s * b2;
    B(r, 2) = c * b2 - s * b1;
    V(r, 1) = c * v1 + s * v2;
    V(r, 2) = c * v2 - s * v1;
  }
  for (int c2 = 1; c2 < 3; ++c2) n[c2] = B(0, c2) * B(0, c2) + B(1, c2) * B(1, c2) + B(2, c2) * B(2, c2);
}

// The Givens rotation of rows p, q of B that zeroes B(q, col); U <- U G^T (step 3):
// (c, s) = (a1, a2) / rho, rho = sqrt(a1^2 + a2^2), so that B(p, col) becomes rho >= 0. With
// a1^2 + a2^2 <= min_normal there is nothing to zero, and the rotation is the identity.
template <class T>
inline void qr_rotation(Mat3<T>& B, Mat3<T>& U, int p, int q, int col) {
  const T a1 = B(p, col), a2 = B(q, col);
  const T r2 = a1 * a1 + a2 * a2;
  const auto something = r2 > min_normal(r2);
  const T w = rsqrt_of(max_of(r2, min_normal(r2)));
  const T c = select(something, a1 * w, T(1)), s = select(something, a2 * w, T(0));
  for (int j = 0; j < 3; ++j) {
    const T bp = B(p, j), bq = B(q, j);
    B(p, j) = c * bp + s * bq;
    B(q, j) = c * bq - s * bp;
    const T up = U(j, p), uq = U(j, q);
    U(j, p) = c * up + s * uq;
    U(j, q) = c * uq - s * up;
  }
}


// Steps 2 and 3 from the scaled matrix and the Jacobi stage's quaternion (qw, qv) of V (unit
// to rounding; normalized here, and stored normalized in q_out when given).
template <class T>
inline Svd3<T> svd3_finish(const Mat3<T>& Fs, T scale, T qw, const T qv[3], T* q_out = nullptr) {
  const T qn = rsqrt_of(qw * qw + qv[0] * qv[0] + qv[1] * qv[1] + qv[2] * qv[2]);  // >= 1 - rounding
  const T w = qw * qn, x = qv[0] * qn, y = qv[1] * qn, z = qv[2] * qn;
  if (q_out) {
    q_out[0] = w;
    q_out[1] = x;
    q_out[2] = y;
    q_out[3] = z;
  }
  Svd3<T> out;
  Mat3<T>& V = out.V;
  V = rotation_of_quaternion(w, x, y, z);

  // 2. B = Fs V, columns sorted by decreasing norm.
  Mat3<T> B = matmul(Fs, V);
  T n[3];
  for (int c = 0; c < 3; ++c) n[c] = B(0, c) * B(0, c) + B(1, c) * B(1, c) + B(2, c) * B(2, c);
  cond_swap(n[0] < n[1], B, V, n, 0, 1);
  cond_swap(n[0] < n[2], B, V, n, 0, 2);
  cond_swap(n[1] < n[2], B, V, n, 1, 2);
  polish_small_pair(B, V, n);
  cond_swap(n[1] < n[2], B, V, n, 1, 2);

  // 3. QR of B.
  Mat3<T>& U = out.U;
  U = Mat3<T>::identity();
  qr_rotation(B, U, 0, 1, 0);
  qr_rotation(B, U, 0, 2, 0);
  qr_rotation(B, U, 1, 2, 1);
  for (int i = 0; i < 3; ++i) out.sigma[i] = B(i, i) * scale;
  return out;
}

// S = Fs^T Fs, the upper triangle mirrored.
template <class T>
inline Mat3<T> gram(const Mat3<T>& Fs) {
  Mat3<T> S;
  for (int r = 0; r < 3; ++r)
    for (int c = r; c < 3; ++c) S(r, c) = S(c, r) = Fs(0, r) * Fs(0, c) + Fs(1, r) * Fs(1, c) + Fs(2, r) * Fs(2, c);
  return S;
}

// One cyclic sweep: the pairs (0, 1), (1, 2), (2, 0).
template <class T>
[[gnu::always_inline]] inline void jacobi_sweep(Mat3<T>& S, T& qw, T qv[3]) {
  jacobi_rotation(S, qw, qv, 2);  // pair (0, 1)
  jacobi_rotation(S, qw, qv, 0);  // pair (1, 2)
  jacobi_rotation(S, qw, qv, 1);  // pair (2, 0)
}

}  // namespace svd_detail

// F = U diag(sigma) V^T; see the top of the file. `sweeps` is for tests of the convergence.
template <class T>
Svd3<T> svd3(const Mat3<T>& F, int sweeps = kSvdSweeps) {
  using namespace svd_detail;
  // 0. Scale.
  T scale;
  const Mat3<T> Fs = scaled_to_unit(F, scale);

  // 1. Jacobi on S = Fs^T Fs.
  Mat3<T> S = gram(Fs);
  T qw = T(1), qv[3] = {T(0), T(0), T(0)};
  for (int it = 0; it < sweeps; ++it) jacobi_sweep(S, qw, qv);
  return svd3_finish(Fs, scale, qw, qv);
}

// The SVD warm-started from a guess of V: q = (w, x, y, z), a unit quaternion (any rotation
// is valid; (1, 0, 0, 0) is the cold start). A material that projects F every step keeps the
// quaternion this call leaves in q beside the particle (kVq, particles.hpp): the next step's
// F is (I + dt C) F, whose F^T F in the old V's basis is diagonal to O(dt |C|), so one Jacobi
// sweep or two reach rounding where svd3 takes four (results/MATERIALS.md, section 14).
// Step 1 runs on S = (Fs Q)^T (Fs Q), Q the guess's rotation, with the quaternion starting at
// q, and sweeps per lane until S's off-diagonal is below rounding:
//   S_01^2 + S_02^2 + S_12^2 <= (eps^2 / 4) (S_00^2 + S_11^2 + S_22^2),
// at most kSvdSweeps times (Jacobi converges from any start, so a poor guess costs time, never
// accuracy). A lane that has converged keeps its S and quaternion while the batch's other
// lanes sweep on, so a particle's factors do not depend on the particles beside it in a batch.
// On return q holds the quaternion of V before step 2's column swaps and polish (a rotation
// that diagonalizes F^T F to rounding, which is all the next call needs). Conventions and
// accuracy as svd3's (Svd3Test, WarmStart). `sweeps`, when given, receives the number of
// sweeps the batch ran, and max_sweeps caps them (for tests, the micro-benchmark and the FLOP
// counter).
template <class T>
Svd3<T> svd3_from(const Mat3<T>& F, T q[4], int* sweeps = nullptr, int max_sweeps = kSvdSweeps) {
  using namespace svd_detail;
  T scale;
  const Mat3<T> Fs = scaled_to_unit(F, scale);
  // The guess normalized (a stored quaternion is unit to float rounding; every step renormalizes).
  const T qn0 = rsqrt_of(max_of(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3], min_normal(scale)));
  T qw = q[0] * qn0, qv[3] = {q[1] * qn0, q[2] * qn0, q[3] * qn0};
  Mat3<T> S = gram(matmul(Fs, rotation_of_quaternion(qw, qv[0], qv[1], qv[2])));
  const T tol2 = T(0.25) * epsilon_of(scale) * epsilon_of(scale);
  int it = 0;
  for (; it < max_sweeps; ++it) {
    const T off = S(0, 1) * S(0, 1) + S(0, 2) * S(0, 2) + S(1, 2) * S(1, 2);
    const T diag = S(0, 0) * S(0, 0) + S(1, 1) * S(1, 1) + S(2, 2) * S(2, 2);
    const auto done = off <= tol2 * diag;
    if (!any_lane(off > tol2 * diag)) break;
    Mat3<T> S1 = S;
    T qw1 = qw, qv1[3] = {qv[0], qv[1], qv[2]};
    jacobi_sweep(S1, qw1, qv1);
    for (int r = 0; r < 3; ++r)
      for (int c = r; c < 3; ++c) S(r, c) = S(c, r) = select(done, S(r, c), S1(r, c));
    qw = select(done, qw, qw1);
    for (int i = 0; i < 3; ++i) qv[i] = select(done, qv[i], qv1[i]);
  }
  if (sweeps) *sweeps = it;
  return svd3_finish(Fs, scale, qw, qv, q);
}

// F = R S with R = U V^T, S = V Sigma V^T (docs/design.md §9, "corotated"). For det F < 0, R is
// still a rotation and S carries the inversion (one negative eigenvalue).
template <class T>
Polar3<T> polar(const Mat3<T>& F) {
  const Svd3<T> d = svd3(F);
  Polar3<T> p;
  p.R = mul_abt(d.U, d.V);
  p.S = mul_udvt(d.V, d.sigma, d.V);
  return p;
}

// The rotation R of F = R S alone, for the corotated stress (docs/design.md §9): Newton's
// iteration for the polar decomposition (Higham, "Computing the polar decomposition, with
// applications", SIAM J. Sci. Stat. Comput. 7(4), 1986),
//   X_0 = F / max|F_ij|,   X_{k+1} = (zeta_k X_k + X_k^-T / zeta_k) / 2,
// with X^-T = cof(X) / det X and the Frobenius-norm scaling zeta = (|X^-1|_F / |X|_F)^(1/2)
// in the first iteration and while some lane's last change is above kPolarScaleWhile (the
// scaling costs two norms and three roots and matters only far from convergence). It
// converges quadratically to R for det F > 0: the change of the last step,
// delta = max|X_{k+1} - X_k|, bounds the error of X_{k+1} by about delta^2 / 2, so the loop
// stops when every lane's delta is under sqrt(eps) / 2 (float 1.7e-4, double 7.5e-9), and
// its result is at rounding.
// A lane with det F <= 0 (inverted or singular: Newton's limit would be a reflection, or
// nothing), or one not converged in kPolarMaxIterations, takes polar()'s R from the SVD, with
// the same conventions; the SVD runs only for a batch that holds such a lane.
// Cost (svd_bench; results/MATERIALS.md, section 8): 112 FLOPs a scaled iteration, 69 an
// unscaled one; in float 4 iterations for singular values in [0.7, 1.4], 5 for [0.05, 20]
// and near-singular F; 390-470 FLOPs a matrix against the SVD polar's 1,246.
// Accuracy: R matches polar()'s to 1.1e-6 in float and 3e-15 in double (Svd3Test, PolarNewton).
inline constexpr double kPolarScaleWhile = 0.1;
inline constexpr int kPolarMaxIterations = 10;

template <class T>
Mat3<T> cofactor(const Mat3<T>& X) {
  Mat3<T> C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      const int r1 = (r + 1) % 3, r2 = (r + 2) % 3, c1 = (c + 1) % 3, c2 = (c + 2) % 3;
      C(r, c) = X(r1, c1) * X(r2, c2) - X(r1, c2) * X(r2, c1);
    }
  return C;
}

// `iterations`, when given, receives the number of Newton steps taken (for tests and the
// micro-benchmark).
template <class T>
Mat3<T> rotation_of(const Mat3<T>& F, int* iterations = nullptr) {
  T scale;
  Mat3<T> X = svd_detail::scaled_to_unit(F, scale);
  const T tol = T(0.5) * sqrt_of(epsilon_of(scale));
  // det X_0 <= det_floor: not for Newton. X_0's entries are at most 1, so det X_0 <= 3^(3/2);
  // the floor keeps 1 / det and cof / det finite (cof <= 2, det >= 1e-30 > FLT_MIN).
  const T det_floor = T(1e-30);
  T det0 = T(0), delta = T(0);
  int k = 0;
  for (; k < kPolarMaxIterations; ++k) {
    const Mat3<T> C = cofactor(X);
    const T d = X(0, 0) * C(0, 0) + X(0, 1) * C(0, 1) + X(0, 2) * C(0, 2);
    if (k == 0) det0 = d;
    const T dd = max_of(d, det_floor);  // lanes under the floor are replaced below
    T a = T(0.5), b = T(0.5) / dd;      // X_{k+1} = a X + b C
    if (k == 0 || any_lane(select(det0 > det_floor, delta, T(0)) > T(kPolarScaleWhile))) {
      T nx = T(0), nc = T(0);
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          nx = nx + X(r, c) * X(r, c);
          nc = nc + C(r, c) * C(r, c);
        }
      // zeta^2 = |C|_F / (det |X|_F); zeta = sqrt of that.
      const T zeta = sqrt_of(sqrt_of(nc) / (dd * sqrt_of(nx)));
      a = a * zeta;
      b = b / zeta;
    }
    delta = T(0);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const T y = a * X(r, c) + b * C(r, c);
        delta = max_of(delta, abs_of(y - X(r, c)));
        X(r, c) = y;
      }
    // Lanes under the determinant's floor do not count: they take the SVD's R.
    if (!any_lane(select(det0 > det_floor, select(delta <= tol, T(0), T(1)), T(0)) > T(0))) {
      ++k;
      break;
    }
  }
  if (iterations) *iterations = k;
  // Not for Newton: det F <= 0, not converged (delta > tol after the last iteration), or not
  // finite (a rank-deficient F has cof = 0 and zeta = 0; max_of may drop a NaN, so the
  // entries are tested: a rotation's are at most 1).
  T bad = select(delta <= tol, T(0), T(1));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) bad = select(abs_of(X(r, c)) <= T(1.5), bad, T(1));
  const auto newton_failed = select(det0 > det_floor, bad, T(1)) > T(0);
  if (any_lane(newton_failed)) {
    const Svd3<T> d = svd3(F);
    const Mat3<T> R = mul_abt(d.U, d.V);  // polar()'s R, without its S
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) X(r, c) = select(newton_failed, R(r, c), X(r, c));
  }
  return X;
}

// The unit quaternion (w, x, y, z) of the rotation R (rotation_of_quaternion's inverse), by
// Shepperd's choice: of 4w^2 = 1 + tr R, 4x^2 = 1 + R_00 - R_11 - R_22 and the like, the
// largest gives its component, and the other three come from sums and differences of R's
// off-diagonal pairs divided by it, so nothing divides by a small number. Branch-free (per
// lane). Sign: either of q, -q.
template <class T>
void quaternion_of_rotation(const Mat3<T>& R, T q[4]) {
  const T one = T(1);
  const T t[4] = {one + R(0, 0) + R(1, 1) + R(2, 2), one + R(0, 0) - R(1, 1) - R(2, 2), one - R(0, 0) + R(1, 1) - R(2, 2),
                  one - R(0, 0) - R(1, 1) + R(2, 2)};
  const T wx = R(2, 1) - R(1, 2), wy = R(0, 2) - R(2, 0), wz = R(1, 0) - R(0, 1);
  const T xy = R(0, 1) + R(1, 0), xz = R(0, 2) + R(2, 0), yz = R(1, 2) + R(2, 1);
  // n_i: 4 c c_i for the candidate c = component i, with 4 c^2 = t_i in place i.
  const T n[4][4] = {{t[0], wx, wy, wz}, {wx, t[1], xy, xz}, {wy, xy, t[2], yz}, {wz, xz, yz, t[3]}};
  T best = t[0], m[4] = {n[0][0], n[0][1], n[0][2], n[0][3]};
  for (int i = 1; i < 4; ++i) {
    const auto larger = t[i] > best;
    for (int e = 0; e < 4; ++e) m[e] = select(larger, n[i][e], m[e]);
    best = select(larger, t[i], best);
  }
  // best >= 1 for a rotation (the four t_i sum to 4); the floor only keeps rsqrt finite.
  const T h = T(0.5) * rsqrt_of(max_of(best, min_normal(best)));
  for (int e = 0; e < 4; ++e) q[e] = m[e] * h;
}

// The rotation R of F = R S warm-started from a guess q of R, a unit quaternion (w, x, y, z),
// for a layout that keeps the last step's rotation beside the particle (corotated's kVq,
// particles.hpp). Newton's polar iteration (rotation_of) cannot use a guess: its convergence
// depends on F's singular values alone. Newton's method on the rotation itself can. With
// A = Q^T F (Q the guess's rotation), the correction Q <- Q exp([w]) that makes A symmetric
// solves, to first order in w,
//   (tr A I - sym A) w = g,   g = (A_21 - A_12, A_02 - A_20, A_10 - A_01),
// (A = exp([w]) S gives A - A^T = [w] S + S [w] = [(tr S I - S) w] for S = S^T), and the
// iteration converges quadratically to R for det F > 0. The quaternion takes q <- q (x) (1, w/2),
// renormalized (the rotation's angle is 2 atan(|w| / 2), |w| to third order; the fixed point
// is exact whatever the step's form). Mueller et al. 2016 ("A Robust Method to Extract the
// Rotational Part of Deformations") take w = g / tr A instead: near A = I, a third of the way
// per iteration. From the last step's R (an error of dt |skew C|, about 1e-3) two iterations
// reach rounding (results/MATERIALS.md, section 17).
// A lane stops after an iteration whose |w| was under sqrt(eps) / 4 (the next error about
// |w|^2, under eps / 16); a stopped lane keeps its quaternion while its batch mates iterate
// on, so its R does not depend on them. A lane not stopped in max_iterations, whose sym A is
// not positive definite (det F <= 0 has no such R; a guess far off may lead to another
// stationary point, a half turn from R) or whose numbers are not finite takes rotation_of's
// R, and q that R's quaternion; rotation_of runs only for a batch that holds such a lane.
// On return q holds R's quaternion. `iterations`, when given, receives the batch's
// iterations (for tests and the micro-benchmark), and max_iterations caps them; fall_back =
// false skips the fallback (the FLOP counter, which runs in double the iterations a float
// batch ran and would otherwise count a fallback the float batch did not take).
// Not used by a variant: carried from G2P to the next P2G it made corotated's step slower
// on the AVX2 Zen 3 (results/MATERIALS.md, section 17); kept for svd_bench and the tests.
inline constexpr int kRotationWarmIterations = 4;

template <class T>
Mat3<T> rotation_from(const Mat3<T>& F, T q[4], int* iterations = nullptr, int max_iterations = kRotationWarmIterations,
                      bool fall_back = true) {
  const T tol2 = T(1.0 / 16.0) * epsilon_of(F(0, 0));
  const T n0 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  const T qn0 = rsqrt_of(max_of(n0, min_normal(n0)));
  T qw = q[0] * qn0, qx = q[1] * qn0, qy = q[2] * qn0, qz = q[3] * qn0;
  T stopped = T(0), definite = T(0);  // per-lane flags: 1 or 0
  int it = 0;
  for (; it < max_iterations; ++it) {
    const Mat3<T> Q = rotation_of_quaternion(qw, qx, qy, qz);
    Mat3<T> A;  // Q^T F
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) A(r, c) = Q(0, r) * F(0, c) + Q(1, r) * F(1, c) + Q(2, r) * F(2, c);
    const T g[3] = {A(2, 1) - A(1, 2), A(0, 2) - A(2, 0), A(1, 0) - A(0, 1)};
    // M = tr A I - sym A, its cofactors (M is symmetric), w = cof M g / det M.
    const T s01 = T(0.5) * (A(0, 1) + A(1, 0)), s02 = T(0.5) * (A(0, 2) + A(2, 0)), s12 = T(0.5) * (A(1, 2) + A(2, 1));
    const T m00 = A(1, 1) + A(2, 2), m11 = A(0, 0) + A(2, 2), m22 = A(0, 0) + A(1, 1);
    const T c00 = m11 * m22 - s12 * s12, c11 = m00 * m22 - s02 * s02, c22 = m00 * m11 - s01 * s01;
    const T c01 = s01 * m22 + s02 * s12, c02 = s01 * s12 + s02 * m11, c12 = m00 * s12 + s01 * s02;
    const T detM = m00 * c00 - s01 * c01 - s02 * c02;
    const T inv = T(1) / detM;
    const T w0 = (c00 * g[0] + c01 * g[1] + c02 * g[2]) * inv;
    const T w1 = (c01 * g[0] + c11 * g[1] + c12 * g[2]) * inv;
    const T w2 = (c02 * g[0] + c12 * g[1] + c22 * g[2]) * inv;
    // sym A positive definite (Sylvester: its leading minors), at this iteration's Q.
    const T minor2 = A(0, 0) * A(1, 1) - s01 * s01;
    const T detS = A(0, 0) * (A(1, 1) * A(2, 2) - s12 * s12) - s01 * (s01 * A(2, 2) - s12 * s02) + s02 * (s01 * s12 - A(1, 1) * s02);
    const T pd = select(A(0, 0) > T(0), select(minor2 > T(0), select(detS > T(0), T(1), T(0)), T(0)), T(0));
    // q (x) (1, h), h = w / 2.
    const T hx = T(0.5) * w0, hy = T(0.5) * w1, hz = T(0.5) * w2;
    const T nw = qw - (qx * hx + qy * hy + qz * hz);
    const T nx = qx + qw * hx + (qy * hz - qz * hy);
    const T ny = qy + qw * hy + (qz * hx - qx * hz);
    const T nz = qz + qw * hz + (qx * hy - qy * hx);
    const T nn = nw * nw + nx * nx + ny * ny + nz * nz;
    const T rn = rsqrt_of(max_of(nn, min_normal(nn)));
    const auto frozen = stopped > T(0);
    qw = select(frozen, qw, nw * rn);
    qx = select(frozen, qx, nx * rn);
    qy = select(frozen, qy, ny * rn);
    qz = select(frozen, qz, nz * rn);
    definite = select(frozen, definite, pd);
    stopped = select(w0 * w0 + w1 * w1 + w2 * w2 <= tol2, T(1), stopped);
    if (!any_lane(stopped <= T(0))) {
      ++it;
      break;
    }
  }
  if (iterations) *iterations = it;
  q[0] = qw, q[1] = qx, q[2] = qy, q[3] = qz;
  Mat3<T> R = rotation_of_quaternion(qw, qx, qy, qz);
  // Not converged (the stop flag is never set for a NaN step), or not positive definite.
  const auto failed = select(stopped > T(0), select(definite > T(0), T(0), T(1)), T(1)) > T(0);
  if (fall_back && any_lane(failed)) {
    const Mat3<T> Rf = rotation_of(F);
    T qf[4];
    quaternion_of_rotation(Rf, qf);
    for (int e = 0; e < 4; ++e) q[e] = select(failed, qf[e], q[e]);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R(r, c) = select(failed, Rf(r, c), R(r, c));
  }
  return R;
}

MPM_TARGET_END
}  // namespace mpm
