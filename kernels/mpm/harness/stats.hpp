// The uncertainty of a median (docs/design.md §12): a distribution-free confidence interval
// from order statistics. For n sorted samples x_(1) <= ... <= x_(n), the interval
// [x_(k), x_(n+1-k)] holds the true median with probability 1 - 2 P(Binomial(n, 1/2) < k)
// whatever the distribution of the samples; the largest k that still reaches the wanted
// confidence gives the narrowest such interval. n = 6 is the fewest samples with a 95 %
// interval (k = 1: 96.9 %), n = 9 the fewest with k = 2 (96.1 %).
#pragma once

#include <cstddef>
#include <vector>

namespace mpm {

struct MedianInterval {
  bool exists = false;    // too few samples for the confidence asked
  double low = 0, high = 0;
  double coverage = 0;    // the interval's exact coverage, >= the confidence asked
  std::size_t samples = 0;
};

// The median of x (NaN for none).
double median(std::vector<double> x);

MedianInterval median_interval(std::vector<double> x, double confidence = 0.95);

// The interval's larger half-width relative to the median: max(median - low, high - median) / median.
double relative_half_width(const MedianInterval& ci, double median);

}  // namespace mpm
