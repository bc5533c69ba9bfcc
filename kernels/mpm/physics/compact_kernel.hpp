// The compact kernel of CK-MPM and its MLS transfers, per particle (docs/design.md §8,
// "Compact kernel"). Written once, like transfer_kernels.hpp: the reference (ref-mls-ck)
// and the FLOP counter run these functions.
//
// Two grids, staggered by half a cell on every axis: grid A with node (i, j, k) at
// (i, j, k) dx, grid B with node (i, j, k) at (i + 1/2, j + 1/2, k + 1/2) dx. A particle
// talks to the 8 nodes of its cell on each grid (16 in all, against quadratic's 27). Per
// axis, with f in [0, 1) the particle's place in its cell of one grid and
// s(f) = sin(2 pi f) / (2 pi), the cell's nodes get
//   w0 = 1 - f + s(f)   (node at -f dx),      w1 = f - s(f)   (node at (1 - f) dx):
// w(d) = 1 - |d| + sin(2 pi |d|) / (2 pi) for |d| <= 1, C2, a partition of unity on each grid.
// Each grid receives the particle's full weights (so each grid update is the ordinary one),
// and G2P averages the two grids' gathers.
//
// One grid's first moment per axis is sum_i w_i (x_i - x_p) = -s(f) dx, not zero; on the
// other grid the particle sits at f -/+ 1/2, where s changes sign, so the average of the
// two is zero and the pair reproduces affine velocity fields. The second moment of the
// pair, M_p = 1/2 sum_grids sum_i N_i d_i d_i^T (d_i = x_i - x_p), is NOT diagonal: its
// off-diagonal entries are products of one grid's first moments, s(f_a) s(f_b) dx^2,
// which do not cancel. M_p is therefore a full symmetric 3x3 per particle (its diagonal
// within [0.1079, 0.125] dx^2) and is inverted per particle.
//
// MLS with B_p kept: the particle's C field holds B_p = sum N_i v_i d_i^T averaged over the
// grids (APIC's own variable), and M_p^-1 is applied where it is used, at the position of
// use: P2G sends N_i (m_p v_p + Q_p d_i) with Q_p = (-dt V_p tau_p + m_p B_p) M_p^-1, G2P
// forms C_p = B_p M_p^-1 at the gather's position for the F update. Then
// sum_grids 1/2 sum_i N_i m_p B_p M_p^-1 d_i d_i^T = m_p B_p exactly: angular momentum is
// kept to rounding, as quadratic MLS keeps it with its constant D_p.
#pragma once

#include <numbers>

#include "mpm/math.hpp"
#include "mpm/physics/transfer_kernels.hpp"
#include "mpm/target.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// The kernel's stencil of one particle on both grids: grid g's cell base node (in grid g's
// own indices), the fractions f, the two weights per axis, and M_p^-1.
// For a SIMD type T (several particles at once), base holds the matching index vector.
template <class T>
struct CompactStencil {
  static constexpr int kGrids = 2;
  using Index = decltype(to_int(T{}));
  Index base[kGrids][3];
  T fx[kGrids][3];
  T w[kGrids][3][2];
  Mat3<T> M;      // M_p (world units, dx^2 included)
  Mat3<T> m_inv;  // M_p^-1

  // x: world position; dx, inv_dx: the grid spacing.
  void compute(const T x[3], T dx, T inv_dx) {
    const T two_pi = T(2 * std::numbers::pi), inv_two_pi = T(1 / (2 * std::numbers::pi));
    T first[kGrids][3], second[kGrids][3];  // per grid and axis, in dx and dx^2
    T s_a[3];  // s(f) on grid A; on grid B the particle sits at f -/+ 1/2, where s(f_B) = -s(f_A)
    for (int g = 0; g < kGrids; ++g)
      for (int d = 0; d < 3; ++d) {
        const T X = rounded(x[d] * inv_dx) - T(0.5 * g);  // grid B's frame: shifted by half a cell
        const T b = floor_of(X);
        base[g][d] = to_int(b);
        const T f = X - b;
        fx[g][d] = f;
        if (g == 0) s_a[d] = sin_of(two_pi * f) * inv_two_pi;
        const T s = g == 0 ? s_a[d] : -s_a[d];  // three sines per particle, not six
        w[g][d][0] = T(1) - f + s;
        w[g][d][1] = f - s;
        const T e = T(1) - f;
        first[g][d] = w[g][d][1] - f;  // w0 (-f) + w1 (1 - f) = -s(f)
        second[g][d] = w[g][d][0] * f * f + w[g][d][1] * e * e;
      }
    // M_p = 1/2 sum_g [diag(second) + offdiag first_a first_b] dx^2 (tensor-product weights).
    const T half_dx2 = T(0.5) * dx * dx;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        T sum = T(0);
        for (int g = 0; g < kGrids; ++g) sum = sum + (r == c ? second[g][r] : first[g][r] * first[g][c]);
        M(r, c) = half_dx2 * sum;
      }
    m_inv = inverse_symmetric(M);
  }

  // The inverse of a symmetric 3x3 by its cofactors (M_p is positive definite: det > 0).
  static Mat3<T> inverse_symmetric(const Mat3<T>& a) {
    Mat3<T> c;
    c(0, 0) = a(1, 1) * a(2, 2) - a(1, 2) * a(1, 2);
    c(0, 1) = a(0, 2) * a(1, 2) - a(0, 1) * a(2, 2);
    c(0, 2) = a(0, 1) * a(1, 2) - a(0, 2) * a(1, 1);
    c(1, 1) = a(0, 0) * a(2, 2) - a(0, 2) * a(0, 2);
    c(1, 2) = a(0, 1) * a(0, 2) - a(0, 0) * a(1, 2);
    c(2, 2) = a(0, 0) * a(1, 1) - a(0, 1) * a(0, 1);
    const T inv_det = T(1) / (a(0, 0) * c(0, 0) + a(0, 1) * c(0, 1) + a(0, 2) * c(0, 2));
    Mat3<T> r;
    for (int i = 0; i < 3; ++i)
      for (int j = i; j < 3; ++j) r(i, j) = r(j, i) = c(i, j) * inv_det;
    return r;
  }
};

