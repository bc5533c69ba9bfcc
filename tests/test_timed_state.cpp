// The check bench runs on the state its timed steps leave (mpm/harness/timed_state.hpp):
// it passes a state that moved as gravity moves it, in any particle order, and fails one
// with a non-finite value, a changed mass or a momentum gravity does not explain.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "mpm/harness/timed_state.hpp"

namespace {

mpm::Particles<double> body(std::size_t n) {
  mpm::Particles<double> p(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int d = 0; d < 3; ++d) p.x(d)[i] = 0.5 + 0.01 * double(i % 7) + 0.001 * d, p.v(d)[i] = 0.1 * double(int(i % 5) - 2);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) p.C(r, c)[i] = 0, p.F(r, c)[i] = r == c;
    p.mass()[i] = 1e-4 * (1 + 0.37 * double(i % 3));  // not all equal, so that the order matters to a plain sum
    p.volume()[i] = 1e-6;
    p.jp()[i] = 1;
  }
  return p;
}

// The state after `steps` steps of free fall, particles in reverse order.
mpm::Particles<double> fallen(const mpm::Particles<double>& s, const mpm::SimParams& params, int steps) {
  const std::size_t n = s.size();
  mpm::Particles<double> p(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = n - 1 - i;
    for (int d = 0; d < 3; ++d) p.x(d)[j] = s.x(d)[i], p.v(d)[j] = s.v(d)[i] + params.gravity[d] * params.dt * steps;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) p.C(r, c)[j] = s.C(r, c)[i], p.F(r, c)[j] = s.F(r, c)[i];
    p.mass()[j] = s.mass()[i];
    p.volume()[j] = s.volume()[i];
    p.jp()[j] = s.jp()[i];
  }
  return p;
}

mpm::SimParams falling(mpm::Boundary boundary = mpm::Boundary::none) {
  mpm::SimParams params;
  params.dt = 1e-3;
  params.effects = {.gravity = true, .boundary = boundary};
  return params;
}

TEST(TimedState, FreeFallInAnyOrderPasses) {
  const mpm::SimParams params = falling();
  const auto start = body(1000);
  const auto now = fallen(start, params, 7);
  const auto c = mpm::check_timed_state(start, now, 7, params, mpm::Precision::f64);
  EXPECT_TRUE(c.ok) << c.what;
  EXPECT_TRUE(c.momentum_checked);
  EXPECT_LT(c.momentum_error, 1e-14);
}

TEST(TimedState, FailuresNameWhatWentWrong) {
  const mpm::SimParams params = falling();
  const auto start = body(1000);
  auto now = fallen(start, params, 3);
  EXPECT_FALSE(mpm::check_timed_state(start, now, 4, params, mpm::Precision::f64).ok) << "one step of gravity unaccounted for";
  now.v(0)[10] += 1e-8 / now.mass()[10];  // a momentum kick of 2e-7 of the scale: float's rounding, not double's
  EXPECT_FALSE(mpm::check_timed_state(start, now, 3, params, mpm::Precision::f64).ok);
  auto as_float = now;  // as a float variant would hold it
  for (std::size_t i = 0; i < as_float.size(); ++i) as_float.mass()[i] = double(float(as_float.mass()[i]));
  EXPECT_TRUE(mpm::check_timed_state(start, as_float, 3, params, mpm::Precision::f32).ok);
  now = fallen(start, params, 3);
  now.mass()[500] *= 1 + 0x1p-40;
  const auto m = mpm::check_timed_state(start, now, 3, params, mpm::Precision::f64);
  EXPECT_FALSE(m.ok);
  EXPECT_NE(m.what.find("total mass changed"), std::string::npos) << m.what;
  now = fallen(start, params, 3);
  now.F(1, 2)[42] = std::numeric_limits<double>::quiet_NaN();
  const auto f = mpm::check_timed_state(start, now, 3, params, mpm::Precision::f64);
  EXPECT_FALSE(f.ok);
  EXPECT_NE(f.what.find("particle 42: f12 = nan"), std::string::npos) << f.what;
}

TEST(TimedState, FloatMassesCompareAsTheVariantHoldsThem) {
  // A float variant holds float(m): the set-up masses are rounded alike before the sums.
  const mpm::SimParams params = falling();
  const auto start = body(100);
  auto now = fallen(start, params, 2);
  for (std::size_t i = 0; i < now.size(); ++i) now.mass()[i] = double(float(now.mass()[i]));
  EXPECT_TRUE(mpm::check_timed_state(start, now, 2, params, mpm::Precision::f32).ok);
  EXPECT_FALSE(mpm::check_timed_state(start, now, 2, params, mpm::Precision::f64).ok) << "double: the masses did change";
}

TEST(TimedState, MomentumIsNotCheckedWhereWallsAct) {
  const mpm::SimParams params = falling(mpm::Boundary::slip);
  const auto start = body(100);
  auto now = fallen(start, params, 2);
  now.v(1)[0] += 5;  // a wall's push
  const auto c = mpm::check_timed_state(start, now, 2, params, mpm::Precision::f64);
  EXPECT_TRUE(c.ok) << c.what;
  EXPECT_FALSE(c.momentum_checked);
}

}  // namespace
