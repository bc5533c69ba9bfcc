// The 27-node loops of P2G and G2P with a grid node as one register (momentum or velocity
// x, y, z, mass), FMA throughout: the paper's low-level design (supplement 3.2, "Low-level
// performance engineering"). The per-particle factors come from transfer_kernels.hpp
// (p2g_terms, stencil_at, g2p_finish), so the physics is the same as the references'; only
// the node loops are restated here.
//
// The loops are generic over the node's number type T, taken from the factors (the type
// f.w() returns): NodeReg<T> names its register and the few operations used. NodeReg<float>
// is an __m128 (below); NodeReg<double> an __m256d (simd_node4d.hpp).
//
// Unroll = true expands the 3 x 3 x 3 loop at compile time, so that with an arena of
// compile-time strides every node address is a constant offset from the particle's base
// (the paper's hand unrolling); Unroll = false keeps a real loop (#pragma GCC unroll 1).
//
// Sums are hoisted out of the inner loop. For node (a, b, c), d = ((a, b, c) - fx) dx:
//   P2G:  t_a = mv + A_0 d_a, t_ab = t_a + A_1 d_b, node += N (t_ab + A_2 d_c)
//         (lane 3: A has zeros there and mv holds m_p, so the mass scatters with the momentum)
//   G2P:  u_ab = sum_c w_c v_i, y_ab = sum_c w_c d_c v_i; s_ab = w_a w_b u_ab;
//         v = sum s_ab, B_0 = sum_a d_a sum_b s_ab, B_1 = sum d_b s_ab, B_2 = sum w_a w_b y_ab.
#pragma once

#if !MPM_TARGET_HAS_AVX2
#error "simd_node4.hpp needs AVX2 and FMA: register the including variant as avx2 or avx512"
#endif

// gcc 12.2 (Debian 12) warns that the undefined pass-through operand inside several AVX-512
// intrinsics "is used uninitialized" (gcc PR 105593, fixed in 12.3); the warning is located in
// the intrinsics header, so silencing it around the include silences exactly that.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop

#include <cstddef>
#include <type_traits>
#include <utility>

#include "mpm/target.hpp"
#include "mpm/physics/transfer_kernels.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <int I>
using Idx = std::integral_constant<int, I>;

// The unrolled loops' bodies are lambdas, and gcc inlines a lambda only while the
// translation unit's growth budget lasts: with one material per variant file it did; with
// six (issue 10) it stopped inlining the per-slab lambdas of p2g_node4 / g2p_node4, and
// avx2-mls's P2G became a call per 9 nodes (results/MATERIALS.md). Forced, as the functions
// that hold them already are.
#define MPM_INLINE_LAMBDA __attribute__((always_inline))

// A grid node of T as one register, and what the node loops do with it.
template <class T>
struct NodeReg;

template <>
struct NodeReg<float> {
  using V = __m128;
  [[gnu::always_inline]] static V zero() { return _mm_setzero_ps(); }
  [[gnu::always_inline]] static V set1(float x) { return _mm_set1_ps(x); }
  [[gnu::always_inline]] static V load(const float* p) { return _mm_load_ps(p); }
  [[gnu::always_inline]] static void store(float* p, V x) { _mm_store_ps(p, x); }
  [[gnu::always_inline]] static V add(V a, V b) { return _mm_add_ps(a, b); }
  [[gnu::always_inline]] static V mul(V a, V b) { return _mm_mul_ps(a, b); }
  [[gnu::always_inline]] static V fmadd(V a, V b, V c) { return _mm_fmadd_ps(a, b, c); }
};

// The node type of a factors type: what its w() returns.
template <class Factors>
using FactorScalar = std::remove_cvref_t<decltype(std::declval<const Factors&>().w(0, 0))>;

// f(0) .. f(W - 1): with compile-time indices when unrolled, a real loop otherwise.
template <int W, bool Unroll, class F>
[[gnu::always_inline]] inline void repeat_n(F&& f) {
  if constexpr (Unroll) {
    [&]<int... I>(std::integer_sequence<int, I...>) MPM_INLINE_LAMBDA { (f(Idx<I>{}), ...); }(std::make_integer_sequence<int, W>{});
  } else {
#pragma GCC unroll 1
    for (int i = 0; i < W; ++i) f(i);
  }
}

// The nodes from a particle's base node in a dense grid: runtime strides.
struct DenseNodes {
  float* base;
  std::ptrdiff_t sx, sy;  // floats between nodes along x and y
  float* at(auto a, auto b, auto c) const { return base + a * sx + b * sy + c * 4; }
};

