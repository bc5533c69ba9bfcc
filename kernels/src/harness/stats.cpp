#include "mpm/harness/stats.hpp"

#include <algorithm>
#include <cmath>

namespace mpm {

MedianInterval median_interval(std::vector<double> x, double confidence) {
  MedianInterval r;
  r.samples = x.size();
  const std::size_t n = x.size();
  if (n == 0) return r;
  std::sort(x.begin(), x.end());
  // below[k] = P(Binomial(n, 1/2) < k), from the binomial terms in logs (n may be large).
  double cdf = 0;  // P(B <= i)
  std::size_t best = 0;
  double best_cov = 0;
  for (std::size_t i = 0; i < n / 2 + 1; ++i) {
    // k = i + 1 uses P(B < k) = P(B <= i)
    const double term = std::exp(std::lgamma(double(n) + 1) - std::lgamma(double(i) + 1) - std::lgamma(double(n - i) + 1) -
                                 double(n) * std::log(2.0));
    cdf += term;
    const std::size_t k = i + 1;
    if (2 * k > n + 1) break;  // the interval [x_(k), x_(n+1-k)] needs k <= n + 1 - k
    const double cov = 1 - 2 * cdf;
    if (cov >= confidence) {
      best = k;
      best_cov = cov;
    } else {
      break;  // coverage only falls as k grows
    }
  }
  if (best == 0) return r;
  r.exists = true;
  r.low = x[best - 1];
  r.high = x[n - best];
  r.coverage = best_cov;
  return r;
}

double relative_half_width(const MedianInterval& ci, double median) {
  if (!ci.exists || !(median > 0)) return INFINITY;
  return std::max(median - ci.low, ci.high - median) / median;
}

}  // namespace mpm

namespace mpm {

double median(std::vector<double> x) {
  if (x.empty()) return NAN;
  std::sort(x.begin(), x.end());
  const std::size_t n = x.size();
  return n % 2 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

}  // namespace mpm
