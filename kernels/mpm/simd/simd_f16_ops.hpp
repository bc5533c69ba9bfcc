// The number_ops.hpp set for F16 (sixteen floats, simd_f16.hpp), so that the generic SVD
// (svd3.hpp) and materials (materials.hpp) run on sixteen particles at once, one per lane.
// As simd_f8_ops.hpp, with AVX-512's mask registers:
//   masks:   M16, an __mmask16 from _mm512_cmp_ps_mask (one bit per lane)
//   select:  _mm512_mask_blend_ps
//   abs:     clears the sign bit; max, min: _mm512_max_ps, _mm512_min_ps (the same NaN and
//            signed-zero rules as the AVX2 instructions: the second operand when unordered
//            or both zero, as std::fmax / fmin give for the test's values)
//   sqrt:    _mm512_sqrt_ps (correctly rounded, as std::sqrt)
//   rsqrt:   _mm512_rsqrt14_ps (14 bits) plus one Newton step y (1.5 - 0.5 x y^2): about
//            full float precision. x must be >= FLT_MIN (number_ops.hpp's contract).
//   log, exp, cbrt: SLEEF's AVX-512 functions of 1-ulp accuracy, as for F8.
//   any_lane: the mask register is not zero.
#pragma once

#include "mpm/target.hpp"

#include <cmath>
#include <limits>

#include "mpm/number_ops.hpp"
#include "mpm/particles.hpp"
#include "mpm/simd/simd_f16.hpp"
#include "mpm/simd/vector_math.hpp"

namespace mpm {
MPM_TARGET_BEGIN

struct M16 {
  __mmask16 v;
};
[[gnu::always_inline]] inline M16 operator<(F16 a, F16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_LT_OQ)}; }
[[gnu::always_inline]] inline M16 operator<=(F16 a, F16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_LE_OQ)}; }
[[gnu::always_inline]] inline M16 operator>(F16 a, F16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_GT_OQ)}; }
[[gnu::always_inline]] inline M16 operator>=(F16 a, F16 b) { return {_mm512_cmp_ps_mask(a.v, b.v, _CMP_GE_OQ)}; }

// m ? a : b per lane.
[[gnu::always_inline]] inline F16 select(M16 m, F16 a, F16 b) { return _mm512_mask_blend_ps(m.v, b.v, a.v); }

[[gnu::always_inline]] inline F16 abs_of(F16 x) {
  return _mm512_castsi512_ps(_mm512_and_si512(_mm512_castps_si512(x.v), _mm512_set1_epi32(0x7fffffff)));
}
[[gnu::always_inline]] inline F16 max_of(F16 a, F16 b) { return _mm512_max_ps(a.v, b.v); }
[[gnu::always_inline]] inline F16 min_of(F16 a, F16 b) { return _mm512_min_ps(a.v, b.v); }
[[gnu::always_inline]] inline F16 sqrt_of(F16 x) { return _mm512_sqrt_ps(x.v); }
[[gnu::always_inline]] inline F16 rsqrt_of(F16 x) {
  const __m512 y = _mm512_rsqrt14_ps(x.v);
  const __m512 hx_y2 = _mm512_mul_ps(_mm512_mul_ps(_mm512_set1_ps(0.5f), x.v), _mm512_mul_ps(y, y));
  return _mm512_mul_ps(y, _mm512_sub_ps(_mm512_set1_ps(1.5f), hx_y2));
}
[[gnu::always_inline]] inline F16 min_normal(F16) { return F16(std::numeric_limits<float>::min()); }
[[gnu::always_inline]] inline F16 epsilon_of(F16) { return F16(std::numeric_limits<float>::epsilon()); }
[[gnu::always_inline]] inline bool any_lane(M16 m) { return m.v != 0; }

inline F16 log_of(F16 x) { return Sleef_logf16_u10avx512f(x.v); }
inline F16 exp_of(F16 x) { return Sleef_expf16_u10avx512f(x.v); }
inline F16 cbrt_of(F16 x) { return Sleef_cbrtf16_u10avx512f(x.v); }

MPM_TARGET_END
}  // namespace mpm