// The 27 nodes from a particle's base node in an arena of NX x NY x NZ nodes of T: strides
// are compile-time constants.
template <int NY, int NZ, class T = float>
struct ArenaNodes {
  T* base;
  T* at(auto a, auto b, auto c) const { return base + (a * (NY * NZ) + b * NZ + c) * 4; }
};

[[gnu::always_inline]] inline __m128 column(const Mat3<float>& M, int c) {
  return _mm_setr_ps(M(0, c), M(1, c), M(2, c), 0.0f);
}

// Node offsets (a - fx) dx per axis, and the derivative weights times inv_dx.
template <int Order = 2>
struct AxisTables {
  static constexpr int W = BSpline<Order>::width;
  float d[3][W];
  float gw[3][W];
  AxisTables(const Stencil<float, Order>& s, float dx, float inv_dx) {
    for (int ax = 0; ax < 3; ++ax)
      for (int a = 0; a < W; ++a) {
        d[ax][a] = (float(a) - s.fx[ax]) * dx;
        gw[ax][a] = s.dw[ax][a] * inv_dx;
      }
  }
};

// What the node loops read of one particle: weights w(axis, a), offsets d(axis, a) =
// (a - fx) dx, scaled derivatives gw(axis, a) = dw inv_dx, and for P2G the columns of A
// and Sf and (m v, m) as registers. ScalarFactors computes them for one particle;
// simd_f8.hpp's BatchLane reads them from a batch of eight computed together.
template <int Order = 2>
struct ScalarFactors {
  static constexpr int W = BSpline<Order>::width;
  const Stencil<float, Order>& s;
  const AxisTables<Order>& tab;
  const P2GTerms<float>* t = nullptr;
  float mass = 0;
  float w(int ax, int a) const { return s.w[ax][a]; }
  float d(int ax, int a) const { return tab.d[ax][a]; }
  float gw(int ax, int a) const { return tab.gw[ax][a]; }
  __m128 A(int c) const { return column(t->A, c); }
  __m128 Sf(int c) const { return column(t->Sf, c); }
  __m128 mv() const { return _mm_setr_ps(t->mv[0], t->mv[1], t->mv[2], mass); }
};

template <Scheme S, bool Unroll, class Factors, class Nodes>
[[gnu::always_inline]] inline void p2g_node4(const Factors& f, const Nodes& nodes) {
  using R = NodeReg<FactorScalar<Factors>>;
  using V = typename R::V;
  constexpr int W = Factors::W;  // nodes per axis: 3 quadratic, 4 cubic
  const V A0 = f.A(0), A1 = f.A(1), A2 = f.A(2);
  const V mv4 = f.mv();
  V Wz[W], Dz[W];
  for (int c = 0; c < W; ++c) {
    Wz[c] = R::set1(f.w(2, c));
    Dz[c] = R::set1(f.d(2, c));
  }
  [[maybe_unused]] V S0, S1, S2, Gz[W];
  if constexpr (uses_grad_n(S)) {
    S0 = f.Sf(0);
    S1 = f.Sf(1);
    S2 = f.Sf(2);
    for (int c = 0; c < W; ++c) Gz[c] = R::set1(f.gw(2, c));
  }
  // PIC (C_p = 0): the node gets N (m v, m) and the force; no affine term.
  constexpr bool affine = S != Scheme::pic;
  repeat_n<W, Unroll>([&](auto a) MPM_INLINE_LAMBDA {
    const V ta = affine ? R::fmadd(A0, R::set1(f.d(0, a)), mv4) : mv4;
    repeat_n<W, Unroll>([&](auto b) MPM_INLINE_LAMBDA {
      const V tab = affine ? R::fmadd(A1, R::set1(f.d(1, b)), ta) : ta;
      const V wab = R::set1(f.w(0, a) * f.w(1, b));
      [[maybe_unused]] V fab, S2ab;
      if constexpr (uses_grad_n(S)) {
        // dt f_i = Sf gradN_i = (S_0 gw_a w_b + S_1 w_a gw_b) w_c + (S_2 w_a w_b) gw_c
        fab = R::fmadd(S0, R::set1(f.gw(0, a) * f.w(1, b)), R::mul(S1, R::set1(f.w(0, a) * f.gw(1, b))));
        S2ab = R::mul(S2, wab);
      }
      repeat_n<W, Unroll>([&](auto c) MPM_INLINE_LAMBDA {
        auto* node = nodes.at(a, b, c);
        const V val = affine ? R::fmadd(A2, Dz[c], tab) : tab;
        V acc = R::fmadd(R::mul(wab, Wz[c]), val, R::load(node));
        if constexpr (uses_grad_n(S)) {
          acc = R::fmadd(fab, Wz[c], acc);
          acc = R::fmadd(S2ab, Gz[c], acc);
        }
        R::store(node, acc);
      });
    });
  });
}

