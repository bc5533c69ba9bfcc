#include "mpm/harness/compare.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace mpm {

double Deviation::max() const { return std::max({x, v, C, F}); }

namespace {
double group_deviation(const Particles<double>& a, const Particles<double>& r, int first, int count) {
  double diff = 0, scale = kScaleFloor;
  for (int f = first; f < first + count; ++f) {
    const double* pa = a.field(f);
    const double* pr = r.field(f);
    for (std::size_t i = 0; i < a.size(); ++i) {
      const double d = std::abs(pa[i] - pr[i]);
      diff = std::isnan(d) ? INFINITY : std::max(diff, d);
      scale = std::max(scale, std::abs(pr[i]));
    }
  }
  return diff / scale;
}
}  // namespace

Deviation compare_particles(const Particles<double>& a, const Particles<double>& reference) {
  if (a.size() != reference.size()) throw std::invalid_argument("compare_particles: sizes differ");
  return {group_deviation(a, reference, kX, 3), group_deviation(a, reference, kV, 3),
          group_deviation(a, reference, kC, 9), group_deviation(a, reference, kF, 9)};
}

}  // namespace mpm
