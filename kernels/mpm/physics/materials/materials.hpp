// The materials of docs/design.md §9 as Kirchhoff stresses tau = P F^T (and, for the plastic ones,
// the projection after the F update), written once, generic on the kernel's number type T:
// the double references, float scalar code, the FLOP counter and F8 (eight particles at
// once, simd_f8_ops.hpp) all run these formulas, in every variant's P2G and G2P;
// tests/test_materials.cpp checks each tau against the derivative of its energy,
// tests/test_materials_avx2.cpp F8 against float lane by lane.
//
// Each model is a struct of its parameters, made from E, nu (docs/design.md §2, "Linear elasticity":
// mu = E / (2 (1 + nu)), lambda = E nu / ((1 + nu) (1 - 2 nu))) and its own keys, with
//   tau(F[, jp])       the Kirchhoff stress (jp: the plastic volume ratio, docs/design.md §9, "Materials")
//   energy(F[, jp])    the energy density psi whose derivative gives it: tau = (d psi/dF) F^T
//   project(F[, jp])   after the F update: the fluid's F = J^(1/3) I, and for the plastic
//                      models (snow, sand) the return to the yield surface, as {F, jp}
// J = det F throughout; J - 1 is computed from F - I (det_minus_one, svd3.hpp), which keeps
// its digits for small strains where det F - 1 would cancel.
//
// Guards (results/ROBUSTNESS.md, last section: every log, cbrt, division and sqrt a
// range-edge value can reach), the same constants in float and double so that the two
// agree wherever a guard acts:
//   ln J (neohookean):  ln(max(J, kStrainFloor)); J <= 0 (inverted, or subnormal in float)
//                       gives the finite ln(1e-6) = -13.8, a large restoring pressure. Near
//                       J = 1 the rounding of 1 + (J - 1) is added back (a log1p from log).
//   ln sigma (sand):    ln(max(sigma, kStrainFloor)): the inverted element's sigma_2 < 0,
//                       and sigma = 0, count as sigma = 1e-6.
//   removed volume (snow, sand): the same floor on sigma, so that jp stays > 0; jp is also
//                       floored at min_normal so that rounding cannot make it 0.
//   exp (snow's hardening exp(xi (1 - jp)), sand's volume ratio): the argument is capped at
//                       kExpCap = 80 (exp(80) = 5.5e34 < FLT_MAX). xi (1 - jp) < xi for
//                       jp > 0, so only a user's xi > 80 reaches the cap.
//   cbrt (fluid):       cbrt is defined for J < 0 (pow(J, 1/3) would be NaN).
//   divisions:          sand's eps^ / |eps^| has |eps^| floored at min_normal (the case that
//                       divides is only reached with |eps^| > 0); snow divides by clamped
//                       singular values (>= 1 - theta_c > 0); ln J's rounding correction by
//                       J > 0.5. The SVD's own guards are in svd3.hpp.
#pragma once

#include <cmath>
#include <numbers>

#include "mpm/physics/materials/elasticity.hpp"
#include "mpm/math.hpp"
#include "mpm/number_ops.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/target.hpp"

namespace mpm {
MPM_TARGET_BEGIN

inline constexpr double kStrainFloor = 1e-6;  // J and sigma below it count as it (see above)
inline constexpr double kExpCap = 80.0;       // exp's argument is at most this

// Lame parameters (docs/design.md §2, "Linear elasticity").
struct Lame {
  double mu, lambda;
};
inline Lame lame(double E, double nu) { return {E / (2.0 * (1.0 + nu)), E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))}; }

// What a plastic projection returns: the new (elastic) F and plastic volume ratio jp.
template <class T>
struct PlasticState {
  Mat3<T> F;
  T jp;
};

namespace material_detail {

template <class T, class M>
inline Mat3<T> select_mat(M m, const Mat3<T>& a, const Mat3<T>& b) {
  Mat3<T> c;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) c(r, k) = select(m, a(r, k), b(r, k));
  return c;
}