// Calls f(g, i, j, k, N, d) for the 8 nodes of the particle's cell on each grid g
// (indices in grid g's own frame), with N = w_a w_b w_c and d = x_i - x_p.
template <class T, class F>
inline void for_each_compact_node(const CompactStencil<T>& s, T dx, F&& f) {
  for (int g = 0; g < CompactStencil<T>::kGrids; ++g)
    for (int a = 0; a < 2; ++a) {
      const T d0 = (T(a) - s.fx[g][0]) * dx;
      for (int b = 0; b < 2; ++b) {
        const T d1 = (T(b) - s.fx[g][1]) * dx;
        const T wab = s.w[g][0][a] * s.w[g][1][b];
        for (int c = 0; c < 2; ++c) {
          const T dpos[3] = {d0, d1, (T(c) - s.fx[g][2]) * dx};
          f(g, s.base[g][0] + a, s.base[g][1] + b, s.base[g][2] + c, wab * s.w[g][2][c], dpos);
        }
      }
    }
}

// C_p = B_p M_p^-1 of a particle at x whose C field holds B_p, and back: the conversions at
// the interface (read_particles reports C_p, set_up receives it).
template <class T>
inline Mat3<T> compact_c_from_b(const Mat3<T>& B, const T x[3], T dx, T inv_dx) {
  CompactStencil<T> s;
  s.compute(x, dx, inv_dx);
  return matmul(B, s.m_inv);
}
template <class T>
inline Mat3<T> compact_b_from_c(const Mat3<T>& C, const T x[3], T dx, T inv_dx) {
  CompactStencil<T> s;
  s.compute(x, dx, inv_dx);
  return matmul(C, s.M);
}

// P2G's affine factor of a particle whose C holds B_p: Q_p = (-dt V_p tau_p + m_p B_p) M_p^-1.
template <class T, Model Md>
inline Mat3<T> compact_affine(const ParticleState<T>& p, const StepConstants<T, 2, Md>& k, const CompactStencil<T>& s) {
  const Mat3<T> tau = kirchhoff<Md>(k.mat, p.F, p.jp);
  Mat3<T> A;
  const T stress_scale = -k.dt * p.volume;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) A(r, c) = stress_scale * tau(r, c) + p.mass * p.C(r, c);
  return matmul(A, s.m_inv);
}

// P2G of one particle whose C holds B_p. scatter(g, i, j, k, const T dmv[3], T dm) adds to
// node (i, j, k) of grid g.
template <class T, Model Md, class Scatter>
inline void p2g_compact_particle(const ParticleState<T>& p, const StepConstants<T, 2, Md>& k, Scatter&& scatter) {
  CompactStencil<T> s;
  s.compute(p.x, k.dx, k.inv_dx);
  const Mat3<T> Q = compact_affine(p, k, s);
  T mv[3];
  for (int d = 0; d < 3; ++d) mv[d] = p.mass * p.v[d];
  for_each_compact_node(s, k.dx, [&](int g, int i, int j, int kk, T N, const T d[3]) {
    T dmv[3];
    for (int r = 0; r < 3; ++r) dmv[r] = N * (mv[r] + Q(r, 0) * d[0] + Q(r, 1) * d[1] + Q(r, 2) * d[2]);
    scatter(g, i, j, kk, dmv, N * p.mass);
  });
}

// The end of the compact kernel's G2P, given the grids' averaged v_p and B_p at the stencil s
// of the particle's position before it moves: C_p = B_p M_p^-1 there, F_p <- (I + dt C_p) F_p,
// the projection, the advection; p.C keeps B_p.
template <class T, Model Md>
inline void compact_g2p_finish(ParticleState<T>& p, const StepConstants<T, 2, Md>& k, const CompactStencil<T>& s,
                               const T v[3], const Mat3<T>& B) {
  update_f_and_advect<Md>(p, k.mat, k.dt, v, matmul(B, s.m_inv));  // C_p at the gather's position
  p.C = B;
}

// G2P of one particle, in place; gather(g, i, j, k) returns node (i, j, k)'s velocity on
// grid g. Leaves B_p in p.C.
template <class T, Model Md, class Gather>
inline void g2p_compact_particle(ParticleState<T>& p, const StepConstants<T, 2, Md>& k, Gather&& gather) {
  CompactStencil<T> s;
  s.compute(p.x, k.dx, k.inv_dx);
  T v[3] = {T(0), T(0), T(0)};
  Mat3<T> B = Mat3<T>::zero();
  for_each_compact_node(s, k.dx, [&](int g, int i, int j, int kk, T N, const T d[3]) {
    const auto* vi = gather(g, i, j, kk);
    for (int r = 0; r < 3; ++r) {
      const T Nv = T(0.5) * N * T(vi[r]);  // the average over the two grids
      v[r] = v[r] + Nv;
      for (int c = 0; c < 3; ++c) B(r, c) = B(r, c) + Nv * d[c];
    }
  });
  compact_g2p_finish(p, k, s, v, B);
}

MPM_TARGET_END
}  // namespace mpm
