// The operations beyond + - * / that the generic material code (svd3.hpp, materials.hpp)
// needs from its number type T, as overloads for float and double in the pattern of
// math.hpp (floor_of, to_int, min_normal). Another number type joins by providing the same
// set next to its definition: F8 (eight floats, AVX2) in simd_f8_ops.hpp; a counting type
// such as flop_count.cpp's Counted needs one line each.
//
// The set, and nothing else, is what svd3.hpp and materials.hpp use:
//   T(x)                  construction from a double or int constant
//   a < b, a <= b,        comparisons, giving a mask: bool for a scalar, a lane mask for a
//   a > b, a >= b         SIMD type. Masks are only passed to select and any_lane (no &&, ||, !), so the
//                         generic code has no branches on values and vectorizes as written
//   select(m, a, b)       m ? a : b, per lane
//   abs_of, max_of, min_of
//   sqrt_of(x)            x >= 0
//   rsqrt_of(x)           1 / sqrt(x); callers pass x >= min_normal (a SIMD rsqrt with its
//                         Newton step turns 0 into NaN, not inf)
//   log_of, exp_of, cbrt_of
//   sin_of                (the compact kernel's weights, compact_kernel.hpp)
//   min_normal(x)         (math.hpp) the smallest positive normal number of x's type
//   epsilon_of(x)         the machine epsilon of x's precision, as an x (FLT_EPSILON for
//                         float lanes, DBL_EPSILON for double ones)
//   any_lane(m)           whether any lane of mask m is set: the one test on values that
//                         may branch (a batch takes a rare path only when a lane needs it)
// The names carry `_of`, like floor_of, so that they never hide or collide with std::abs,
// ::sqrt and friends in code of namespace mpm that includes this header.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "mpm/math.hpp"
#include "mpm/target.hpp"

namespace mpm {
MPM_TARGET_BEGIN

inline bool any_lane(bool m) { return m; }
inline float epsilon_of(float) { return std::numeric_limits<float>::epsilon(); }
inline double epsilon_of(double) { return std::numeric_limits<double>::epsilon(); }

inline float select(bool m, float a, float b) { return m ? a : b; }
inline double select(bool m, double a, double b) { return m ? a : b; }

inline float abs_of(float x) { return std::fabs(x); }
inline double abs_of(double x) { return std::fabs(x); }
inline float max_of(float a, float b) { return std::max(a, b); }
inline double max_of(double a, double b) { return std::max(a, b); }
inline float min_of(float a, float b) { return std::min(a, b); }
inline double min_of(double a, double b) { return std::min(a, b); }

inline float sqrt_of(float x) { return std::sqrt(x); }
inline double sqrt_of(double x) { return std::sqrt(x); }
inline float rsqrt_of(float x) { return 1.0f / std::sqrt(x); }
inline double rsqrt_of(double x) { return 1.0 / std::sqrt(x); }

inline float log_of(float x) { return std::log(x); }
inline double log_of(double x) { return std::log(x); }
inline float exp_of(float x) { return std::exp(x); }
inline double exp_of(double x) { return std::exp(x); }
inline float cbrt_of(float x) { return std::cbrt(x); }  // defined for x < 0: cbrt(-8) = -2
inline double cbrt_of(double x) { return std::cbrt(x); }
inline float sin_of(float x) { return std::sin(x); }
inline double sin_of(double x) { return std::sin(x); }

MPM_TARGET_END
}  // namespace mpm