// ln J from jm1 = J - 1: ln(max(J, kStrainFloor)), plus, for J > 0.5, the rounding error of
// J = 1 + jm1 divided by J (first order of ln(J + d) = ln J + d / J; J - 1 is exact there).
template <class T>
inline T log_j(T jm1) {
  const T J = T(1) + jm1;
  const T lost = jm1 - (J - T(1));
  const T near_one = lost / max_of(J, T(0.5));
  return log_of(max_of(J, T(kStrainFloor))) + select(J > T(0.5), near_one, T(0));
}

// Fixed corotated (docs/design.md §9, "Materials"): tau = 2 mu (F - R) F^T + lambda (J - 1) J I,
// R the rotation of F's polar decomposition by Newton's iteration (rotation_of, svd3.hpp;
// the SVD only for lanes with det F <= 0).
template <class T>
inline Mat3<T> corotated_tau(const Mat3<T>& F, T mu, T lambda) {
  const Mat3<T> R = rotation_of(F);
  Mat3<T> D;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) D(r, c) = T(2) * mu * (F(r, c) - R(r, c));
  Mat3<T> tau = mul_abt(D, F);
  const T jm1 = det_minus_one(F);
  const T vol = lambda * jm1 * (T(1) + jm1);
  for (int i = 0; i < 3; ++i) tau(i, i) = tau(i, i) + vol;
  return tau;
}

// psi = mu |F - R|^2 + lambda / 2 (J - 1)^2, the fixed corotated energy of Stomakhin et al. 2012.
template <class T>
inline T corotated_energy(const Mat3<T>& F, T mu, T lambda) {
  const Mat3<T> R = rotation_of(F);
  T dev = T(0);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) dev = dev + (F(r, c) - R(r, c)) * (F(r, c) - R(r, c));
  const T jm1 = det_minus_one(F);
  return mu * dev + T(0.5) * lambda * jm1 * jm1;
}

}  // namespace material_detail

// linear (docs/design.md §9, "Materials", = docs/design.md §2, "Linear elasticity"): P = mu (F + F^T - 2I) + lambda (tr F - 3) I.
template <class T>
struct LinearMaterial {
  T mu, lambda;
  LinearMaterial(double E, double nu) : mu(T(lame(E, nu).mu)), lambda(T(lame(E, nu).lambda)) {}
  Mat3<T> tau(const Mat3<T>& F) const { return linear_kirchhoff(F, mu, lambda); }
  // psi = mu eps : eps + lambda / 2 (tr eps)^2, eps = (F + F^T) / 2 - I.
  T energy(const Mat3<T>& F) const {
    T ee = T(0);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const T e = T(0.5) * (F(r, c) + F(c, r)) - T(r == c ? 1 : 0);
        ee = ee + e * e;
      }
    const T tr = (F(0, 0) - T(1)) + (F(1, 1) - T(1)) + (F(2, 2) - T(1));
    return mu * ee + T(0.5) * lambda * tr * tr;
  }
};

// corotated (docs/design.md §9, "Materials", Stomakhin et al. 2012): F = R S from the SVD with
// det U = det V = 1 (svd3.hpp), tau = 2 mu (F - R) F^T + lambda (J - 1) J I.
template <class T>
struct CorotatedMaterial {
  T mu, lambda;
  CorotatedMaterial(double E, double nu) : mu(T(lame(E, nu).mu)), lambda(T(lame(E, nu).lambda)) {}
  Mat3<T> tau(const Mat3<T>& F) const { return material_detail::corotated_tau(F, mu, lambda); }
  T energy(const Mat3<T>& F) const { return material_detail::corotated_energy(F, mu, lambda); }
};

