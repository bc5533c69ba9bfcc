// AVX-512 node kernels for an arena: the three nodes (a, b, 0..2) of a particle's stencil
// are 12 consecutive floats along z, so one masked 512-bit register holds them, and the
// 27-node loop becomes 9 iterations over (a, b), unrolled. Per-node factors (w_c, d_c,
// gw_c) are laid out as (c0 x4, c1 x4, c2 x4, 0 x4). G2P sums stay 512 bits wide across
// all (a, b) and are folded from 3 groups of 4 lanes once per particle.
#pragma once

#include "mpm/target.hpp"

#if !MPM_TARGET_HAS_AVX512
#error "simd_node4x3_avx512.hpp needs AVX-512: register the including variant as avx512"
#endif

#include "mpm/layouts/blocked.hpp"
#include "mpm/simd/simd_f8.hpp"

namespace mpm {
MPM_TARGET_BEGIN

struct Avx512ArenaKernel {
  static constexpr __mmask16 kThreeNodes = 0x0FFF;
  static constexpr int kRowFloats = kArena[2] * 4;                // between (a, b) and (a, b + 1)
  static constexpr int kPlaneFloats = kArena[1] * kArena[2] * 4;  // between (a, b) and (a + 1, b)

  // (f0, f0, f0, f0, f1 x4, f2 x4, 0 x4)
  [[gnu::always_inline]] static __m512 per_node(float f0, float f1, float f2) {
    return _mm512_setr_ps(f0, f0, f0, f0, f1, f1, f1, f1, f2, f2, f2, f2, 0, 0, 0, 0);
  }
  [[gnu::always_inline]] static __m512 wide(__m128 v) { return _mm512_broadcast_f32x4(v); }
  [[gnu::always_inline]] static __m128 fold(__m512 v) {
    return _mm_add_ps(_mm_add_ps(_mm512_castps512_ps128(v), _mm512_extractf32x4_ps(v, 1)), _mm512_extractf32x4_ps(v, 2));
  }

  template <Scheme S, class Factors>
  static void p2g(const Factors& f, float* base) {
    const __m128 A0 = f.A(0), A1 = f.A(1);
    const __m512 A2 = wide(f.A(2));
    const __m128 mv4 = f.mv();
    const __m512 Wc = per_node(f.w(2, 0), f.w(2, 1), f.w(2, 2));
    const __m512 Dz = per_node(f.d(2, 0), f.d(2, 1), f.d(2, 2));
    [[maybe_unused]] __m128 S0, S1;
    [[maybe_unused]] __m512 S2, Gz;
    if constexpr (uses_grad_n(S)) {
      S0 = f.Sf(0);
      S1 = f.Sf(1);
      S2 = wide(f.Sf(2));
      Gz = per_node(f.gw(2, 0), f.gw(2, 1), f.gw(2, 2));
    }
    repeat_n<3, true>([&](auto a) MPM_INLINE_LAMBDA {
      const __m128 ta = _mm_fmadd_ps(A0, _mm_set1_ps(f.d(0, a)), mv4);
      repeat_n<3, true>([&](auto b) MPM_INLINE_LAMBDA {
        float* row = base + a * kPlaneFloats + b * kRowFloats;
        const float wab = f.w(0, a) * f.w(1, b);
        const __m512 tab3 = wide(_mm_fmadd_ps(A1, _mm_set1_ps(f.d(1, b)), ta));
        const __m512 val = _mm512_fmadd_ps(A2, Dz, tab3);
        __m512 acc = _mm512_fmadd_ps(_mm512_mul_ps(_mm512_set1_ps(wab), Wc), val, _mm512_maskz_loadu_ps(kThreeNodes, row));
        if constexpr (uses_grad_n(S)) {
          const __m512 fab = wide(_mm_fmadd_ps(S0, _mm_set1_ps(f.gw(0, a) * f.w(1, b)),
                                               _mm_mul_ps(S1, _mm_set1_ps(f.w(0, a) * f.gw(1, b)))));
          acc = _mm512_fmadd_ps(fab, Wc, acc);
          acc = _mm512_fmadd_ps(_mm512_mul_ps(S2, _mm512_set1_ps(wab)), Gz, acc);
        }
        _mm512_mask_storeu_ps(row, kThreeNodes, acc);
      });
    });
  }

  template <Scheme S, class Factors>
  static G2PSums g2p(const Factors& f, const float* base) {
    const __m512 Wc = per_node(f.w(2, 0), f.w(2, 1), f.w(2, 2));
    const __m512 WDz = per_node(f.w(2, 0) * f.d(2, 0), f.w(2, 1) * f.d(2, 1), f.w(2, 2) * f.d(2, 2));
    [[maybe_unused]] __m512 Gz;
    if constexpr (uses_grad_n(S)) Gz = per_node(f.gw(2, 0), f.gw(2, 1), f.gw(2, 2));
    __m512 v3 = _mm512_setzero_ps(), B0 = v3, B1 = v3, B2 = v3;
    [[maybe_unused]] __m512 G0 = v3, G1 = v3, G2 = v3;
    repeat_n<3, true>([&](auto a) MPM_INLINE_LAMBDA {
      repeat_n<3, true>([&](auto b) MPM_INLINE_LAMBDA {
        const __m512 vi = _mm512_maskz_loadu_ps(kThreeNodes, base + a * kPlaneFloats + b * kRowFloats);
        const float wab = f.w(0, a) * f.w(1, b);
        const __m512 u = _mm512_mul_ps(vi, Wc);  // w_c v_i, per node
        v3 = _mm512_fmadd_ps(_mm512_set1_ps(wab), u, v3);
        B0 = _mm512_fmadd_ps(_mm512_set1_ps(wab * f.d(0, a)), u, B0);
        B1 = _mm512_fmadd_ps(_mm512_set1_ps(wab * f.d(1, b)), u, B1);
        B2 = _mm512_fmadd_ps(_mm512_set1_ps(wab), _mm512_mul_ps(vi, WDz), B2);
        if constexpr (uses_grad_n(S)) {
          G0 = _mm512_fmadd_ps(_mm512_set1_ps(f.gw(0, a) * f.w(1, b)), u, G0);
          G1 = _mm512_fmadd_ps(_mm512_set1_ps(f.w(0, a) * f.gw(1, b)), u, G1);
          G2 = _mm512_fmadd_ps(_mm512_set1_ps(wab), _mm512_mul_ps(vi, Gz), G2);
        }
      });
    });
    G2PSums r;
    r.v = fold(v3);
    r.B[0] = fold(B0);
    r.B[1] = fold(B1);
    r.B[2] = fold(B2);
    r.G[0] = fold(G0);
    r.G[1] = fold(G1);
    r.G[2] = fold(G2);
    return r;
  }
};

MPM_TARGET_END
}  // namespace mpm
