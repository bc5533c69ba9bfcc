// The 27-node loops of P2G and G2P with a grid node as one __m128 register
// (momentum or velocity x, y, z, mass), FMA throughout: the paper's low-level design
// (supplement 3.2, "Low-level performance engineering"). The per-particle factors come
// from transfer_kernels.hpp (p2g_terms, stencil_at, g2p_finish), so the physics is the
// same as the references'; only the node loops are restated here.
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

#if !defined(__AVX2__) || !defined(__FMA__)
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
#include "mpm/transfer_kernels.hpp"

namespace mpm {
inline namespace MPM_TARGET_NS {

template <int I>
using Idx = std::integral_constant<int, I>;

// f(0) .. f(W - 1): with compile-time indices when unrolled, a real loop otherwise.
template <int W, bool Unroll, class F>
[[gnu::always_inline]] inline void repeat_n(F&& f) {
  if constexpr (Unroll) {
    [&]<int... I>(std::integer_sequence<int, I...>) { (f(Idx<I>{}), ...); }(std::make_integer_sequence<int, W>{});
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

// The 27 nodes from a particle's base node in an arena of NX x NY x NZ nodes: strides are
// compile-time constants.
template <int NY, int NZ>
struct ArenaNodes {
  float* base;
  float* at(auto a, auto b, auto c) const { return base + (a * (NY * NZ) + b * NZ + c) * 4; }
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
  constexpr int W = Factors::W;  // nodes per axis: 3 quadratic, 4 cubic
  const __m128 A0 = f.A(0), A1 = f.A(1), A2 = f.A(2);
  const __m128 mv4 = f.mv();
  __m128 Wz[W], Dz[W];
  for (int c = 0; c < W; ++c) {
    Wz[c] = _mm_set1_ps(f.w(2, c));
    Dz[c] = _mm_set1_ps(f.d(2, c));
  }
  [[maybe_unused]] __m128 S0, S1, S2, Gz[W];
  if constexpr (uses_grad_n(S)) {
    S0 = f.Sf(0);
    S1 = f.Sf(1);
    S2 = f.Sf(2);
    for (int c = 0; c < W; ++c) Gz[c] = _mm_set1_ps(f.gw(2, c));
  }
  // PIC (C_p = 0): the node gets N (m v, m) and the force; no affine term.
  constexpr bool affine = S != Scheme::pic;
  repeat_n<W, Unroll>([&](auto a) {
    const __m128 ta = affine ? _mm_fmadd_ps(A0, _mm_set1_ps(f.d(0, a)), mv4) : mv4;
    repeat_n<W, Unroll>([&](auto b) {
      const __m128 tab = affine ? _mm_fmadd_ps(A1, _mm_set1_ps(f.d(1, b)), ta) : ta;
      const __m128 wab = _mm_set1_ps(f.w(0, a) * f.w(1, b));
      [[maybe_unused]] __m128 fab, S2ab;
      if constexpr (uses_grad_n(S)) {
        // dt f_i = Sf gradN_i = (S_0 gw_a w_b + S_1 w_a gw_b) w_c + (S_2 w_a w_b) gw_c
        fab = _mm_fmadd_ps(S0, _mm_set1_ps(f.gw(0, a) * f.w(1, b)), _mm_mul_ps(S1, _mm_set1_ps(f.w(0, a) * f.gw(1, b))));
        S2ab = _mm_mul_ps(S2, wab);
      }
      repeat_n<W, Unroll>([&](auto c) {
        float* node = nodes.at(a, b, c);
        const __m128 val = affine ? _mm_fmadd_ps(A2, Dz[c], tab) : tab;
        __m128 acc = _mm_fmadd_ps(_mm_mul_ps(wab, Wz[c]), val, _mm_load_ps(node));
        if constexpr (uses_grad_n(S)) {
          acc = _mm_fmadd_ps(fab, Wz[c], acc);
          acc = _mm_fmadd_ps(S2ab, Gz[c], acc);
        }
        _mm_store_ps(node, acc);
      });
    });
  });
}

// Gathers v_p, B = sum N v_i (x_i - x_p)^T and, for APIC, G = sum v_i gradN_i^T, as
// registers whose lanes 0..2 are the rows (lane 3 carries mass-weighted sums; ignored).
struct G2PSums {
  __m128 v, B[3], G[3];  // B[c], G[c]: column c
};

template <Scheme S, bool Unroll, class Factors, class Nodes>
[[gnu::always_inline]] inline G2PSums g2p_node4(const Factors& f, const Nodes& nodes) {
  constexpr int W = Factors::W;
  G2PSums r;
  r.v = r.B[0] = r.B[1] = r.B[2] = r.G[0] = r.G[1] = r.G[2] = _mm_setzero_ps();
  __m128 Wz[W], WDz[W];
  for (int c = 0; c < W; ++c) {
    Wz[c] = _mm_set1_ps(f.w(2, c));
    WDz[c] = _mm_set1_ps(f.w(2, c) * f.d(2, c));
  }
  [[maybe_unused]] __m128 Gz[W];
  if constexpr (uses_grad_n(S))
    for (int c = 0; c < W; ++c) Gz[c] = _mm_set1_ps(f.gw(2, c));
  repeat_n<W, Unroll>([&](auto a) {
    __m128 sa = _mm_setzero_ps();
    repeat_n<W, Unroll>([&](auto b) {
      __m128 u = _mm_setzero_ps(), y = u;
      [[maybe_unused]] __m128 z = u;
      repeat_n<W, Unroll>([&](auto c) {
        const __m128 vi = _mm_load_ps(nodes.at(a, b, c));
        u = _mm_fmadd_ps(vi, Wz[c], u);
        if constexpr (S != Scheme::pic) y = _mm_fmadd_ps(vi, WDz[c], y);  // PIC needs no B
        if constexpr (uses_grad_n(S)) z = _mm_fmadd_ps(vi, Gz[c], z);
      });
      const __m128 wab = _mm_set1_ps(f.w(0, a) * f.w(1, b));
      const __m128 sab = _mm_mul_ps(wab, u);
      sa = _mm_add_ps(sa, sab);
      if constexpr (S != Scheme::pic) {
        r.B[1] = _mm_fmadd_ps(sab, _mm_set1_ps(f.d(1, b)), r.B[1]);
        r.B[2] = _mm_fmadd_ps(wab, y, r.B[2]);
      }
      if constexpr (uses_grad_n(S)) {
        r.G[0] = _mm_fmadd_ps(u, _mm_set1_ps(f.gw(0, a) * f.w(1, b)), r.G[0]);
        r.G[1] = _mm_fmadd_ps(u, _mm_set1_ps(f.w(0, a) * f.gw(1, b)), r.G[1]);
        r.G[2] = _mm_fmadd_ps(z, wab, r.G[2]);
      }
    });
    r.v = _mm_add_ps(r.v, sa);
    if constexpr (S != Scheme::pic) r.B[0] = _mm_fmadd_ps(sa, _mm_set1_ps(f.d(0, a)), r.B[0]);
  });
  return r;
}

// G2PSums as the scalars g2p_finish takes.
inline void unpack(const G2PSums& r, float v[3], Mat3<float>& B, Mat3<float>& G) {
  alignas(16) float tmp[7][4];
  _mm_store_ps(tmp[0], r.v);
  for (int c = 0; c < 3; ++c) {
    _mm_store_ps(tmp[1 + c], r.B[c]);
    _mm_store_ps(tmp[4 + c], r.G[c]);
  }
  for (int row = 0; row < 3; ++row) {
    v[row] = tmp[0][row];
    for (int c = 0; c < 3; ++c) {
      B(row, c) = tmp[1 + c][row];
      G(row, c) = tmp[4 + c][row];
    }
  }
}

}  // namespace MPM_TARGET_NS
}  // namespace mpm
