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

#include "mpm/target.hpp"
#include "mpm/transfer_kernels.hpp"

namespace mpm {
inline namespace MPM_TARGET_NS {

template <int I>
using Idx = std::integral_constant<int, I>;

template <bool Unroll, class F>
[[gnu::always_inline]] inline void repeat3(F&& f) {
  if constexpr (Unroll) {
    f(Idx<0>{});
    f(Idx<1>{});
    f(Idx<2>{});
  } else {
#pragma GCC unroll 1
    for (int i = 0; i < 3; ++i) f(i);
  }
}

// The 27 nodes from a particle's base node in a dense grid: runtime strides.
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
struct AxisTables {
  float d[3][3];
  float gw[3][3];
  AxisTables(const Stencil<float, 2>& s, float dx, float inv_dx) {
    for (int ax = 0; ax < 3; ++ax)
      for (int a = 0; a < 3; ++a) {
        d[ax][a] = (float(a) - s.fx[ax]) * dx;
        gw[ax][a] = s.dw[ax][a] * inv_dx;
      }
  }
};

template <Scheme S, bool Unroll, class Nodes>
[[gnu::always_inline]] inline void p2g_node4(const Stencil<float, 2>& s, const P2GTerms<float>& t, float mass,
                                             const AxisTables& tab, const Nodes& nodes) {
  const __m128 A0 = column(t.A, 0), A1 = column(t.A, 1), A2 = column(t.A, 2);
  const __m128 mv4 = _mm_setr_ps(t.mv[0], t.mv[1], t.mv[2], mass);
  [[maybe_unused]] __m128 S0, S1, S2;
  if constexpr (S == Scheme::apic) {
    S0 = column(t.Sf, 0);
    S1 = column(t.Sf, 1);
    S2 = column(t.Sf, 2);
  }
  repeat3<Unroll>([&](auto a) {
    const __m128 ta = _mm_fmadd_ps(A0, _mm_set1_ps(tab.d[0][a]), mv4);
    repeat3<Unroll>([&](auto b) {
      const __m128 tab_ab = _mm_fmadd_ps(A1, _mm_set1_ps(tab.d[1][b]), ta);
      const float wab = s.w[0][a] * s.w[1][b];
      [[maybe_unused]] __m128 fab, S2ab;
      if constexpr (S == Scheme::apic) {
        // dt f_i = Sf gradN_i = (S_0 gw_a w_b + S_1 w_a gw_b) w_c + (S_2 w_a w_b) gw_c
        fab = _mm_fmadd_ps(S0, _mm_set1_ps(tab.gw[0][a] * s.w[1][b]), _mm_mul_ps(S1, _mm_set1_ps(s.w[0][a] * tab.gw[1][b])));
        S2ab = _mm_mul_ps(S2, _mm_set1_ps(wab));
      }
      repeat3<Unroll>([&](auto c) {
        float* node = nodes.at(a, b, c);
        const __m128 val = _mm_fmadd_ps(A2, _mm_set1_ps(tab.d[2][c]), tab_ab);
        __m128 acc = _mm_fmadd_ps(_mm_set1_ps(wab * s.w[2][c]), val, _mm_load_ps(node));
        if constexpr (S == Scheme::apic) {
          acc = _mm_fmadd_ps(fab, _mm_set1_ps(s.w[2][c]), acc);
          acc = _mm_fmadd_ps(S2ab, _mm_set1_ps(tab.gw[2][c]), acc);
        }
        _mm_store_ps(node, acc);
      });
    });
  });
}

// Gathers v_p, B = sum N v_i (x_i - x_p)^T and, for APIC, G = sum v_i gradN_i^T.
template <Scheme S, bool Unroll, class Nodes>
[[gnu::always_inline]] inline void g2p_node4(const Stencil<float, 2>& s, const AxisTables& tab, const Nodes& nodes,
                                             float v[3], Mat3<float>& B, Mat3<float>& G) {
  __m128 v4 = _mm_setzero_ps(), B0 = v4, B1 = v4, B2 = v4;
  [[maybe_unused]] __m128 G0 = v4, G1 = v4, G2 = v4;
  const float wd2[3] = {s.w[2][0] * tab.d[2][0], s.w[2][1] * tab.d[2][1], s.w[2][2] * tab.d[2][2]};
  repeat3<Unroll>([&](auto a) {
    __m128 sa = _mm_setzero_ps();
    repeat3<Unroll>([&](auto b) {
      __m128 u = _mm_setzero_ps(), y = u;
      [[maybe_unused]] __m128 z = u;
      repeat3<Unroll>([&](auto c) {
        const __m128 vi = _mm_load_ps(nodes.at(a, b, c));
        u = _mm_fmadd_ps(vi, _mm_set1_ps(s.w[2][c]), u);
        y = _mm_fmadd_ps(vi, _mm_set1_ps(wd2[c]), y);
        if constexpr (S == Scheme::apic) z = _mm_fmadd_ps(vi, _mm_set1_ps(tab.gw[2][c]), z);
      });
      const float wab = s.w[0][a] * s.w[1][b];
      const __m128 sab = _mm_mul_ps(_mm_set1_ps(wab), u);
      sa = _mm_add_ps(sa, sab);
      B1 = _mm_fmadd_ps(sab, _mm_set1_ps(tab.d[1][b]), B1);
      B2 = _mm_fmadd_ps(_mm_set1_ps(wab), y, B2);
      if constexpr (S == Scheme::apic) {
        G0 = _mm_fmadd_ps(u, _mm_set1_ps(tab.gw[0][a] * s.w[1][b]), G0);
        G1 = _mm_fmadd_ps(u, _mm_set1_ps(s.w[0][a] * tab.gw[1][b]), G1);
        G2 = _mm_fmadd_ps(z, _mm_set1_ps(wab), G2);
      }
    });
    v4 = _mm_add_ps(v4, sa);
    B0 = _mm_fmadd_ps(sa, _mm_set1_ps(tab.d[0][a]), B0);
  });
  alignas(16) float tmp[4][4];
  _mm_store_ps(tmp[0], v4);
  _mm_store_ps(tmp[1], B0);
  _mm_store_ps(tmp[2], B1);
  _mm_store_ps(tmp[3], B2);
  for (int r = 0; r < 3; ++r) {
    v[r] = tmp[0][r];
    B(r, 0) = tmp[1][r];
    B(r, 1) = tmp[2][r];
    B(r, 2) = tmp[3][r];
  }
  if constexpr (S == Scheme::apic) {
    _mm_store_ps(tmp[1], G0);
    _mm_store_ps(tmp[2], G1);
    _mm_store_ps(tmp[3], G2);
    for (int r = 0; r < 3; ++r) {
      G(r, 0) = tmp[1][r];
      G(r, 1) = tmp[2][r];
      G(r, 2) = tmp[3][r];
    }
  }
}

}  // namespace MPM_TARGET_NS
}  // namespace mpm