// neohookean (docs/design.md §9, "Materials"): tau = mu (F F^T - I) + lambda ln(J) I, the derivative of
// psi = mu / 2 (tr F^T F - 3) - mu ln J + lambda / 2 (ln J)^2; ln J guarded (top of file).
template <class T>
struct NeoHookeanMaterial {
  T mu, lambda;
  NeoHookeanMaterial(double E, double nu) : mu(T(lame(E, nu).mu)), lambda(T(lame(E, nu).lambda)) {}
  Mat3<T> tau(const Mat3<T>& F) const {
    Mat3<T> tau = mul_abt(F, F);
    const T lnJ = material_detail::log_j(det_minus_one(F));
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) tau(r, c) = mu * (tau(r, c) - T(r == c ? 1 : 0));
    for (int i = 0; i < 3; ++i) tau(i, i) = tau(i, i) + lambda * lnJ;
    return tau;
  }
  T energy(const Mat3<T>& F) const {
    T ff = T(0);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) ff = ff + F(r, c) * F(r, c);
    const T lnJ = material_detail::log_j(det_minus_one(F));
    return T(0.5) * mu * (ff - T(3)) - mu * lnJ + T(0.5) * lambda * lnJ * lnJ;
  }
};

// fluid (docs/design.md §9, "Materials", weakly compressible): tau = K J (J - 1) I with
// K = E / (3 (1 - 2 nu)), from psi = K / 2 (J - 1)^2 (tau = J psi'(J) I); after each F
// update F = J^(1/3) I (no shear memory), with cbrt (defined for J < 0).
template <class T>
struct FluidMaterial {
  T K;
  FluidMaterial(double E, double nu) : K(T(E / (3.0 * (1.0 - 2.0 * nu)))) {}
  Mat3<T> tau(const Mat3<T>& F) const {
    const T jm1 = det_minus_one(F);
    const T p = K * (T(1) + jm1) * jm1;
    Mat3<T> tau = Mat3<T>::zero();
    for (int i = 0; i < 3; ++i) tau(i, i) = p;
    return tau;
  }
  T energy(const Mat3<T>& F) const {
    const T jm1 = det_minus_one(F);
    return T(0.5) * K * jm1 * jm1;
  }
  Mat3<T> project(const Mat3<T>& F) const {
    const T s = cbrt_of(T(1) + det_minus_one(F));
    Mat3<T> G = Mat3<T>::zero();
    for (int i = 0; i < 3; ++i) G(i, i) = s;
    return G;
  }
};

