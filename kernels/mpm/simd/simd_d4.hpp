// D4: four doubles in an __m256d with the arithmetic operators, so that the generic physics
// of kernels/mpm (BSpline::eval, linear_kirchhoff, p2g_terms, g2p_finish) runs on four
// particles at once in double, vectorized across particles, without being restated: the
// double twin of F8 (simd_f8.hpp). The double blocked variants use it for everything per
// particle (stencil, stress, affine factors, the F update) and keep the node-as-register
// loops of simd_node4.hpp, with a node of 4 doubles as one __m256d (simd_node4d.hpp).
#pragma once

#include "mpm/target.hpp"

#if !MPM_TARGET_HAS_AVX2
#error "simd_d4.hpp needs AVX2 and FMA: register the including variant as avx2 or avx512"
#endif

#include "mpm/particles.hpp"
#include "mpm/simd/simd_node4d.hpp"

namespace mpm {
MPM_TARGET_BEGIN

struct D4 {
  __m256d v;
  D4() = default;
  D4(__m256d x) : v(x) {}
  explicit D4(double x) : v(_mm256_set1_pd(x)) {}
  explicit D4(int x) : v(_mm256_set1_pd(double(x))) {}
  explicit D4(float x) : v(_mm256_set1_pd(double(x))) {}
};
[[gnu::always_inline]] inline D4 operator+(D4 a, D4 b) { return _mm256_add_pd(a.v, b.v); }
[[gnu::always_inline]] inline D4 operator-(D4 a, D4 b) { return _mm256_sub_pd(a.v, b.v); }
[[gnu::always_inline]] inline D4 operator*(D4 a, D4 b) { return _mm256_mul_pd(a.v, b.v); }
[[gnu::always_inline]] inline D4 operator/(D4 a, D4 b) { return _mm256_div_pd(a.v, b.v); }
[[gnu::always_inline]] inline D4 operator-(D4 a) { return _mm256_xor_pd(a.v, _mm256_set1_pd(-0.0)); }

// The index vector of a D4: four int32 in an __m128i.
struct I4 {
  __m128i v;
};
[[gnu::always_inline]] inline D4 floor_of(D4 x) { return _mm256_floor_pd(x.v); }
[[gnu::always_inline]] inline I4 to_int(D4 x) { return I4{_mm256_cvttpd_epi32(x.v)}; }

[[gnu::always_inline]] inline D4 rounded(D4 x) { return __builtin_assoc_barrier(x.v); }  // math.hpp says why

// Lanes m..3 of a partial batch are loaded as zeros and never stored (64-bit lane masks).
[[gnu::always_inline]] inline __m256i lane_mask4(int m) {
  return _mm256_cmpgt_epi64(_mm256_set1_epi64x(m), _mm256_setr_epi64x(0, 1, 2, 3));
}
[[gnu::always_inline]] inline D4 load4(const double* p, __m256i mask) { return _mm256_maskload_pd(p, mask); }
// A full batch takes a plain store (store8 in simd_f8.hpp says why).
[[gnu::always_inline]] inline void store4(double* p, __m256i mask, D4 x) {
  if (_mm256_movemask_pd(_mm256_castsi256_pd(mask)) == 0xf)
    _mm256_storeu_pd(p, x.v);
  else
    _mm256_maskstore_pd(p, mask, x.v);
}

// The 4 x 4 transpose: out[j][i] = in[i][j]. It turns four values of one quantity across
// four particles into one register per particle, and back.
[[gnu::always_inline]] inline void transpose4(const __m256d in[4], __m256d out[4]) {
  const __m256d t0 = _mm256_unpacklo_pd(in[0], in[1]), t1 = _mm256_unpackhi_pd(in[0], in[1]);
  const __m256d t2 = _mm256_unpacklo_pd(in[2], in[3]), t3 = _mm256_unpackhi_pd(in[2], in[3]);
  out[0] = _mm256_permute2f128_pd(t0, t2, 0x20);
  out[1] = _mm256_permute2f128_pd(t1, t3, 0x20);
  out[2] = _mm256_permute2f128_pd(t0, t2, 0x31);
  out[3] = _mm256_permute2f128_pd(t1, t3, 0x31);
}

// Particles i .. i+3 (the first m of them) as one ParticleState<D4>.
template <bool Plastic = false, bool WithF = true>
inline ParticleState<D4> load_particles4(const Particles<double>& ps, std::size_t i, __m256i mask) {
  return load_state<D4, Plastic, WithF>(ps, [&](const double* f) { return load4(f + i, mask); });
}

// Writes back what G2P changes: x, v, C, F.
template <bool Plastic = false>
inline void store_particles4(Particles<double>& ps, std::size_t i, __m256i mask, const ParticleState<D4>& p) {
  store_state<Plastic>(ps, p, [&](double* f, D4 v) { store4(f + i, mask, v); });
}

// The per-particle factors of four particles, laid out for the node loops: scalars as
// [..][lane] (broadcast from memory), matrix columns as one __m256d per lane.
struct Batch4 {
  alignas(16) int base[3][4];
  alignas(32) double w[3][3][4], d[3][3][4], gw[3][3][4];
  alignas(32) double A[4][3][4];   // per lane, per column c: (A(0,c), A(1,c), A(2,c), 0)
  alignas(32) double Sf[4][3][4];  // APIC only
  alignas(32) double mv[4][4];     // per lane: (m vx, m vy, m vz, m)

