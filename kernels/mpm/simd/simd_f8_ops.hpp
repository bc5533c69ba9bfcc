// The number_ops.hpp set for F8 (eight floats, simd_f8.hpp), so that the generic SVD
// (svd3.hpp) and materials (materials.hpp) run on eight particles at once, one per lane.
//   masks:   M8, the all-ones / all-zeros lanes of an _mm256_cmp_ps result
//   select:  _mm256_blendv_ps (picks by each lane's sign bit, which a compare sets)
//   abs:     clears the sign bit; max, min: _mm256_max_ps, _mm256_min_ps
//   sqrt:    _mm256_sqrt_ps (correctly rounded, as std::sqrt)
//   rsqrt:   _mm256_rsqrt_ps (12 bits) plus one Newton step y (1.5 - 0.5 x y^2), about 23
//            bits: within a few ulps of 1 / sqrt(x). x must be >= FLT_MIN: rsqrt(0) = inf
//            and the Newton step makes that 0 * inf = NaN (number_ops.hpp's contract).
//   log, exp, cbrt: SLEEF's vectorized functions of 1-ulp accuracy (Sleef_logf8_u10avx2 and
//            friends, Debian's libsleef, simd/vector_math.hpp), not per-lane loops over
//            std::log: their error over the models' ranges is measured by the lane tests
//            (tests/material_lanes.hpp, check_transcendental_ranges; results/MATERIALS.md, section 8).
//   sin:     SLEEF's Sleef_sinf8_u10avx2 (1 ulp), for the compact kernel's weights
//            (physics/compact_kernel.hpp), not for the materials.
//   any_lane: _mm256_movemask_ps (a lane's sign bit is its compare result).
#pragma once

#include "mpm/target.hpp"

#include <cmath>
#include <limits>

#include "mpm/number_ops.hpp"
#include "mpm/particles.hpp"  // simd_f8.hpp uses Particles<float> without including it
#include "mpm/simd/simd_f8.hpp"
#include "mpm/simd/vector_math.hpp"

namespace mpm {
MPM_TARGET_BEGIN

struct M8 {
  __m256 v;
};
[[gnu::always_inline]] inline M8 operator<(F8 a, F8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_LT_OQ)}; }
[[gnu::always_inline]] inline M8 operator<=(F8 a, F8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_LE_OQ)}; }
[[gnu::always_inline]] inline M8 operator>(F8 a, F8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_GT_OQ)}; }
[[gnu::always_inline]] inline M8 operator>=(F8 a, F8 b) { return {_mm256_cmp_ps(a.v, b.v, _CMP_GE_OQ)}; }

// m ? a : b per lane.
[[gnu::always_inline]] inline F8 select(M8 m, F8 a, F8 b) { return _mm256_blendv_ps(b.v, a.v, m.v); }

[[gnu::always_inline]] inline F8 abs_of(F8 x) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), x.v); }
[[gnu::always_inline]] inline F8 max_of(F8 a, F8 b) { return _mm256_max_ps(a.v, b.v); }
[[gnu::always_inline]] inline F8 min_of(F8 a, F8 b) { return _mm256_min_ps(a.v, b.v); }
[[gnu::always_inline]] inline F8 sqrt_of(F8 x) { return _mm256_sqrt_ps(x.v); }
[[gnu::always_inline]] inline F8 rsqrt_of(F8 x) {
  const __m256 y = _mm256_rsqrt_ps(x.v);
  const __m256 hx_y2 = _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(0.5f), x.v), _mm256_mul_ps(y, y));
  return _mm256_mul_ps(y, _mm256_sub_ps(_mm256_set1_ps(1.5f), hx_y2));
}
[[gnu::always_inline]] inline F8 min_normal(F8) { return F8(std::numeric_limits<float>::min()); }
[[gnu::always_inline]] inline F8 epsilon_of(F8) { return F8(std::numeric_limits<float>::epsilon()); }
[[gnu::always_inline]] inline bool any_lane(M8 m) { return _mm256_movemask_ps(m.v) != 0; }

inline F8 log_of(F8 x) { return Sleef_logf8_u10avx2(x.v); }
inline F8 exp_of(F8 x) { return Sleef_expf8_u10avx2(x.v); }
inline F8 cbrt_of(F8 x) { return Sleef_cbrtf8_u10avx2(x.v); }
inline F8 sin_of(F8 x) { return Sleef_sinf8_u10avx2(x.v); }  // the compact kernel's weights

MPM_TARGET_END
}  // namespace mpm
