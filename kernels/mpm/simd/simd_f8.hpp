// F8: eight floats in an __m256 with the arithmetic operators, so that the generic physics
// of kernels/mpm (BSpline::eval, linear_kirchhoff, p2g_terms, g2p_finish) runs on eight
// particles at once, vectorized across particles, without being restated. The blocked
// variants use it for everything per particle (stencil, stress, affine factors, the F
// update) and keep the paper's node-as-register loops for the 27 nodes.
#pragma once

#include "mpm/target.hpp"

#if !MPM_TARGET_HAS_AVX2
#error "simd_f8.hpp needs AVX2 and FMA: register the including variant as avx2 or avx512"
#endif

#include "mpm/simd/simd_node4.hpp"

namespace mpm {
MPM_TARGET_BEGIN

struct F8 {
  __m256 v;
  F8() = default;
  F8(__m256 x) : v(x) {}
  explicit F8(double x) : v(_mm256_set1_ps(float(x))) {}
  explicit F8(int x) : v(_mm256_set1_ps(float(x))) {}
  explicit F8(float x) : v(_mm256_set1_ps(x)) {}
};
[[gnu::always_inline]] inline F8 operator+(F8 a, F8 b) { return _mm256_add_ps(a.v, b.v); }
[[gnu::always_inline]] inline F8 operator-(F8 a, F8 b) { return _mm256_sub_ps(a.v, b.v); }
[[gnu::always_inline]] inline F8 operator*(F8 a, F8 b) { return _mm256_mul_ps(a.v, b.v); }
[[gnu::always_inline]] inline F8 operator/(F8 a, F8 b) { return _mm256_div_ps(a.v, b.v); }
[[gnu::always_inline]] inline F8 operator-(F8 a) { return _mm256_xor_ps(a.v, _mm256_set1_ps(-0.0f)); }

struct I8 {
  __m256i v;
};
[[gnu::always_inline]] inline F8 floor_of(F8 x) { return _mm256_floor_ps(x.v); }
[[gnu::always_inline]] inline F8 rounded(F8 x) { return __builtin_assoc_barrier(x.v); }  // math.hpp says why
[[gnu::always_inline]] inline I8 to_int(F8 x) { return I8{_mm256_cvttps_epi32(x.v)}; }

// Lanes m..7 of a partial batch are loaded as zeros and never stored.
[[gnu::always_inline]] inline __m256i lane_mask(int m) {
  return _mm256_cmpgt_epi32(_mm256_set1_epi32(m), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
}
[[gnu::always_inline]] inline F8 load8(const float* p, __m256i mask) { return _mm256_maskload_ps(p, mask); }
// A full batch takes a plain store: AVX2's masked store is microcoded on AMD Zen, about 11
// cycles for 256 bits against 7 for a plain one in a store-bound loop on the Zen 3
// (results/STORES.md), and a batch is full but for the last of a block. The test of the mask
// is one movemask and a branch that is almost always taken.
[[gnu::always_inline]] inline void store8(float* p, __m256i mask, F8 x) {
  if (_mm256_movemask_ps(_mm256_castsi256_ps(mask)) == 0xff)
    _mm256_storeu_ps(p, x.v);
  else
    _mm256_maskstore_ps(p, mask, x.v);
}

// Particles i .. i+7 (the first m of them) as one ParticleState<F8>.
template <bool Plastic = false, bool WithF = true>
inline ParticleState<F8> load_particles8(const Particles<float>& ps, std::size_t i, __m256i mask) {
  return load_state<F8, Plastic, WithF>(ps, [&](const float* f) { return load8(f + i, mask); });
}

// Writes back what G2P changes: x, v, C, F.
template <bool Plastic = false>
inline void store_particles8(Particles<float>& ps, std::size_t i, __m256i mask, const ParticleState<F8>& p) {
  store_state<Plastic>(ps, p, [&](float* f, F8 v) { store8(f + i, mask, v); });
}

// The per-particle factors of eight particles, laid out for the node loops: scalars as
// [..][lane] (broadcast from memory), matrix columns as one __m128 per lane.
struct Batch8 {
  alignas(32) int base[3][8];
  alignas(32) float w[3][3][8], d[3][3][8], gw[3][3][8];
  alignas(16) float A[8][3][4];   // per lane, per column c: (A(0,c), A(1,c), A(2,c), 0)
  alignas(16) float Sf[8][3][4];  // APIC only
  alignas(16) float mv[8][4];     // per lane: (m vx, m vy, m vz, m)

  template <Scheme S, class K>
  void fill(const ParticleState<F8>& p, const K& k) {
    const Stencil<F8, 2> s = stencil_at<2>(p.x, k.inv_dx);
    for (int ax = 0; ax < 3; ++ax) {
      _mm256_store_si256(reinterpret_cast<__m256i*>(base[ax]), s.base[ax].v);
      for (int a = 0; a < 3; ++a) {
        _mm256_store_ps(w[ax][a], s.w[ax][a].v);
        _mm256_store_ps(d[ax][a], ((F8(a) - s.fx[ax]) * k.dx).v);
        _mm256_store_ps(gw[ax][a], (s.dw[ax][a] * k.inv_dx).v);
      }
    }
  }

  // The P2G factors (p2g_terms), transposed to one column register per lane.
  template <Scheme S, class K>
  void fill_p2g(const ParticleState<F8>& p, const K& k) {
    fill_p2g<S>(p, k, p2g_terms<S>(p, k));
  }
  // The same from P2G terms computed already (a carried stress's: p2g_terms_from).
  template <Scheme S, class K>
  void fill_p2g(const ParticleState<F8>& p, const K& k, const P2GTerms<F8>& t) {
    fill<S>(p, k);
    fill_lanes<S>(t, p.mass);
  }

  // The per-lane registers (A, Sf, mv) of the P2G factors t of the batch.
  template <Scheme S>
  void fill_lanes(const P2GTerms<F8>& t, F8 mass) {
    alignas(32) float tmp[13][8];
    for (int e = 0; e < 9; ++e) _mm256_store_ps(tmp[e], t.A(e / 3, e % 3).v);
    for (int r = 0; r < 3; ++r) _mm256_store_ps(tmp[9 + r], t.mv[r].v);
    _mm256_store_ps(tmp[12], mass.v);
    for (int l = 0; l < 8; ++l) {
      for (int c = 0; c < 3; ++c) {
        A[l][c][0] = tmp[c][l];
        A[l][c][1] = tmp[3 + c][l];
        A[l][c][2] = tmp[6 + c][l];
        A[l][c][3] = 0.0f;
      }
      mv[l][0] = tmp[9][l];
      mv[l][1] = tmp[10][l];
      mv[l][2] = tmp[11][l];
      mv[l][3] = tmp[12][l];
    }
    if constexpr (uses_grad_n(S)) {
      for (int e = 0; e < 9; ++e) _mm256_store_ps(tmp[e], t.Sf(e / 3, e % 3).v);
      for (int l = 0; l < 8; ++l)
        for (int c = 0; c < 3; ++c) {
          Sf[l][c][0] = tmp[c][l];
          Sf[l][c][1] = tmp[3 + c][l];
          Sf[l][c][2] = tmp[6 + c][l];
          Sf[l][c][3] = 0.0f;
        }
    }
  }
};

// One lane of a Batch8, with the accessors the node loops of simd_node4.hpp read.
struct BatchLane {
  static constexpr int W = 3;  // quadratic only
  const Batch8& b;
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
