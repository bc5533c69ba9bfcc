// Run-batched node loops (avx2-mls): the 27 nodes of a RUN, up to eight particles of one F8
// batch (Batch8, simd_f8.hpp) that share their base node, in SoA form: one lane per
// particle, and every node address the same for all lanes. The physics is that of
// simd_node4.hpp's loops (and of transfer_kernels.hpp's references), MLS only; only the
// order of the sums differs (lanes are added in a tree, not one particle after the other).
//
// For node (a, b, c) of the run, per lane l, d = ((a, b, c) - fx_l) dx, N = w_a w_b w_c:
//   P2G:  t_a = mv + A_0 d_a, t_ab = t_a + A_1 d_b (hoisted, per lane);
//         node += sum_l N (t_ab + A_2 d_c, m)        (x, y, z momentum and mass)
//         The four SoA vectors (x, y, z, m over the lanes) are reduced to one __m128 by
//         two levels of vhaddps; nodes c = 0 and 1 are adjacent in the arena, so their two
//         halves are combined into one __m256 and added to the arena with ONE 256-bit
//         load-add-store (node c = 2: one 128-bit). One read-modify-write per node and run,
//         instead of one per node and particle.
//   G2P:  the lanes read the same nodes: v_i's components are broadcast from the arena to
//         all lanes (vbroadcastss), and the hoisted sums of simd_node4.hpp are kept per
//         lane: u_ab = sum_c w_c v_i, y_ab = sum_c w_c d_c v_i, s_ab = w_a w_b u_ab,
//         v = sum s_ab, B_0 = sum_a d_a sum_b s_ab, B_1 = sum d_b s_ab, B_2 = sum w_a w_b y_ab.
//         The sums come out as F8, as g2p_finish takes them: no cross-lane work at all.
//
// Lanes outside the run: P2G zeroes their weights w_a (sel), so they add nothing; G2P
// computes garbage in them, which the caller does not use (it blends by lane).
#pragma once

#include "mpm/target.hpp"

#include "mpm/simd/simd_f8.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// Lane sums of four SoA vectors: [sum_0..3 x, y, z, m | sum_4..7 x, y, z, m].
[[gnu::always_inline]] inline __m256 lane_sums4(__m256 x, __m256 y, __m256 z, __m256 m) {
  return _mm256_hadd_ps(_mm256_hadd_ps(x, y), _mm256_hadd_ps(z, m));
}

// P2G of a run into the arena at the run's base node. t, mass: the batch's factors in F8;
// sel: all-ones in the lanes of the run, zero elsewhere.
template <int NY, int NZ>
[[gnu::always_inline]] inline void p2g_run8(const Batch8& bt, const P2GTerms<F8>& t, F8 mass, __m256 sel, float* base) {
  const ArenaNodes<NY, NZ> nodes{base};
  __m256 Wz[3], Dz[3];
  for (int c = 0; c < 3; ++c) {
    Wz[c] = _mm256_load_ps(bt.w[2][c]);
    Dz[c] = _mm256_load_ps(bt.d[2][c]);
  }
  repeat_n<3, true>([&](auto a) MPM_INLINE_LAMBDA {
    const __m256 wa = _mm256_and_ps(_mm256_load_ps(bt.w[0][a]), sel);
    const __m256 da = _mm256_load_ps(bt.d[0][a]);
    __m256 ta[3];
    for (int r = 0; r < 3; ++r) ta[r] = _mm256_fmadd_ps(t.A(r, 0).v, da, t.mv[r].v);
    repeat_n<3, true>([&](auto b) MPM_INLINE_LAMBDA {
      const __m256 db = _mm256_load_ps(bt.d[1][b]);
      const __m256 wab = _mm256_mul_ps(wa, _mm256_load_ps(bt.w[1][b]));
      __m256 tab[3];
      for (int r = 0; r < 3; ++r) tab[r] = _mm256_fmadd_ps(t.A(r, 1).v, db, ta[r]);
      __m256 P[3];  // per node c: the lane sums, halves not yet added
      for (int c = 0; c < 3; ++c) {
        const __m256 N = _mm256_mul_ps(wab, Wz[c]);
        __m256 q[3];
        for (int r = 0; r < 3; ++r) q[r] = _mm256_mul_ps(N, _mm256_fmadd_ps(t.A(r, 2).v, Dz[c], tab[r]));
        P[c] = lane_sums4(q[0], q[1], q[2], _mm256_mul_ps(N, mass.v));
      }
      // Nodes c = 0, 1: [P0 lo + P0 hi | P1 lo + P1 hi], one 256-bit read-modify-write.
      float* n01 = nodes.at(a, b, Idx<0>{});
      const __m256 s01 = _mm256_add_ps(_mm256_blend_ps(P[0], P[1], 0xF0), _mm256_permute2f128_ps(P[0], P[1], 0x21));
      _mm256_storeu_ps(n01, _mm256_add_ps(_mm256_loadu_ps(n01), s01));
      float* n2 = nodes.at(a, b, Idx<2>{});
      const __m128 s2 = _mm_add_ps(_mm256_castps256_ps128(P[2]), _mm256_extractf128_ps(P[2], 1));
      _mm_store_ps(n2, _mm_add_ps(_mm_load_ps(n2), s2));
    });
  });
}

