// The number_ops.hpp set for D4 (four doubles, simd_d4.hpp), so that the generic SVD and
// materials (physics/materials) run on four particles at once in the -f64 variants; the
// double twin of simd_f8_ops.hpp, which says why each operation is done as it is.
//   rsqrt: 1 / sqrt (there is no AVX2 double rsqrt estimate; the correctly rounded division
//          keeps D4 lane-identical to the double reference code).
//   log, exp, cbrt: SLEEF's AVX2 double functions of 1-ulp accuracy (simd/vector_math.hpp).
//   any_lane: _mm256_movemask_pd.
#pragma once

#include "mpm/target.hpp"

#include <cmath>
#include <limits>

#include "mpm/number_ops.hpp"
#include "mpm/particles.hpp"
#include "mpm/simd/simd_d4.hpp"
#include "mpm/simd/vector_math.hpp"

namespace mpm {
MPM_TARGET_BEGIN

struct M4 {
  __m256d v;
};
[[gnu::always_inline]] inline M4 operator<(D4 a, D4 b) { return {_mm256_cmp_pd(a.v, b.v, _CMP_LT_OQ)}; }
[[gnu::always_inline]] inline M4 operator<=(D4 a, D4 b) { return {_mm256_cmp_pd(a.v, b.v, _CMP_LE_OQ)}; }
[[gnu::always_inline]] inline M4 operator>(D4 a, D4 b) { return {_mm256_cmp_pd(a.v, b.v, _CMP_GT_OQ)}; }
[[gnu::always_inline]] inline M4 operator>=(D4 a, D4 b) { return {_mm256_cmp_pd(a.v, b.v, _CMP_GE_OQ)}; }

[[gnu::always_inline]] inline D4 select(M4 m, D4 a, D4 b) { return _mm256_blendv_pd(b.v, a.v, m.v); }
[[gnu::always_inline]] inline D4 abs_of(D4 x) { return _mm256_andnot_pd(_mm256_set1_pd(-0.0), x.v); }
[[gnu::always_inline]] inline D4 max_of(D4 a, D4 b) { return _mm256_max_pd(a.v, b.v); }
[[gnu::always_inline]] inline D4 min_of(D4 a, D4 b) { return _mm256_min_pd(a.v, b.v); }
[[gnu::always_inline]] inline D4 sqrt_of(D4 x) { return _mm256_sqrt_pd(x.v); }
[[gnu::always_inline]] inline D4 rsqrt_of(D4 x) { return _mm256_div_pd(_mm256_set1_pd(1.0), _mm256_sqrt_pd(x.v)); }
[[gnu::always_inline]] inline D4 min_normal(D4) { return D4(std::numeric_limits<double>::min()); }
[[gnu::always_inline]] inline D4 epsilon_of(D4) { return D4(std::numeric_limits<double>::epsilon()); }
[[gnu::always_inline]] inline bool any_lane(M4 m) { return _mm256_movemask_pd(m.v) != 0; }

inline D4 log_of(D4 x) { return Sleef_logd4_u10avx2(x.v); }
inline D4 exp_of(D4 x) { return Sleef_expd4_u10avx2(x.v); }
inline D4 cbrt_of(D4 x) { return Sleef_cbrtd4_u10avx2(x.v); }

MPM_TARGET_END
}  // namespace mpm
