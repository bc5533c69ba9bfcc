// F16: sixteen floats in an __m512 with the arithmetic operators, the AVX-512 counterpart of
// F8 (simd_f8.hpp), so that the generic physics of kernels/mpm (BSpline::eval, the
// materials and svd3 through simd_f16_ops.hpp, p2g_terms, g2p_finish) runs on sixteen
// particles at once, one per lane, without being restated. avx512-mls uses it for
// everything per particle and for its node loops, which are vectorized across the sixteen
// particles too (layouts/blocked16_transfer.hpp).
#pragma once

#include "mpm/target.hpp"

#if !MPM_TARGET_HAS_AVX512
#error "simd_f16.hpp needs AVX-512 F and DQ: register the including variant as avx512"
#endif

#include "mpm/simd/simd_node4.hpp"  // immintrin.h (with gcc 12.2's warning silenced), repeat_n

namespace mpm {
MPM_TARGET_BEGIN

struct F16 {
  __m512 v;
  F16() = default;
  F16(__m512 x) : v(x) {}
  explicit F16(double x) : v(_mm512_set1_ps(float(x))) {}
  explicit F16(int x) : v(_mm512_set1_ps(float(x))) {}
  explicit F16(float x) : v(_mm512_set1_ps(x)) {}
};
[[gnu::always_inline]] inline F16 operator+(F16 a, F16 b) { return _mm512_add_ps(a.v, b.v); }
[[gnu::always_inline]] inline F16 operator-(F16 a, F16 b) { return _mm512_sub_ps(a.v, b.v); }
[[gnu::always_inline]] inline F16 operator*(F16 a, F16 b) { return _mm512_mul_ps(a.v, b.v); }
[[gnu::always_inline]] inline F16 operator/(F16 a, F16 b) { return _mm512_div_ps(a.v, b.v); }
[[gnu::always_inline]] inline F16 operator-(F16 a) {
  return _mm512_castsi512_ps(_mm512_xor_si512(_mm512_castps_si512(a.v), _mm512_set1_epi32(int(0x80000000u))));
}

struct I16 {
  __m512i v;
};
// floor: round toward -inf (_MM_FROUND_TO_NEG_INF), as _mm256_floor_ps.
[[gnu::always_inline]] inline F16 floor_of(F16 x) {
  return _mm512_roundscale_ps(x.v, _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
}
[[gnu::always_inline]] inline F16 rounded(F16 x) { return __builtin_assoc_barrier(x.v); }  // math.hpp says why
[[gnu::always_inline]] inline I16 to_int(F16 x) { return I16{_mm512_cvttps_epi32(x.v)}; }

// Lanes m..15 of a partial batch are loaded as zeros and never stored.
[[gnu::always_inline]] inline __mmask16 lane_mask16(int m) { return __mmask16((1u << m) - 1u); }
[[gnu::always_inline]] inline F16 load16(const float* p, __mmask16 mask) { return _mm512_maskz_loadu_ps(mask, p); }
[[gnu::always_inline]] inline void store16(float* p, __mmask16 mask, F16 x) { _mm512_mask_storeu_ps(p, mask, x.v); }

// Particles i .. i+15 (the first m of them) as one ParticleState<F16>.
template <bool Plastic = false>
inline ParticleState<F16> load_particles16(const Particles<float>& ps, std::size_t i, __mmask16 mask) {
  return load_state<F16, Plastic>(ps, [&](const float* f) { return load16(f + i, mask); });
}

// Writes back what G2P changes: x, v, C, F (and jp for the plastic models).
template <bool Plastic = false>
inline void store_particles16(Particles<float>& ps, std::size_t i, __mmask16 mask, const ParticleState<F16>& p) {
  store_state<Plastic>(ps, p, [&](float* f, F16 v) { store16(f + i, mask, v); });
}

// The per-particle factors of sixteen particles, SoA: every entry one F16 (lane = particle).
// fill() computes the stencil (base node, weights w, node offsets d = (a - fx) dx, scaled
// derivative weights gw = dw inv_dx); fill_p2g() also the P2G terms (A, m v, m; Sf for the
// schemes with a force term). Lanes outside `valid` get w = 0 and A = Sf = mv = m = 0, so
// that whatever the physics computed from their zero state adds exactly nothing.
struct Batch16 {
  I16 base[3];
  F16 w[3][3], d[3][3], gw[3][3];
  F16 A[3][3], Sf[3][3], mv[3], m;  // A(r, c), Sf(r, c) row-major; mv = m v; m = mass

  template <Scheme S, class K>
  [[gnu::always_inline]] void fill(const ParticleState<F16>& p, const K& k, __mmask16 valid) {
    const Stencil<F16, 2> s = stencil_at<2>(p.x, k.inv_dx);
    for (int ax = 0; ax < 3; ++ax) {
      base[ax] = s.base[ax];
      for (int a = 0; a < 3; ++a) {
        w[ax][a] = F16(_mm512_maskz_mov_ps(valid, s.w[ax][a].v));
        d[ax][a] = (F16(a) - s.fx[ax]) * k.dx;
        gw[ax][a] = F16(_mm512_maskz_mov_ps(valid, (s.dw[ax][a] * k.inv_dx).v));
      }
    }
  }

  template <Scheme S, class K>
  [[gnu::always_inline]] void fill_p2g(const ParticleState<F16>& p, const K& k, __mmask16 valid) {
    fill<S>(p, k, valid);
    const P2GTerms<F16> t = p2g_terms<S>(p, k);
    for (int r = 0; r < 3; ++r) {
      mv[r] = F16(_mm512_maskz_mov_ps(valid, t.mv[r].v));
      for (int c = 0; c < 3; ++c) A[r][c] = F16(_mm512_maskz_mov_ps(valid, t.A(r, c).v));
    }
    m = F16(_mm512_maskz_mov_ps(valid, p.mass.v));
    if constexpr (uses_grad_n(S))
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) Sf[r][c] = F16(_mm512_maskz_mov_ps(valid, t.Sf(r, c).v));
  }
};

// One lane of a Batch16 as the per-particle factors of simd_node4.hpp's node loops (the
// accessors of BatchLane), for particles whose batch the vectorized node loops cannot
// take. Built from a Batch16 by transposing it once (Batch16Lanes).
struct Batch16Lanes {
  alignas(64) float w[3][3][16], d[3][3][16], gw[3][3][16];
  alignas(16) float A[16][3][4], Sf[16][3][4], mv[16][4];
  alignas(64) int base[3][16];