// Gathers v_p, B = sum N v_i (x_i - x_p)^T and, for APIC, G = sum v_i gradN_i^T, as
// registers whose lanes 0..2 are the rows (lane 3 carries mass-weighted sums; ignored).
template <class T>
struct G2PSumsT {
  typename NodeReg<T>::V v, B[3], G[3];  // B[c], G[c]: column c
};
using G2PSums = G2PSumsT<float>;

template <Scheme S, bool Unroll, class Factors, class Nodes>
[[gnu::always_inline]] inline G2PSumsT<FactorScalar<Factors>> g2p_node4(const Factors& f, const Nodes& nodes) {
  using R = NodeReg<FactorScalar<Factors>>;
  using V = typename R::V;
  constexpr int W = Factors::W;
  G2PSumsT<FactorScalar<Factors>> r;
  r.v = r.B[0] = r.B[1] = r.B[2] = r.G[0] = r.G[1] = r.G[2] = R::zero();
  V Wz[W], WDz[W];
  for (int c = 0; c < W; ++c) {
    Wz[c] = R::set1(f.w(2, c));
    WDz[c] = R::set1(f.w(2, c) * f.d(2, c));
  }
  [[maybe_unused]] V Gz[W];
  if constexpr (uses_grad_n(S))
    for (int c = 0; c < W; ++c) Gz[c] = R::set1(f.gw(2, c));
  repeat_n<W, Unroll>([&](auto a) MPM_INLINE_LAMBDA {
    V sa = R::zero();
    repeat_n<W, Unroll>([&](auto b) MPM_INLINE_LAMBDA {
      V u = R::zero(), y = u;
      [[maybe_unused]] V z = u;
      repeat_n<W, Unroll>([&](auto c) MPM_INLINE_LAMBDA {
        const V vi = R::load(nodes.at(a, b, c));
        u = R::fmadd(vi, Wz[c], u);
        if constexpr (S != Scheme::pic) y = R::fmadd(vi, WDz[c], y);  // PIC needs no B
        if constexpr (uses_grad_n(S)) z = R::fmadd(vi, Gz[c], z);
      });
      const V wab = R::set1(f.w(0, a) * f.w(1, b));
      const V sab = R::mul(wab, u);
      sa = R::add(sa, sab);
      if constexpr (S != Scheme::pic) {
        r.B[1] = R::fmadd(sab, R::set1(f.d(1, b)), r.B[1]);
        r.B[2] = R::fmadd(wab, y, r.B[2]);
      }
      if constexpr (uses_grad_n(S)) {
        r.G[0] = R::fmadd(u, R::set1(f.gw(0, a) * f.w(1, b)), r.G[0]);
        r.G[1] = R::fmadd(u, R::set1(f.w(0, a) * f.gw(1, b)), r.G[1]);
        r.G[2] = R::fmadd(z, wab, r.G[2]);
      }
    });
    r.v = R::add(r.v, sa);
    if constexpr (S != Scheme::pic) r.B[0] = R::fmadd(sa, R::set1(f.d(0, a)), r.B[0]);
  });
  return r;
}

// G2PSums as the scalars g2p_finish takes.
template <class T>
inline void unpack(const G2PSumsT<T>& r, T v[3], Mat3<T>& B, Mat3<T>& G) {
  using R = NodeReg<T>;
  alignas(4 * sizeof(T)) T tmp[7][4];
  R::store(tmp[0], r.v);
  for (int c = 0; c < 3; ++c) {
    R::store(tmp[1 + c], r.B[c]);
    R::store(tmp[4 + c], r.G[c]);
  }
  for (int row = 0; row < 3; ++row) {
    v[row] = tmp[0][row];
    for (int c = 0; c < 3; ++c) {
      B(row, c) = tmp[1 + c][row];
      G(row, c) = tmp[4 + c][row];
    }
  }
}

MPM_TARGET_END
}  // namespace mpm
