// B-spline interpolation weights (docs/design.md §2, "Weights"), quadratic and cubic.
//
// For one axis and a particle at X = x_p * inv_dx (grid units):
//   quadratic: base = floor(X - 0.5), fx = X - base in [0.5, 1.5),
//     w0 = 0.5 (1.5 - fx)^2, w1 = 0.75 - (fx - 1)^2, w2 = 0.5 (fx - 0.5)^2,
//     dw0 = fx - 1.5, dw1 = -2 (fx - 1), dw2 = fx - 0.5;
//   cubic: base = floor(X - 1), fx = X - base in [1, 2), with the cubic B-spline
//     N(d) = |d|^3/2 - d^2 + 2/3 (|d| < 1), (2 - |d|)^3 / 6 (1 <= |d| < 2), d = fx - a.
// dw is d(w)/d(fx); times inv_dx it is the world-space derivative. The node offsets are
// a = 0 .. Order, and x_i - x_p = (a - fx) dx. M_p^-1 = D_p^-1 = kMInvFactor * inv_dx^2
// (supplement 1.2: D_p = dx^2/4 I for quadratic, dx^2/3 I for cubic).
#pragma once

#include "mpm/target.hpp"

#include "mpm/math.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <int Order>
struct BSpline;

template <>
struct BSpline<2> {
  static constexpr int width = 3;
  static constexpr double kMInvFactor = 4.0;
  static constexpr double kBaseShift = 0.5;
  template <class T>
  static void eval(T fx, T w[3], T dw[3]) {
    const T a = T(1.5) - fx, b = fx - T(1), c = fx - T(0.5);
    w[0] = T(0.5) * a * a;
    w[1] = T(0.75) - b * b;
    w[2] = T(0.5) * c * c;
    dw[0] = -a;
    dw[1] = T(-2) * b;
    dw[2] = c;
  }
};

template <>
struct BSpline<3> {
  static constexpr int width = 4;
  static constexpr double kMInvFactor = 3.0;
  static constexpr double kBaseShift = 1.0;
  template <class T>
  static void eval(T fx, T w[4], T dw[4]) {
    const T d0 = fx;          // in [1, 2)
    const T d1 = fx - T(1);   // in [0, 1)
    const T d2 = T(2) - fx;   // in (0, 1]
    const T d3 = T(3) - fx;   // in (1, 2]
    const T e0 = T(2) - d0, e3 = T(2) - d3;
    w[0] = e0 * e0 * e0 / T(6);
    w[1] = T(0.5) * d1 * d1 * d1 - d1 * d1 + T(2) / T(3);
    w[2] = T(0.5) * d2 * d2 * d2 - d2 * d2 + T(2) / T(3);
    w[3] = e3 * e3 * e3 / T(6);
    dw[0] = T(-0.5) * e0 * e0;
    dw[1] = T(1.5) * d1 * d1 - T(2) * d1;
    dw[2] = T(-1.5) * d2 * d2 + T(2) * d2;
    dw[3] = T(0.5) * e3 * e3;
  }
};

// Per-particle stencil: base node, fractional position, weights and their derivatives.
// For a SIMD type T (several particles at once), base holds the matching index vector.
template <class T, int Order = 2>
struct Stencil {
  static constexpr int W = BSpline<Order>::width;
  using Index = decltype(to_int(T{}));
  Index base[3];
  T fx[3];
  T w[3][W];
  T dw[3][W];

  // X: the particle position in grid units (x_p * inv_dx), per axis.
  void compute(const T X[3]) {
    for (int d = 0; d < 3; ++d) {
      const T b = floor_of(X[d] - T(BSpline<Order>::kBaseShift));
      base[d] = to_int(b);
      fx[d] = X[d] - b;
      BSpline<Order>::eval(fx[d], w[d], dw[d]);
    }
  }
};

MPM_TARGET_END
}  // namespace mpm
