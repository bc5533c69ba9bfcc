// A grid node in double as one __m256d register (momentum or velocity x, y, z, mass): the
// register that simd_node4.hpp's generic 27-node loops (p2g_node4, g2p_node4, unpack) use
// when the factors are double. The loops themselves are not restated; with double factors
// (simd_d4.hpp's BatchLane4) and ArenaNodes<..., double> they scatter into and gather from
// a double arena with the same hoisted sums and FMAs as the float ones.
#pragma once

#include "mpm/target.hpp"

#include "mpm/simd/simd_node4.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <>
struct NodeReg<double> {
  using V = __m256d;
  [[gnu::always_inline]] static V zero() { return _mm256_setzero_pd(); }
  [[gnu::always_inline]] static V set1(double x) { return _mm256_set1_pd(x); }
  [[gnu::always_inline]] static V load(const double* p) { return _mm256_load_pd(p); }
  [[gnu::always_inline]] static void store(double* p, V x) { _mm256_store_pd(p, x); }
  [[gnu::always_inline]] static V add(V a, V b) { return _mm256_add_pd(a, b); }
  [[gnu::always_inline]] static V mul(V a, V b) { return _mm256_mul_pd(a, b); }
  [[gnu::always_inline]] static V fmadd(V a, V b, V c) { return _mm256_fmadd_pd(a, b, c); }
};

using G2PSumsD = G2PSumsT<double>;

MPM_TARGET_END
}  // namespace mpm
