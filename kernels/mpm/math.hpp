// Small fixed-size vectors and matrices for the scalar kernels. Element access is F(r, c),
// the same spelling as Eigen's, so that the physics in elasticity.hpp works for both.
// T may be float, double or a counting type (a type with + - * / and floor, to_int).
#pragma once

#include <cmath>
#include <limits>

#include "mpm/target.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <class T>
struct Vec3 {
  T v[3];
  T& operator()(int i) { return v[i]; }
  const T& operator()(int i) const { return v[i]; }
};

template <class T>
struct Mat3 {
  T m[3][3];
  T& operator()(int r, int c) { return m[r][c]; }
  const T& operator()(int r, int c) const { return m[r][c]; }
  static Mat3 zero() {
    Mat3 a;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) a.m[r][c] = T(0);
    return a;
  }
  static Mat3 identity() {
    Mat3 a = zero();
    for (int i = 0; i < 3; ++i) a.m[i][i] = T(1);
    return a;
  }
};

// C = A * B for any two matrix types with (r, c) access.
template <class M>
M matmul(const M& A, const M& B) {
  M C;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) C(r, c) = A(r, 0) * B(0, c) + A(r, 1) * B(1, c) + A(r, 2) * B(2, c);
  return C;
}

// floor and the conversion of a floored value to an index, overloadable for counting types.
inline float floor_of(float x) { return std::floor(x); }
inline double floor_of(double x) { return std::floor(x); }
inline int to_int(float x) { return static_cast<int>(x); }
inline int to_int(double x) { return static_cast<int>(x); }
// x, rounded to its type and opaque to contraction: gcc fuses x * inv_dx - 0.5 into one FMA
// (even through intrinsics) wherever the ISA has one, which keeps the product unrounded.
// The stencil's base node must be the same in every variant and in the blocked sort
// (compiled without FMA): a base one node lower than the sort's put a particle's stencil
// outside its block's arena (a stack write before the arena). So the position in grid
// units passes through rounded() before its floor (stencil_at), everywhere.
inline float rounded(float x) { return __builtin_assoc_barrier(x); }
inline double rounded(double x) { return __builtin_assoc_barrier(x); }

// The smallest positive normal number of x's type (FLT_MIN, DBL_MIN): below it a value has
// lost precision and its reciprocal overflows (grid_update.hpp, normalize_node).
inline float min_normal(float) { return std::numeric_limits<float>::min(); }
inline double min_normal(double) { return std::numeric_limits<double>::min(); }

MPM_TARGET_END
}  // namespace mpm
