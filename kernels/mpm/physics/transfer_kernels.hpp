// The per-particle physics of both schemes, written once (docs/design.md §2). Every scalar variant,
// the references and the FLOP counter run these functions; SIMD variants restate them
// with intrinsics and are checked against the references.
//
// Node offsets: for node base + (a, b, c), x_i - x_p = ((a, b, c) - fx) dx, N_i = w_a w_b w_c.
//
// MLS-MPM P2G (supplement 3.1):   Q_p = -dt V_p M_p^-1 tau_p + m_p C_p
//                           m_i += N_i m_p,  (mv)_i += N_i (m_p v_p + Q_p (x_i - x_p))
// APIC + gradN P2G:         m_i += N_i m_p,  (mv)_i += N_i m_p (v_p + C_p (x_i - x_p))
//                                            (mv)_i += dt f_i,  f_i = -V_p tau_p gradN_i
//   (the force enters the momentum channel as an impulse, so a node is 4 values in both
//    schemes; the grid update divides (mv)_i + dt f_i by m_i exactly as docs/design.md §2 writes.)
// G2P, both:                v_p = sum N_i v_i,  C_p = M_p^-1 sum N_i v_i (x_i - x_p)^T,
//                           x_p += dt v_p
//   MLS:                    F_p = (I + dt C_p) F_p
//   APIC + gradN:           F_p = (I + dt sum v_i gradN_i^T) F_p
// PIC (docs/design.md §8) is APIC + gradN with C_p = 0: P2G sends N_i m_p v_p and the force, G2P
// keeps C_p = 0 (and computes no B). PolyPIC lives in polypic.hpp: it uses these kernels'
// stencil and MLS stress term and adds its higher velocity modes.
#pragma once

#include "mpm/physics/bspline.hpp"
#include "mpm/physics/materials/model.hpp"
#include "mpm/math.hpp"
#include "mpm/particles.hpp"
#include "mpm/target.hpp"
#include "mpm/types.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// The step's constants in the kernel's scalar type, and its material (model Md, docs/design.md §9):
// the kernels below take the stress and the plastic projection from k.mat, so the model is
// part of the kernel's type and a scene's kernel holds its own material's code only.
template <class T, int Order = 2, Model Md = Model::linear>
struct StepConstants {
  static constexpr Model model = Md;
  static constexpr bool plastic = is_plastic(Md);  // the particles' jp is read and written
  T dx, inv_dx, dt, mu, lambda;
  T m_inv;  // M_p^-1 = D_p^-1 as a scalar: 4 inv_dx^2 (quadratic), 3 inv_dx^2 (cubic)
  Material<Md, T> mat;
  explicit StepConstants(const SimParams& p)
      : dx(T(p.dx)),
        inv_dx(T(p.inv_dx())),
        dt(T(p.dt)),
        mu(T(p.mu())),
        lambda(T(p.lambda())),
        m_inv(T(BSpline<Order>::kMInvFactor * p.inv_dx() * p.inv_dx())),
        mat(make_material<Md, T>(p)) {}
};

// One particle's state, as the kernels see it. jp (the plastic volume ratio) is loaded and
// stored only for the plastic models; elsewhere it is 1 and unused.
template <class T>
struct ParticleState {
  T x[3], v[3];
  Mat3<T> C, F;
  T mass, volume;
  T jp = T(1);
};

// One particle's state, or a batch of particles as SIMD lanes, read from SoA storage field
// by field: load(const T* field) returns the value (or lanes) of the particle(s) wanted.
// Plastic: also jp. WithF = false leaves F (and jp) out, as identity (and 1): for a P2G that
// takes a carried stress instead (kTau, particles.hpp), which needs neither.
template <class V, bool Plastic = false, bool WithF = true, class T, class Load>
[[gnu::always_inline]] inline ParticleState<V> load_state(const Particles<T>& ps, Load&& load) {
  ParticleState<V> p;
  for (int d = 0; d < 3; ++d) {
    p.x[d] = load(ps.x(d));
    p.v[d] = load(ps.v(d));
  }
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      p.C(r, c) = load(ps.C(r, c));
      if constexpr (WithF)
        p.F(r, c) = load(ps.F(r, c));
      else
        p.F(r, c) = r == c ? V(1.0f) : V(0.0f);
    }
  p.mass = load(ps.mass());
  p.volume = load(ps.volume());
  if constexpr (Plastic && WithF) p.jp = load(ps.jp());
  return p;
}

