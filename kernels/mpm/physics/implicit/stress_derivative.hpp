// The first Piola-Kirchhoff stress P(F) = d psi / dF of the hyperelastic models and its
// differential dP = (d^2 psi / dF dF) : dF, for implicit MLS-MPM (docs/design.md §10, seed Eq. 10),
// generic on the number type T (double, float, F8, the FLOP counter's Counted).
//
// ElasticPoint<Md, T> is a material linearized at one F: make(mat, F) keeps what dP needs
// (P itself, and for the nonlinear models the factors of F that dP reuses), energy() is
// psi(F) as materials.hpp computes it, dP(dF) the action of the stress Hessian.
//
//   linear:     P = mu (F + F^T - 2I) + lambda (tr F - 3) I
//               dP = mu (dF + dF^T) + lambda tr(dF) I
//   neohookean: P = mu (F - F^-T) + lambda ln J F^-T
//               dP = mu dF + (mu - lambda ln J) F^-T dF^T F^-T + lambda (F^-T : dF) F^-T
//               (ln J guarded as in materials.hpp: ln(max(J, kStrainFloor)))
//   corotated:  P = 2 mu (F - R) + lambda (J - 1) cof F,   cof F = J F^-T
//               dP = 2 mu (dF - dR) + lambda (cof F : dF) cof F + lambda (J - 1) d(cof F)
//               d(cof F): cof F's columns are f1 x f2, f2 x f0, f0 x f1 (f_k the columns of
//               F), so d(cof F) = df1 x f2 + f1 x df2, ...: no inverse of F is formed.
//               dR from the SVD F = U Sigma V^T (svd3.hpp, det U = det V = 1, R = U V^T):
//               M = U^T dF V, dR = U Omega V^T with the skew Omega_ij = (M_ij - M_ji) /
//               (sigma_i + sigma_j). Robustness: sigma_i + sigma_j is 0 only where two
//               singular values cancel (F singular in two directions, or an inverted element
//               with sigma_1 = -sigma_2); its magnitude is floored at kRotationFloor times
//               max(sigma_0, 1), with its sign kept, so that dR stays finite (it is then the
//               derivative of a slightly regularized R; exact wherever the floor does not act).
// These P agree with tau F^-T of materials.hpp (tests/test_implicit.cpp checks it).
#pragma once

#include "mpm/math.hpp"
#include "mpm/number_ops.hpp"
#include "mpm/physics/materials/elasticity.hpp"
#include "mpm/physics/materials/materials.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/target.hpp"
#include "mpm/types.hpp"