// snow (docs/design.md §9, "Materials", Stomakhin et al. 2013): fixed corotated on the elastic part
// F_E with mu, lambda times exp(xi (1 - jp)); after the F update the singular values of F_E
// are clamped to [1 - theta_c, 1 + theta_s] and jp takes the removed volume:
// jp_new = jp det(F_E) / det(F_E_new) = jp prod_i sigma_i / sigma^_i (F_E F_P is kept).
template <class T>
struct SnowMaterial {
  T mu, lambda, theta_c, theta_s, xi;
  SnowMaterial(double E, double nu, double theta_c_ = 2.5e-2, double theta_s_ = 7.5e-3, double xi_ = 10.0)
      : mu(T(lame(E, nu).mu)), lambda(T(lame(E, nu).lambda)), theta_c(T(theta_c_)), theta_s(T(theta_s_)), xi(T(xi_)) {}
  // exp(xi (1 - jp)), its argument capped at kExpCap.
  T hardening(T jp) const { return exp_of(min_of(xi * (T(1) - jp), T(kExpCap))); }
  Mat3<T> tau(const Mat3<T>& Fe, T jp) const {
    const T h = hardening(jp);
    return material_detail::corotated_tau(Fe, mu * h, lambda * h);
  }
  T energy(const Mat3<T>& Fe, T jp) const {
    const T h = hardening(jp);
    return material_detail::corotated_energy(Fe, mu * h, lambda * h);
  }
  // An F_E whose singular values are all inside the interval comes back unchanged, exactly
  // (not as its rounded U Sigma V^T), and so does jp.
  // Without the SVD where every lane is clearly inside: the eigenvalues of A = F_E^T F_E (the
  // squared singular values) are inside [lo'^2, hi'^2], lo' = lo (1 + 1e-4), hi' = hi (1 - 1e-4),
  // iff A - lo'^2 I and hi'^2 I - A are positive definite (Sylvester: their leading principal
  // minors are > 0). Inside that margin the SVD's values, accurate to ~1e-6, are inside
  // [lo, hi] too, so the SVD path would return F_E and jp unchanged: the shortcut gives the
  // same bits. A lane near the interval's ends, outside it, or not finite takes the SVD.
  PlasticState<T> project(const Mat3<T>& Fe, T jp) const {
    if (!any_lane(select(clearly_inside(Fe) > T(0), T(0), T(1)) > T(0))) return {Fe, jp};
    return project_svd(Fe, jp);
  }
  // > 0 where the singular values of F_E are inside the margin (see project), per lane.
  T clearly_inside(const Mat3<T>& Fe) const {
    const Mat3<T> A = matmul(transpose(Fe), Fe);
    const T lo = (T(1) - theta_c) * T(1 + 1e-4), hi = (T(1) + theta_s) * T(1 - 1e-4);
    const auto least_minor = [](const Mat3<T>& M) {
      const T m2 = M(0, 0) * M(1, 1) - M(0, 1) * M(1, 0);
      return min_of(min_of(M(0, 0), m2), det(M));
    };
    Mat3<T> below = A, above;  // A - lo^2 I, hi^2 I - A
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) above(r, c) = -A(r, c);
    for (int i = 0; i < 3; ++i) {
      below(i, i) = A(i, i) - lo * lo;
      above(i, i) = hi * hi - A(i, i);
    }
    return min_of(least_minor(below), least_minor(above));
  }
  PlasticState<T> project_svd(const Mat3<T>& Fe, T jp) const {
    const Svd3<T> d = svd3(Fe);
    const T lo = T(1) - theta_c, hi = T(1) + theta_s;
    T s[3], jp_new = jp;
    for (int i = 0; i < 3; ++i) {
      s[i] = min_of(max_of(d.sigma[i], lo), hi);
      jp_new = jp_new * (max_of(d.sigma[i], T(kStrainFloor)) / s[i]);
    }
    const Mat3<T> clamped = mul_udvt(d.U, s, d.V);
    // sigma_0 is the largest, sigma_2 the smallest (signed): inside iff sigma_0 <= hi, sigma_2 >= lo.
    PlasticState<T> out;
    out.F = material_detail::select_mat(d.sigma[0] <= hi, material_detail::select_mat(d.sigma[2] >= lo, Fe, clamped),
                                        clamped);
    out.jp = max_of(jp_new, min_normal(jp));
    return out;
  }
};

// sand (docs/design.md §9, "Materials", Klar et al. 2016, Drucker-Prager): StVK with Hencky strain
// eps = ln Sigma: psi = mu tr(eps^2) + lambda / 2 (tr eps)^2, tau = U (2 mu eps + lambda
// tr(eps) I) U^T. Return mapping in eps space (Klar et al., the projection algorithm), with
// eps^ = eps - tr(eps) / 3 I, alpha = sqrt(2/3) 2 sin(phi) / (3 - sin(phi)), cohesion 0,
// dgamma = |eps^| + (3 lambda + 2 mu) / (2 mu) tr(eps) alpha:
//   dgamma <= 0                (inside the cone):         unchanged
//   tr(eps) > 0 or |eps^| = 0  (expanding: to the tip):   Sigma = I
//   otherwise                  (to the cone's surface):   eps - dgamma eps^ / |eps^|
// (3 lambda + 2 mu) / (2 mu) = (1 + nu) / (1 - 2 nu), taken from nu so that E = 0 is no 0 / 0.
// jp takes the removed volume as for snow (only the tip case changes the volume).
template <class T>
struct SandMaterial {
  T mu, lambda, alpha, dp_factor;
  SandMaterial(double E, double nu, double friction_angle_deg = 30.0)
      : mu(T(lame(E, nu).mu)),
        lambda(T(lame(E, nu).lambda)),
        alpha(T(std::sqrt(2.0 / 3.0) * 2.0 * std::sin(friction_angle_deg * std::numbers::pi / 180.0) /
                (3.0 - std::sin(friction_angle_deg * std::numbers::pi / 180.0)))),
        dp_factor(T((1.0 + nu) / (1.0 - 2.0 * nu))) {}