// The carried stress (kTau, particles.hpp) of the particle(s) that load(const T* field) reads,
// and its store after G2P: six fields, the upper triangle.
template <class V, class T, class Load>
[[gnu::always_inline]] inline Mat3<V> load_carried_tau(const Particles<T>& ps, Load&& load) {
  Mat3<V> tau;
  for (int r = 0; r < 3; ++r)
    for (int c = r; c < 3; ++c) tau(r, c) = tau(c, r) = load(ps.field(tau_field(r, c)));
  return tau;
}
template <class V, class T, class Store>
[[gnu::always_inline]] inline void store_carried_tau(Particles<T>& ps, const Mat3<V>& tau, Store&& store) {
  for (int r = 0; r < 3; ++r)
    for (int c = r; c < 3; ++c) store(ps.field(tau_field(r, c)), tau(r, c));
}

// Writes back what G2P changes: x, v, C, F (and, Plastic, jp); store(T* field, value)
// writes the particle(s).
template <bool Plastic = false, class V, class T, class Store>
[[gnu::always_inline]] inline void store_state(Particles<T>& ps, const ParticleState<V>& p, Store&& store) {
  for (int d = 0; d < 3; ++d) {
    store(ps.x(d), p.x[d]);
    store(ps.v(d), p.v[d]);
  }
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      store(ps.C(r, c), p.C(r, c));
      store(ps.F(r, c), p.F(r, c));
    }
  if constexpr (Plastic) store(ps.jp(), p.jp);
}

// The per-particle factors of P2G, before the node loop:
//   mv = m_p v_p;
//   MLS:  A = Q_p = -dt V_p M_p^-1 tau_p + m_p C_p  (stress fused into the affine term)
//   APIC: A = m_p C_p, and Sf = -dt V_p tau_p, the impulse factor of dt f_i = Sf gradN_i.
// Node i then receives N_i (mv + A (x_i - x_p)) [+ Sf gradN_i] and N_i m_p.
template <class T>
struct P2GTerms {
  T mv[3];
  Mat3<T> A, Sf;
};

// From the particle's Kirchhoff stress tau (p2g_terms computes it; the dense variants
// compute it for eight particles at once beforehand, material_batch.hpp).
template <Scheme S, int Order, class T, Model Md>
inline P2GTerms<T> p2g_terms_from(const ParticleState<T>& p, const StepConstants<T, Order, Md>& k, const Mat3<T>& tau) {
  P2GTerms<T> t;
  for (int d = 0; d < 3; ++d) t.mv[d] = p.mass * p.v[d];
  if constexpr (!uses_grad_n(S)) {  // mls, polypic: the stress fused into the affine term
    const T stress_scale = -k.dt * p.volume * k.m_inv;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) t.A(r, c) = stress_scale * tau(r, c) + p.mass * p.C(r, c);
  } else {
    const T force_scale = -k.dt * p.volume;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        t.A(r, c) = S == Scheme::pic ? T(0) : p.mass * p.C(r, c);  // PIC: C_p = 0 (no work: see p2g_particle)
        t.Sf(r, c) = force_scale * tau(r, c);
      }
  }
  return t;
}

template <Scheme S, int Order, class T, Model Md>
inline P2GTerms<T> p2g_terms(const ParticleState<T>& p, const StepConstants<T, Order, Md>& k) {
  return p2g_terms_from<S>(p, k, kirchhoff<Md>(k.mat, p.F, p.jp));
}

