// The MLS-MPM force on a fictitiously moved grid and its differential, per particle
// (docs/design.md §10, seed section 2, Eq. 5-10), generic on the number type T like
// transfer_kernels.hpp. Node i of particle p's stencil: N_i, d_i = x_i^n - x_p^n.
//
//   grid positions    x_i = x_i^n + dt v_i                         (the unknown velocities v)
//   Eq. 7             C_p(v) = D_p^-1 sum_i N_i v_i d_i^T          (= G2P's C_p)
//   Eq. 6             F_p(v) = (I + dt C_p(v)) F_p^n
//   Eq. 5             f_i = - sum_p N_i V_p D_p^-1 P(F_p) F_p^nT d_i
//   energy            E(v) = sum_p V_p psi(F_p(v)),   f = -dE/dx
//   Eq. 10            A_p = (d^2 psi / dF dF) : (D_p^-1 sum_j N_j du_j d_j^T F_p^n)
//   Eq. 9             -df_i = sum_p V_p N_i D_p^-1 A_p F_p^nT d_i  (du: a node position increment)
// Both halves are a G2P-like gather of a 3x3 "B = sum_j N_j u_j d_j^T" and a P2G-like
// scatter of "N_i K d_i" with a per-particle 3x3 K; between them the material's P or dP.
// V_p is the particle's initial volume, as in the explicit P2G (tau = P F^T with V_p^0).
#pragma once

#include "mpm/target.hpp"

#include "mpm/physics/implicit/stress_derivative.hpp"
#include "mpm/physics/transfer_kernels.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// One node of the stencil as these kernels see it: N_i and d_i = x_i^n - x_p^n (no index,
// so that it serves SIMD types too; callers count the nodes: a, b, c in {0, 1, 2}, c fastest).
template <class T>
struct ImplicitNode {
  T N;
  T dpos[3];
};

template <int Order, class T, Model Md, class F>
[[gnu::always_inline]] inline void for_each_implicit_node(const Stencil<T, Order>& s,
                                                         const StepConstants<T, Order, Md>& k, F&& f) {
  constexpr int W = BSpline<Order>::width;
  ImplicitNode<T> n;
  for (int a = 0; a < W; ++a) {
    n.dpos[0] = (T(a) - s.fx[0]) * k.dx;
    for (int b = 0; b < W; ++b) {
      n.dpos[1] = (T(b) - s.fx[1]) * k.dx;
      const T wab = s.w[0][a] * s.w[1][b];
      for (int c = 0; c < W; ++c) {
        n.dpos[2] = (T(c) - s.fx[2]) * k.dx;
        n.N = wab * s.w[2][c];
        f(static_cast<const ImplicitNode<T>&>(n));
      }
    }
  }
}

// B = sum_i N_i u_i d_i^T over the stencil; gather(node) returns the node's 3 values.
template <int Order, class T, Model Md, class Gather>
inline Mat3<T> gather_moment(const Stencil<T, Order>& s, const StepConstants<T, Order, Md>& k, Gather&& gather) {
  Mat3<T> B = Mat3<T>::zero();
  for_each_implicit_node(s, k, [&](const ImplicitNode<T>& n) {
    const auto* u = gather(n);
    for (int r = 0; r < 3; ++r) {
      const T Nu = n.N * T(u[r]);
      for (int c = 0; c < 3; ++c) B(r, c) = B(r, c) + Nu * n.dpos[c];
    }
  });
  return B;
}

// Node i receives N_i K d_i: scatter(node, const T val[3]).
template <int Order, class T, Model Md, class Scatter>
inline void scatter_moment(const Stencil<T, Order>& s, const StepConstants<T, Order, Md>& k, const Mat3<T>& K,
                           Scatter&& scatter) {
  for_each_implicit_node(s, k, [&](const ImplicitNode<T>& n) {
    T val[3];
    for (int r = 0; r < 3; ++r) val[r] = n.N * (K(r, 0) * n.dpos[0] + K(r, 1) * n.dpos[1] + K(r, 2) * n.dpos[2]);
    scatter(n, val);
  });
}

// G2P with the solved velocities, for any T: v_p = sum N_i v_i, B = sum N_i v_i d_i^T, then
// transfer_kernels.hpp's g2p_finish (C_p = D^-1 B, F_p = (I + dt C_p) F_p = F_p(v), x_p += dt v_p).
template <int Order, class T, Model Md, class Gather>
inline void g2p_implicit(ParticleState<T>& p, const StepConstants<T, Order, Md>& k, Gather&& gather) {
  const Stencil<T, Order> s = stencil_at<Order>(p.x, k.inv_dx);
  T v[3] = {T(0), T(0), T(0)};
  Mat3<T> B = Mat3<T>::zero();
  for_each_implicit_node(s, k, [&](const ImplicitNode<T>& n) {
    const auto* u = gather(n);
    for (int r = 0; r < 3; ++r) {
      const T Nu = n.N * T(u[r]);
      v[r] = v[r] + Nu;
      for (int c = 0; c < 3; ++c) B(r, c) = B(r, c) + Nu * n.dpos[c];
    }
  });
  g2p_finish<Scheme::mls>(p, k, v, B, B);
}