namespace mpm {
MPM_TARGET_BEGIN

inline constexpr double kRotationFloor = 1e-6;

// Whether a model has a stress differential here (the hyperelastic ones).
constexpr bool has_stress_derivative(Model m) {
  return m == Model::linear || m == Model::corotated || m == Model::neohookean;
}

namespace implicit_detail {

// cof F (det F F^-T) is svd3.hpp's cofactor().

// d(cof F) in direction dF.
template <class T>
inline Mat3<T> cofactor_differential(const Mat3<T>& F, const Mat3<T>& dF) {
  Mat3<T> c;
  for (int k = 0; k < 3; ++k) {
    const int a = (k + 1) % 3, b = (k + 2) % 3;
    c(0, k) = (dF(1, a) * F(2, b) - dF(2, a) * F(1, b)) + (F(1, a) * dF(2, b) - F(2, a) * dF(1, b));
    c(1, k) = (dF(2, a) * F(0, b) - dF(0, a) * F(2, b)) + (F(2, a) * dF(0, b) - F(0, a) * dF(2, b));
    c(2, k) = (dF(0, a) * F(1, b) - dF(1, a) * F(0, b)) + (F(0, a) * dF(1, b) - F(1, a) * dF(0, b));
  }
  return c;
}

template <class T>
inline T ddot(const Mat3<T>& A, const Mat3<T>& B) {
  T s = A(0, 0) * B(0, 0);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      if (r || c) s = s + A(r, c) * B(r, c);
  return s;
}

// A^T B
template <class T>
inline Mat3<T> mul_atb(const Mat3<T>& A, const Mat3<T>& B) {
  Mat3<T> C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = A(0, r) * B(0, c) + A(1, r) * B(1, c) + A(2, r) * B(2, c);
  return C;
}

}  // namespace implicit_detail

template <Model Md, class T>
struct ElasticPoint;

template <class T>
struct ElasticPoint<Model::linear, T> {
  Mat3<T> P;
  T psi;
  // From the strain G = F - I (moved_F's, rounded relative to |G|): P = mu (G + G^T) +
  // lambda tr(G) I, psi = mu e : e + lambda / 2 (tr G)^2 with e = (G + G^T) / 2.
  void make(const LinearMaterial<T>& m, const Mat3<T>& /*F*/, const Mat3<T>& G) {
    const T tr = G(0, 0) + G(1, 1) + G(2, 2);
    const T ltr = m.lambda * tr;
    T ee = T(0);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const T e2 = G(r, c) + G(c, r);
        P(r, c) = m.mu * e2;
        ee = ee + e2 * e2;
      }
    for (int i = 0; i < 3; ++i) P(i, i) = P(i, i) + ltr;
    psi = T(0.25) * m.mu * ee + T(0.5) * m.lambda * tr * tr;
  }
  void make(const LinearMaterial<T>& m, const Mat3<T>& F) { make(m, F, strain_of(F)); }
  Mat3<T> dP(const LinearMaterial<T>& m, const Mat3<T>& dF) const {
    const T ltr = m.lambda * (dF(0, 0) + dF(1, 1) + dF(2, 2));
    Mat3<T> A;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) A(r, c) = m.mu * (dF(r, c) + dF(c, r));
    for (int i = 0; i < 3; ++i) A(i, i) = A(i, i) + ltr;
    return A;
  }
};

template <class T>
struct ElasticPoint<Model::neohookean, T> {
  Mat3<T> P, FinvT;
  T psi, c1;  // c1 = mu - lambda ln J
  // F - F^-T = (F F^T - I) F^-T with F F^T - I = G + G^T + G G^T, and J - 1 from G: both
  // round relative to the strain G = F - I (moved_F's), not to F.
  void make(const NeoHookeanMaterial<T>& m, const Mat3<T>& F, const Mat3<T>& G) {
    const Mat3<T> cof = cofactor(F);
    const T jm1 = det_minus_one_of_strain(G);
    const T inv_J = T(1) / (T(1) + jm1);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) FinvT(r, c) = cof(r, c) * inv_J;
    const T lnJ = material_detail::log_j(jm1);
    const Mat3<T> GGt = mul_abt(G, G);
    Mat3<T> E;  // F F^T - I
    T trG = T(0), gg = T(0);
    for (int r = 0; r < 3; ++r) {
      trG = trG + G(r, r);
      for (int c = 0; c < 3; ++c) {
        E(r, c) = (G(r, c) + G(c, r)) + GGt(r, c);
        gg = gg + G(r, c) * G(r, c);
      }
    }
    const Mat3<T> EF = matmul(E, FinvT);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) P(r, c) = m.mu * EF(r, c) + m.lambda * lnJ * FinvT(r, c);
    c1 = m.mu - m.lambda * lnJ;
    // psi = mu / 2 (tr F^T F - 3) - mu ln J + lambda / 2 (ln J)^2, tr F^T F - 3 = 2 tr G + |G|^2
    psi = T(0.5) * m.mu * (T(2) * trG + gg) - m.mu * lnJ + T(0.5) * m.lambda * lnJ * lnJ;
  }
  void make(const NeoHookeanMaterial<T>& m, const Mat3<T>& F) { make(m, F, strain_of(F)); }
  Mat3<T> dP(const NeoHookeanMaterial<T>& m, const Mat3<T>& dF) const {
    // F^-T dF^T F^-T = (F^-T dF^T) F^-T; (F^-T dF^T)(r, k) = sum_j FinvT(r, j) dF(k, j)
    const Mat3<T> G = mul_abt(FinvT, dF);
    const Mat3<T> H = matmul(G, FinvT);
    const T tr = m.lambda * implicit_detail::ddot(FinvT, dF);
    Mat3<T> A;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) A(r, c) = m.mu * dF(r, c) + c1 * H(r, c) + tr * FinvT(r, c);
    return A;
  }
};