// The stencil of a particle at world position x.
template <int Order, class T>
inline Stencil<T, Order> stencil_at(const T x[3], T inv_dx) {
  T X[3];
  for (int d = 0; d < 3; ++d) X[d] = rounded(x[d] * inv_dx);  // rounded: see math.hpp
  Stencil<T, Order> s;
  s.compute(X);
  return s;
}

// The end of G2P, shared by every variant: given v_p and B = sum N_i v_i (x_i - x_p)^T
// (and, for APIC, G = sum v_i gradN_i^T), set C_p = M_p^-1 B, update F, project it (the
// fluid's and the plastic models' step after the F update, docs/design.md §9) and advect.
// Project = false leaves the projection to the caller (the dense variants project eight
// particles at once afterwards, material_batch.hpp).
// The part every kernel's G2P ends with, given the velocity gradient L of the F update:
// F <- (I + dt L) F, the projection (Project), v_p = v and the advection x_p += dt v.
// mat: the model Md's material (StepConstants::mat).
template <Model Md, bool Project = true, class T, class Mat>
inline void update_f_and_advect(ParticleState<T>& p, const Mat& mat, T dt, const T v[3], const Mat3<T>& L) {
  Mat3<T> dF;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) dF(r, c) = dt * L(r, c);
  const Mat3<T> dFF = matmul(dF, p.F);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p.F(r, c) = p.F(r, c) + dFF(r, c);
  if constexpr (Project) plastic_project<Md>(mat, p.F, p.jp);
  for (int d = 0; d < 3; ++d) {
    p.v[d] = v[d];
    p.x[d] = p.x[d] + dt * v[d];
  }
}

template <Scheme S, bool Project = true, int Order, class T, Model Md>
inline void g2p_finish(ParticleState<T>& p, const StepConstants<T, Order, Md>& k, const T v[3], const Mat3<T>& B,
                       const Mat3<T>& G) {
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p.C(r, c) = S == Scheme::pic ? T(0) : k.m_inv * B(r, c);
  // F <- (I + dt L) F, with L = C_p (MLS, PolyPIC) or sum v_i gradN_i^T (APIC + gradN, PIC).
  update_f_and_advect<Md, Project>(p, k.mat, k.dt, v, uses_grad_n(S) ? G : p.C);
}

// One node of a particle's stencil, as both transfers see it.
template <class T>
struct StencilNode {
  int i, j, k;     // global node index
  T N;             // N_i = w_a w_b w_c
  T dpos[3];       // x_i - x_p = ((a, b, c) - fx) dx
  T gN[3];         // gradN_i (filled only when asked for)
};

// Calls f(node) for the W^3 nodes of the stencil; with Grad, gradN_i is computed too:
// gradN_i = inv_dx (dw_a w_b w_c, w_a dw_b w_c, w_a w_b dw_c); without Offsets, x_i - x_p
// is not (PIC needs none).
template <bool Grad, bool Offsets = true, int Order, class T, Model Md, class F>
inline void for_each_node(const Stencil<T, Order>& s, const StepConstants<T, Order, Md>& k, F&& f) {
  constexpr int W = BSpline<Order>::width;
  StencilNode<T> n;
  for (int a = 0; a < W; ++a) {
    if constexpr (Offsets) n.dpos[0] = (T(a) - s.fx[0]) * k.dx;
    for (int b = 0; b < W; ++b) {
      if constexpr (Offsets) n.dpos[1] = (T(b) - s.fx[1]) * k.dx;
      const T wab = s.w[0][a] * s.w[1][b];
      for (int c = 0; c < W; ++c) {
        if constexpr (Offsets) n.dpos[2] = (T(c) - s.fx[2]) * k.dx;
        n.N = wab * s.w[2][c];
        n.i = s.base[0] + a;
        n.j = s.base[1] + b;
        n.k = s.base[2] + c;
        if constexpr (Grad) {
          n.gN[0] = k.inv_dx * s.dw[0][a] * s.w[1][b] * s.w[2][c];
          n.gN[1] = k.inv_dx * s.w[0][a] * s.dw[1][b] * s.w[2][c];
          n.gN[2] = k.inv_dx * wab * s.dw[2][c];
        }
        f(static_cast<const StencilNode<T>&>(n));
      }
    }
  }
}