// G2P of a run from the arena at the run's base node: v and B per lane (valid in the lanes
// of the run). One pass per velocity component r, so that the live sums (u, y, s_a, v_r,
// B_r0, B_r1, B_r2) and the per-c weights fit the 16 ymm registers: with the three
// components interleaved (in one pass, or in three unrolled ones that gcc then scheduled
// together) it spilled about half of them.
template <int NY, int NZ>
[[gnu::always_inline]] inline void g2p_run8(const Batch8& bt, const float* base, F8 v[3], Mat3<F8>& B) {
  const ArenaNodes<NY, NZ> nodes{const_cast<float*>(base)};
  __m256 Wz[3], WDz[3];
  for (int c = 0; c < 3; ++c) {
    Wz[c] = _mm256_load_ps(bt.w[2][c]);
    WDz[c] = _mm256_mul_ps(Wz[c], _mm256_load_ps(bt.d[2][c]));
  }
  alignas(32) float wab[3][3][8];
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) _mm256_store_ps(wab[a][b], _mm256_mul_ps(_mm256_load_ps(bt.w[0][a]), _mm256_load_ps(bt.w[1][b])));
  repeat_n<3, false>([&](int r) MPM_INLINE_LAMBDA {  // a real loop: unrolled, gcc interleaved the passes
    __m256 vs = _mm256_setzero_ps(), B0 = vs, B1 = vs, B2 = vs;
    repeat_n<3, true>([&](auto a) MPM_INLINE_LAMBDA {
      __m256 sa = _mm256_setzero_ps();
      repeat_n<3, true>([&](auto b) MPM_INLINE_LAMBDA {
        __m256 u, y;
        repeat_n<3, true>([&](auto c) MPM_INLINE_LAMBDA {
          const __m256 vi = _mm256_broadcast_ss(nodes.at(a, b, c) + r);
          if constexpr (decltype(c)::value == 0) {
            u = _mm256_mul_ps(vi, Wz[c]);
            y = _mm256_mul_ps(vi, WDz[c]);
          } else {
            u = _mm256_fmadd_ps(vi, Wz[c], u);
            y = _mm256_fmadd_ps(vi, WDz[c], y);
          }
        });
        const __m256 w = _mm256_load_ps(wab[a][b]);
        const __m256 s = _mm256_mul_ps(w, u);
        sa = _mm256_add_ps(sa, s);
        B1 = _mm256_fmadd_ps(s, _mm256_load_ps(bt.d[1][b]), B1);
        B2 = _mm256_fmadd_ps(w, y, B2);
      });
      vs = _mm256_add_ps(vs, sa);
      B0 = _mm256_fmadd_ps(sa, _mm256_load_ps(bt.d[0][a]), B0);
    });
    v[r] = vs;
    B(r, 0) = B0;
    B(r, 1) = B1;
    B(r, 2) = B2;
  });
}

// The lanes of a batch whose base node equals lane l's, as bits (lane i: bit i).
[[gnu::always_inline]] inline unsigned same_base(const Batch8& bt, int l) {
  __m256i eq = _mm256_set1_epi32(-1);
  for (int ax = 0; ax < 3; ++ax)
    eq = _mm256_and_si256(eq, _mm256_cmpeq_epi32(_mm256_load_si256(reinterpret_cast<const __m256i*>(bt.base[ax])),
                                                 _mm256_set1_epi32(bt.base[ax][l])));
  return unsigned(_mm256_movemask_ps(_mm256_castsi256_ps(eq)));
}

// Lane bits as a mask: all-ones in lane i where bit i is set.
[[gnu::always_inline]] inline __m256 lane_select(unsigned bits) {
  const __m256i bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
  return _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(int(bits)), bit), bit));
}

MPM_TARGET_END
}  // namespace mpm
