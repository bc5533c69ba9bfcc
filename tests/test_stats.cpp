// The median's confidence interval from order statistics (mpm/harness/stats.hpp), the
// ci_low/ci_high/ci_coverage columns of bench's CSV: which order statistics bound it for a
// given n, its exact coverage, and a check by simulation that it covers as it claims.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>

#include "mpm/harness/stats.hpp"

namespace {

std::vector<double> one_to(int n) {
  std::vector<double> x(n);
  for (int i = 0; i < n; ++i) x[i] = double(n - i);  // given unsorted
  return x;
}

TEST(MedianInterval, OrderStatisticsAndCoverage) {
  EXPECT_FALSE(mpm::median_interval(one_to(5)).exists) << "5 samples: at best 93.75 %";
  const auto six = mpm::median_interval(one_to(6));
  ASSERT_TRUE(six.exists);
  EXPECT_EQ(six.low, 1);
  EXPECT_EQ(six.high, 6);
  EXPECT_NEAR(six.coverage, 1 - 2.0 / 64, 1e-12);
  const auto nine = mpm::median_interval(one_to(9));  // k = 2: x_(2), x_(8)
  EXPECT_EQ(nine.low, 2);
  EXPECT_EQ(nine.high, 8);
  EXPECT_NEAR(nine.coverage, 1 - 2 * 10.0 / 512, 1e-12);
  const auto fifteen = mpm::median_interval(one_to(15));  // k = 4: x_(4), x_(12)
  EXPECT_EQ(fifteen.low, 4);
  EXPECT_EQ(fifteen.high, 12);
  EXPECT_NEAR(fifteen.coverage, 1 - 2 * 576.0 / 32768, 1e-12);
  EXPECT_EQ(fifteen.samples, 15u);
  const auto big = mpm::median_interval(one_to(1000));  // stays finite for large n
  ASSERT_TRUE(big.exists);
  EXPECT_GE(big.coverage, 0.95);
  EXPECT_LT(big.low, 500.5);
  EXPECT_GT(big.high, 500.5);
  EXPECT_NEAR(mpm::relative_half_width(six, 3.5), 2.5 / 3.5, 1e-12);
  EXPECT_FALSE(mpm::median_interval({}).exists);
}

TEST(MedianInterval, CoversTheMedianAsOftenAsItSays) {
  // Skewed samples (exponential, median ln 2): the interval must hold the true median in at
  // least its coverage of the trials, less three standard errors of the estimate.
  std::mt19937_64 rng(7);
  std::exponential_distribution<double> e(1.0);
  for (int n : {6, 9, 20}) {
    const int trials = 4000;
    int hit = 0;
    double cov = 0;
    for (int t = 0; t < trials; ++t) {
      std::vector<double> x(n);
      for (double& v : x) v = e(rng);
      const auto ci = mpm::median_interval(x);
      ASSERT_TRUE(ci.exists);
      cov = ci.coverage;
      hit += ci.low <= std::log(2.0) && std::log(2.0) <= ci.high;
    }
    const double se = std::sqrt(cov * (1 - cov) / trials);
    EXPECT_GE(double(hit) / trials, cov - 3 * se) << "n = " << n;
  }
}

}  // namespace
