// B-spline weights: partition of unity, zero-sum gradients, linear reproduction and the
// D_p identity of supplement 1.2 (D_p = dx^2/4 I quadratic, dx^2/3 I cubic) that lets MLS-MPM use
// the constant M_p^-1. If any of these fails, every transfer built on them is wrong.
#include <gtest/gtest.h>

#include <random>

#include "mpm/physics/bspline.hpp"

namespace {

template <int Order>
void check_stencil_identities(double dx) {
  constexpr int W = mpm::BSpline<Order>::width;
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> pos(-3.0, 3.0);
  for (int trial = 0; trial < 200; ++trial) {
    const double x[3] = {pos(rng), pos(rng), pos(rng)};
    const double X[3] = {x[0] / dx, x[1] / dx, x[2] / dx};
    mpm::Stencil<double, Order> s;
    s.compute(X);
    for (int d = 0; d < 3; ++d) {
      double sw = 0, sdw = 0;
      for (int a = 0; a < W; ++a) {
        sw += s.w[d][a];
        sdw += s.dw[d][a];
        EXPECT_GE(s.w[d][a], 0.0);
      }
      EXPECT_NEAR(sw, 1.0, 1e-14);
      EXPECT_NEAR(sdw, 0.0, 1e-14);
      EXPECT_GE(s.fx[d], mpm::BSpline<Order>::kBaseShift);
      EXPECT_LT(s.fx[d], mpm::BSpline<Order>::kBaseShift + 1.0);
    }
    // Sums over the 3D stencil: sum N d = 0, sum N d d^T = D_p, sum gradN = 0, sum x_i gradN^T = I.
    double D[3][3] = {}, first[3] = {}, gsum[3] = {}, xg[3][3] = {};
    for (int a = 0; a < W; ++a)
      for (int b = 0; b < W; ++b)
        for (int c = 0; c < W; ++c) {
          const double N = s.w[0][a] * s.w[1][b] * s.w[2][c];
          const int off[3] = {a, b, c};
          double d[3], xi[3];
          for (int k = 0; k < 3; ++k) {
            d[k] = (off[k] - s.fx[k]) * dx;
            xi[k] = (s.base[k] + off[k]) * dx;
          }
          const double g[3] = {s.dw[0][a] * s.w[1][b] * s.w[2][c] / dx, s.w[0][a] * s.dw[1][b] * s.w[2][c] / dx,
                               s.w[0][a] * s.w[1][b] * s.dw[2][c] / dx};
          for (int r = 0; r < 3; ++r) {
            first[r] += N * d[r];
            gsum[r] += g[r];
            for (int k = 0; k < 3; ++k) {
              D[r][k] += N * d[r] * d[k];
              xg[r][k] += xi[r] * g[k];
            }
          }
        }
    const double expected = dx * dx / mpm::BSpline<Order>::kMInvFactor;
    for (int r = 0; r < 3; ++r) {
      EXPECT_NEAR(first[r], 0.0, 1e-14 * dx);
      EXPECT_NEAR(gsum[r], 0.0, 1e-12 / dx);
      for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(D[r][k], r == k ? expected : 0.0, 1e-13 * dx * dx) << "D_p(" << r << "," << k << ")";
        EXPECT_NEAR(xg[r][k], r == k ? 1.0 : 0.0, 1e-9) << "sum x_i gradN^T (" << r << "," << k << ")";
      }
    }
  }
}

TEST(Weights, QuadraticIdentities) { check_stencil_identities<2>(1.0 / 125.0); }
TEST(Weights, CubicIdentities) { check_stencil_identities<3>(0.05); }

// Negative coordinates: the base node is a floor, not a truncation towards zero, so a
// particle at X = -0.3 has base -1 and fx = 0.7 (truncation would give base 0, fx = -0.3,
// outside [0.5, 1.5), and wrong weights).
TEST(Weights, FloorNotTruncation) {
  const double X[3] = {-0.3, 0.7, -2.0};
  mpm::Stencil<double, 2> s;
  s.compute(X);
  EXPECT_EQ(s.base[0], -1);
  EXPECT_DOUBLE_EQ(s.fx[0], 0.7);
  EXPECT_EQ(s.base[1], 0);
  EXPECT_EQ(s.base[2], -3);
  EXPECT_DOUBLE_EQ(s.fx[2], 1.0);
}

// Known values: on a node (fx = 1) the weights are 1/8, 3/4, 1/8; at fx = 0.5 they are
// 1/2, 1/2, 0.
TEST(Weights, QuadraticKnownValues) {
  double w[3], dw[3];
  mpm::BSpline<2>::eval(1.0, w, dw);
  EXPECT_DOUBLE_EQ(w[0], 0.125);
  EXPECT_DOUBLE_EQ(w[1], 0.75);
  EXPECT_DOUBLE_EQ(w[2], 0.125);
  EXPECT_DOUBLE_EQ(dw[1], 0.0);
  mpm::BSpline<2>::eval(0.5, w, dw);
  EXPECT_DOUBLE_EQ(w[0], 0.5);
  EXPECT_DOUBLE_EQ(w[1], 0.5);
  EXPECT_DOUBLE_EQ(w[2], 0.0);
}

}  // namespace