  template <Scheme S>
  void set(const Batch16& b, bool p2g) {
    for (int ax = 0; ax < 3; ++ax) {
      _mm512_store_si512(base[ax], b.base[ax].v);
      for (int a = 0; a < 3; ++a) {
        _mm512_store_ps(w[ax][a], b.w[ax][a].v);
        _mm512_store_ps(d[ax][a], b.d[ax][a].v);
        _mm512_store_ps(gw[ax][a], b.gw[ax][a].v);
      }
    }
    if (!p2g) return;
    alignas(64) float t[13][16];
    for (int e = 0; e < 9; ++e) _mm512_store_ps(t[e], b.A[e / 3][e % 3].v);
    for (int r = 0; r < 3; ++r) _mm512_store_ps(t[9 + r], b.mv[r].v);
    _mm512_store_ps(t[12], b.m.v);
    for (int l = 0; l < 16; ++l) {
      for (int c = 0; c < 3; ++c) {
        A[l][c][0] = t[c][l];
        A[l][c][1] = t[3 + c][l];
        A[l][c][2] = t[6 + c][l];
        A[l][c][3] = 0.0f;
      }
      for (int r = 0; r < 4; ++r) mv[l][r] = t[9 + r][l];
    }
    if constexpr (uses_grad_n(S)) {
      for (int e = 0; e < 9; ++e) _mm512_store_ps(t[e], b.Sf[e / 3][e % 3].v);
      for (int l = 0; l < 16; ++l)
        for (int c = 0; c < 3; ++c) {
          Sf[l][c][0] = t[c][l];
          Sf[l][c][1] = t[3 + c][l];
          Sf[l][c][2] = t[6 + c][l];
          Sf[l][c][3] = 0.0f;
        }
    }
  }
};

struct BatchLane16 {
  static constexpr int W = 3;  // quadratic only
  const Batch16Lanes& b;
  int l;
  float w(int ax, int a) const { return b.w[ax][a][l]; }
  float d(int ax, int a) const { return b.d[ax][a][l]; }
  float gw(int ax, int a) const { return b.gw[ax][a][l]; }
  __m128 A(int c) const { return _mm_load_ps(b.A[l][c]); }
  __m128 Sf(int c) const { return _mm_load_ps(b.Sf[l][c]); }
  __m128 mv() const { return _mm_load_ps(b.mv[l]); }
};

MPM_TARGET_END
}  // namespace mpm