template <class T>
struct ElasticPoint<Model::corotated, T> {
  Mat3<T> P, F, U, V, cof;
  T inv_sum[3];  // 1 / (sigma_i + sigma_j) for the pairs (0,1), (1,2), (0,2), floored
  T psi, jm1;
  // F - R = U Y V^T with Y = U^T F V - I in exact arithmetic. Y is formed from the strain G
  // = F - I (moved_F's) instead, so that it rounds relative to |G|, not to |F|: with W =
  // V^T (F^T F - I) V, F^T F - I = G + G^T + G^T G, the relation (S - I)(S + I) = S^2 - I
  // for S = V Sigma V^T gives Y_ij = 2 W_ij / (sigma_i + sigma_j + 2) (to first order in the
  // SVD's own rounding). Where the denominator is under 1/2 (an inverted F, sigma near -1),
  // Y = U^T F V - I directly. J - 1 from G likewise.
  void make(const CorotatedMaterial<T>& m, const Mat3<T>& F_, const Mat3<T>& G) {
    using namespace implicit_detail;
    F = F_;
    const Svd3<T> d = svd3(F);
    U = d.U;
    V = d.V;
    cof = cofactor(F);
    jm1 = det_minus_one_of_strain(G);
    const T floor = T(kRotationFloor) * max_of(d.sigma[0], T(1));
    const int pi[3] = {0, 1, 0}, pj[3] = {1, 2, 2};
    for (int q = 0; q < 3; ++q) {
      const T s = d.sigma[pi[q]] + d.sigma[pj[q]];
      const T safe = select(abs_of(s) < floor, select(s < T(0), T(0) - floor, floor), s);
      inv_sum[q] = T(1) / safe;
    }
    const Mat3<T> GtG = mul_atb(G, G);
    Mat3<T> E;  // F^T F - I
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) E(r, c) = (G(r, c) + G(c, r)) + GtG(r, c);
    const Mat3<T> W = matmul(mul_atb(V, E), V);
    const Mat3<T> UtFV = matmul(mul_atb(U, F), V);
    Mat3<T> Y;
    T dev = T(0);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const T den = d.sigma[r] + d.sigma[c] + T(2);
        const T direct = UtFV(r, c) - T(r == c ? 1 : 0);
        Y(r, c) = select(den < T(0.5), direct, T(2) * W(r, c) / max_of(den, T(0.5)));
        dev = dev + Y(r, c) * Y(r, c);
      }
    const Mat3<T> FmR = mul_abt(matmul(U, Y), V);  // U Y V^T
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) P(r, c) = T(2) * m.mu * FmR(r, c) + m.lambda * jm1 * cof(r, c);
    psi = m.mu * dev + T(0.5) * m.lambda * jm1 * jm1;
  }
  void make(const CorotatedMaterial<T>& m, const Mat3<T>& F_) { make(m, F_, strain_of(F_)); }
  Mat3<T> dP(const CorotatedMaterial<T>& m, const Mat3<T>& dF) const {
    using namespace implicit_detail;
    const Mat3<T> M = matmul(mul_atb(U, dF), V);  // U^T dF V
    Mat3<T> Om = Mat3<T>::zero();
    const T w01 = (M(0, 1) - M(1, 0)) * inv_sum[0];
    const T w12 = (M(1, 2) - M(2, 1)) * inv_sum[1];
    const T w02 = (M(0, 2) - M(2, 0)) * inv_sum[2];
    Om(0, 1) = w01;
    Om(1, 0) = T(0) - w01;
    Om(1, 2) = w12;
    Om(2, 1) = T(0) - w12;
    Om(0, 2) = w02;
    Om(2, 0) = T(0) - w02;
    const Mat3<T> dR = mul_abt(matmul(U, Om), V);  // U Omega V^T
    const Mat3<T> dcof = cofactor_differential(F, dF);
    const T dJ = m.lambda * ddot(cof, dF);
    const T lj = m.lambda * jm1;
    Mat3<T> A;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) A(r, c) = T(2) * m.mu * (dF(r, c) - dR(r, c)) + dJ * cof(r, c) + lj * dcof(r, c);
    return A;
  }
};

MPM_TARGET_END
}  // namespace mpm