  template <Scheme S, class K>
  void fill(const ParticleState<D4>& p, const K& k) {
    const Stencil<D4, 2> s = stencil_at<2>(p.x, k.inv_dx);  // rounds X before the floor (math.hpp)
    for (int ax = 0; ax < 3; ++ax) {
      _mm_store_si128(reinterpret_cast<__m128i*>(base[ax]), s.base[ax].v);
      for (int a = 0; a < 3; ++a) {
        _mm256_store_pd(w[ax][a], s.w[ax][a].v);
        _mm256_store_pd(d[ax][a], ((D4(a) - s.fx[ax]) * k.dx).v);
        _mm256_store_pd(gw[ax][a], (s.dw[ax][a] * k.inv_dx).v);
      }
    }
  }

  // The P2G factors (p2g_terms), transposed to one column register per lane.
  template <Scheme S, class K>
  void fill_p2g(const ParticleState<D4>& p, const K& k) {
    fill_p2g<S>(p, k, p2g_terms<S>(p, k));
  }
  // The same from P2G terms computed already (a carried stress's: p2g_terms_from).
  template <Scheme S, class K>
  void fill_p2g(const ParticleState<D4>& p, const K& k, const P2GTerms<D4>& t) {
    fill<S>(p, k);
    const __m256d zero = _mm256_setzero_pd();
    __m256d out[4];
    for (int c = 0; c < 3; ++c) {
      const __m256d col[4] = {t.A(0, c).v, t.A(1, c).v, t.A(2, c).v, zero};
      transpose4(col, out);
      for (int l = 0; l < 4; ++l) _mm256_store_pd(A[l][c], out[l]);
    }
    const __m256d mvm[4] = {t.mv[0].v, t.mv[1].v, t.mv[2].v, p.mass.v};
    transpose4(mvm, out);
    for (int l = 0; l < 4; ++l) _mm256_store_pd(mv[l], out[l]);
    if constexpr (uses_grad_n(S)) {
      for (int c = 0; c < 3; ++c) {
        const __m256d col[4] = {t.Sf(0, c).v, t.Sf(1, c).v, t.Sf(2, c).v, zero};
        transpose4(col, out);
        for (int l = 0; l < 4; ++l) _mm256_store_pd(Sf[l][c], out[l]);
      }
    }
  }
};

// The node sums of four particles (one G2PSumsD per lane; lanes past a partial batch are
// zero) as the D4 values g2p_finish takes: v_r, B(r, c), G(r, c) across the four lanes.
[[gnu::always_inline]] inline void gather_sums4(const G2PSumsD lanes[4], D4 v[3], Mat3<D4>& B, Mat3<D4>& G) {
  __m256d in[4], out[4];
  for (int l = 0; l < 4; ++l) in[l] = lanes[l].v;
  transpose4(in, out);
  for (int r = 0; r < 3; ++r) v[r] = out[r];
  for (int c = 0; c < 3; ++c) {
    for (int l = 0; l < 4; ++l) in[l] = lanes[l].B[c];
    transpose4(in, out);
    for (int r = 0; r < 3; ++r) B(r, c) = out[r];
    for (int l = 0; l < 4; ++l) in[l] = lanes[l].G[c];
    transpose4(in, out);
    for (int r = 0; r < 3; ++r) G(r, c) = out[r];
  }
}

// One lane of a Batch4, with the accessors the node loops of simd_node4.hpp read.
struct BatchLane4 {
  static constexpr int W = 3;  // quadratic only
  const Batch4& b;
  int l;
  double w(int ax, int a) const { return b.w[ax][a][l]; }
  double d(int ax, int a) const { return b.d[ax][a][l]; }
  double gw(int ax, int a) const { return b.gw[ax][a][l]; }
  __m256d A(int c) const { return _mm256_load_pd(b.A[l][c]); }
  __m256d Sf(int c) const { return _mm256_load_pd(b.Sf[l][c]); }
  __m256d mv() const { return _mm256_load_pd(b.mv[l]); }
};

MPM_TARGET_END
}  // namespace mpm