// Eq. 6-7: F_p(v) = (I + dt D^-1 B_v) F^n, with the strain G = F_p(v) - I beside it, summed
// as (F^n - I) + dt D^-1 B_v F^n: F^n - I is exact (F^n's entries lie within a factor 2 of
// I's, Sterbenz) and the sum rounds relative to |G|. From F itself G would carry F's
// rounding, eps |F| = 6e-8 in float, a strain that does not change smoothly with v: the
// force becomes a staircase of E eps steps, and a stiff body's float Newton stalls on it
// (results/IMPLICIT.md, "Float precision").
template <class T>
struct MovedF {
  Mat3<T> F, G;
};
template <int Order, class T, Model Md>
inline MovedF<T> moved_F(const Mat3<T>& Bv, const Mat3<T>& Fn, const StepConstants<T, Order, Md>& k) {
  Mat3<T> L;
  const T s = k.dt * k.m_inv;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) L(r, c) = s * Bv(r, c);
  const Mat3<T> LF = matmul(L, Fn);
  MovedF<T> m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      m.F(r, c) = Fn(r, c) + LF(r, c);
      m.G(r, c) = (r == c ? Fn(r, c) - T(1) : Fn(r, c)) + LF(r, c);
    }
  return m;
}

// K = V D^-1 S F^nT, the per-particle factor of both scatters (S = P for the force, with
// the sign of Eq. 5 applied by the caller; S = A_p for the differential).
template <int Order, class T, Model Md>
inline Mat3<T> stress_factor(const Mat3<T>& S, const Mat3<T>& Fn, T volume, const StepConstants<T, Order, Md>& k) {
  const Mat3<T> SF = mul_abt(S, Fn);
  const T c = volume * k.m_inv;
  Mat3<T> K;
  for (int r = 0; r < 3; ++r)
    for (int c2 = 0; c2 < 3; ++c2) K(r, c2) = c * SF(r, c2);
  return K;
}

// Eq. 10's dF: D^-1 B_du F^n.
template <int Order, class T, Model Md>
inline Mat3<T> increment_F(const Mat3<T>& Bdu, const Mat3<T>& Fn, const StepConstants<T, Order, Md>& k) {
  const Mat3<T> BF = matmul(Bdu, Fn);
  Mat3<T> dF;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) dF(r, c) = k.m_inv * BF(r, c);
  return dF;
}

// One particle's force (Eq. 5) at node velocities read by gather: linearizes the material
// at F_p(v) into `point` and scatters f_i = -N_i K d_i. Returns V_p psi(F_p).
template <int Order, class T, Model Md, class Gather, class Scatter>
inline T force_particle(const Stencil<T, Order>& s, const Mat3<T>& Fn, T volume, const StepConstants<T, Order, Md>& k,
                        ElasticPoint<Md, T>& point, Gather&& gather, Scatter&& scatter) {
  const Mat3<T> Bv = gather_moment(s, k, gather);
  const MovedF<T> moved = moved_F(Bv, Fn, k);
  point.make(k.mat, moved.F, moved.G);
  Mat3<T> K = stress_factor(point.P, Fn, volume, k);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) K(r, c) = T(0) - K(r, c);
  scatter_moment(s, k, K, scatter);
  return volume * point.psi;
}

// One particle's Hessian action (Eq. 9-10): node i receives -df_i for the position
// increments du read by gather, at the linearization `point`.
template <int Order, class T, Model Md, class Gather, class Scatter>
inline void hessian_particle(const Stencil<T, Order>& s, const Mat3<T>& Fn, T volume,
                             const StepConstants<T, Order, Md>& k, const ElasticPoint<Md, T>& point, Gather&& gather,
                             Scatter&& scatter) {
  const Mat3<T> Bdu = gather_moment(s, k, gather);
  const Mat3<T> A = point.dP(k.mat, increment_F(Bdu, Fn, k));
  scatter_moment(s, k, stress_factor(A, Fn, volume, k), scatter);
}

// The preconditioners' node blocks of H, approximated with the linear model's stiffness at
// the material's mu, lambda (exact for linear): for node i, axes a and b, dF_a = D^-1 N_i
// e_a g^T with g = F^nT d_i, and dF_a : C : dF_b = mu (|g|^2 delta_ab + g_a g_b) + lambda
// g_a g_b. Part::diagonal scatters the 3 diagonal entries (a = b: Jacobi), Part::off_diagonal
// the 3 others (xy, yz, xz: with the diagonal, block-Jacobi's symmetric 3x3 block).
// scatter(node, const T val[3]).
enum class BlockPart { diagonal, off_diagonal };
template <BlockPart Part, int Order, class T, Model Md, class Scatter>
inline void node_block_particle(const Stencil<T, Order>& s, const Mat3<T>& Fn, T volume,
                                const StepConstants<T, Order, Md>& k, T mu, T lambda, Scatter&& scatter) {
  for_each_implicit_node(s, k, [&](const ImplicitNode<T>& n) {
    T g[3];
    for (int c = 0; c < 3; ++c) g[c] = Fn(0, c) * n.dpos[0] + Fn(1, c) * n.dpos[1] + Fn(2, c) * n.dpos[2];
    const T sN = k.m_inv * n.N;
    const T w = volume * sN * sN;
    T val[3];
    if constexpr (Part == BlockPart::diagonal) {
      const T gg = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
      for (int a = 0; a < 3; ++a) val[a] = w * (mu * (gg + g[a] * g[a]) + lambda * g[a] * g[a]);
    } else {
      const T ml = w * (mu + lambda);
      val[0] = ml * g[0] * g[1];
      val[1] = ml * g[1] * g[2];
      val[2] = ml * g[0] * g[2];
    }
    scatter(n, val);
  });
}

// The Lame parameters the diagonal uses, per model.
template <Model Md, class T>
inline void diagonal_lame(const Material<Md, T>& m, T& mu, T& lambda) {
  if constexpr (Md == Model::fluid) {
    mu = T(0);
    lambda = m.K;
  } else {
    mu = m.mu;
    lambda = m.lambda;
  }
}

MPM_TARGET_END
}  // namespace mpm