  static void hencky(const Svd3<T>& d, T eps[3]) {
    for (int i = 0; i < 3; ++i) eps[i] = log_of(max_of(d.sigma[i], T(kStrainFloor)));
  }
  Mat3<T> tau(const Mat3<T>& F) const {
    const Svd3<T> d = svd3(F);
    T eps[3];
    hencky(d, eps);
    const T ltr = lambda * (eps[0] + eps[1] + eps[2]);
    T s[3];
    for (int i = 0; i < 3; ++i) s[i] = T(2) * mu * eps[i] + ltr;
    return mul_udvt(d.U, s, d.U);
  }
  T energy(const Mat3<T>& F) const {
    const Svd3<T> d = svd3(F);
    T eps[3];
    hencky(d, eps);
    const T tr = eps[0] + eps[1] + eps[2];
    return mu * (eps[0] * eps[0] + eps[1] * eps[1] + eps[2] * eps[2]) + T(0.5) * lambda * tr * tr;
  }
  // The return mapping with what it computed on the way: the SVD of F, and the Hencky
  // strain of the projected F (F' = U diag(exp(strain)) V^T, or F itself, whose SVD d is),
  // from which tau_after gives the stress of F' without a second SVD. The fused step uses it:
  // its next P2G follows this G2P at once (mpm/layouts/fused_transfer.hpp).
  struct Return {
    PlasticState<T> state;
    Svd3<T> d;
    T strain[3];
  };
  // Inside the cone with every sigma above the floor, F comes back unchanged, exactly.
  PlasticState<T> project(const Mat3<T>& F, T jp) const { return return_map(F, jp).state; }
  // tau of the projected F: U diag(2 mu e + lambda tr(e) ) U^T, e its Hencky strain floored
  // as hencky() floors ln sigma: what tau() of that F computes, to the rounding of its SVD.
  Mat3<T> tau_after(const Return& r) const {
    const T strain_floor = T(std::log(kStrainFloor));
    T e[3];
    for (int i = 0; i < 3; ++i) e[i] = max_of(r.strain[i], strain_floor);
    const T ltr = lambda * (e[0] + e[1] + e[2]);
    T s[3];
    for (int i = 0; i < 3; ++i) s[i] = T(2) * mu * e[i] + ltr;
    return mul_udvt(r.d.U, s, r.d.U);
  }
  Return return_map(const Mat3<T>& F, T jp) const { return return_map_of(F, jp, svd3(F)); }
  // From d, F's SVD (svd3, or svd3_from warm-started).
  Return return_map_of(const Mat3<T>& F, T jp, const Svd3<T>& svd) const {
    Return r;
    r.d = svd;
    const Svd3<T>& d = r.d;
    T eps[3];
    hencky(d, eps);
    const T tr = eps[0] + eps[1] + eps[2];
    T dev[3];
    for (int i = 0; i < 3; ++i) dev[i] = eps[i] - tr * T(1.0 / 3.0);
    const T dev_norm = sqrt_of(dev[0] * dev[0] + dev[1] * dev[1] + dev[2] * dev[2]);
    const T dgamma = dev_norm + dp_factor * tr * alpha;
    const T step = dgamma / max_of(dev_norm, min_normal(dev_norm));
    const auto inside = dgamma <= T(0);
    const auto expanding = tr > T(0);  // |eps^| = 0 with tr <= 0 is inside already
    T s[3];
    for (int i = 0; i < 3; ++i) {
      r.strain[i] = select(inside, eps[i], select(expanding, T(0), eps[i] - step * dev[i]));
      s[i] = exp_of(r.strain[i]);
    }
    PlasticState<T>& out = r.state;
    const Mat3<T> projected = mul_udvt(d.U, s, d.V);
    out.F = material_detail::select_mat(inside, material_detail::select_mat(d.sigma[2] > T(kStrainFloor), F, projected),
                                        projected);
    // The cone's surface keeps tr(eps) (eps^ has trace 0): only the tip changes the volume,
    // by exp(tr eps) (the eps of sigma floored as above).
    out.jp = select(inside, jp, select(expanding, max_of(jp * exp_of(min_of(tr, T(kExpCap))), min_normal(jp)), jp));
    return r;
  }
};

MPM_TARGET_END
}  // namespace mpm