// The momentum one node of a particle's stencil receives in P2G: N_i (mv + A (x_i - x_p))
// [+ Sf gradN_i].
template <Scheme S, class T>
[[gnu::always_inline]] inline void node_momentum(const P2GTerms<T>& t, const StencilNode<T>& n, T dmv[3]) {
  for (int r = 0; r < 3; ++r)
    if constexpr (S == Scheme::pic)
      dmv[r] = n.N * t.mv[r];
    else
      dmv[r] = n.N * (t.mv[r] + t.A(r, 0) * n.dpos[0] + t.A(r, 1) * n.dpos[1] + t.A(r, 2) * n.dpos[2]);
  if constexpr (uses_grad_n(S))
    for (int r = 0; r < 3; ++r)
      dmv[r] = dmv[r] + t.Sf(r, 0) * n.gN[0] + t.Sf(r, 1) * n.gN[1] + t.Sf(r, 2) * n.gN[2];
}

// What one node's velocity vi adds to G2P's sums v, B = sum N_i v_i (x_i - x_p)^T and
// (APIC + gradN) G = sum v_i gradN_i^T.
template <Scheme S, class T, class Vi>
[[gnu::always_inline]] inline void add_node_velocity(const StencilNode<T>& n, const Vi* vi, T v[3], Mat3<T>& B, Mat3<T>& G) {
  for (int r = 0; r < 3; ++r) {
    const T Nv = n.N * T(vi[r]);
    v[r] = v[r] + Nv;
    if constexpr (S != Scheme::pic)
      for (int c = 0; c < 3; ++c) B(r, c) = B(r, c) + Nv * n.dpos[c];
    if constexpr (uses_grad_n(S))
      for (int c = 0; c < 3; ++c) G(r, c) = G(r, c) + T(vi[r]) * n.gN[c];
  }
}

// P2G of one particle. scatter(i, j, k, const T dmv[3], T dm) adds to node (i, j, k).
template <Scheme S, int Order, class T, Model Md, class Scatter>
inline void p2g_particle(const ParticleState<T>& p, const StepConstants<T, Order, Md>& k,
                         Scatter&& scatter) {
  const Stencil<T, Order> s = stencil_at<Order>(p.x, k.inv_dx);
  const P2GTerms<T> t = p2g_terms<S>(p, k);
  for_each_node<uses_grad_n(S), S != Scheme::pic>(s, k, [&](const StencilNode<T>& n) {
    T dmv[3];
    node_momentum<S>(t, n, dmv);
    scatter(n.i, n.j, n.k, dmv, n.N * p.mass);
  });
}

// G2P of one particle, in place. gather(i, j, k) returns the node velocity (3 values).
template <Scheme S, int Order, class T, Model Md, class Gather>
inline void g2p_particle(ParticleState<T>& p, const StepConstants<T, Order, Md>& k, Gather&& gather) {
  const Stencil<T, Order> s = stencil_at<Order>(p.x, k.inv_dx);
  T v[3] = {T(0), T(0), T(0)};
  Mat3<T> B = Mat3<T>::zero();  // sum N_i v_i (x_i - x_p)^T
  Mat3<T> G = Mat3<T>::zero();  // sum v_i gradN_i^T (APIC + gradN only)
  for_each_node<uses_grad_n(S), S != Scheme::pic>(s, k,
                                                   [&](const StencilNode<T>& n) { add_node_velocity<S>(n, gather(n.i, n.j, n.k), v, B, G); });
  g2p_finish<S>(p, k, v, B, G);
}

MPM_TARGET_END
}  // namespace mpm
