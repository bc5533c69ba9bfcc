#include "mpm/harness/timed_state.hpp"

#include "mpm/harness/particle_io.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace mpm {

int mass_scale(const double* m, std::size_t n) {
  double top = 0;
  for (std::size_t i = 0; i < n; ++i) top = std::max(top, std::fabs(m[i]));
  return top > 0 ? 61 - std::ilogb(top) : 0;  // the largest mass < 2^62 units
}

MassSum exact_mass_sum(const double* m, std::size_t n, int scale) {
  MassSum s;
  s.scale = scale;
  for (std::size_t i = 0; i < n; ++i) s.units += static_cast<__int128>(std::ldexp(m[i], scale));  // truncated
  return s;
}

TimedStateCheck check_timed_state(const Particles<double>& start, const Particles<double>& now, int steps,
                                  const SimParams& params, Precision precision) {
  const bool f32 = precision == Precision::f32;
  const double eps = f32 ? 0x1p-24 : 0x1p-53;  // unit roundoff
  TimedStateCheck r;
  const std::size_t n = now.size();
  if (n != start.size()) {
    r.ok = false;
    r.what = fmt::format("{} particles after the timed steps, {} set up", n, start.size());
    return r;
  }
  if (const auto bad = find_non_finite(now)) {
    r.ok = false;
    r.what = fmt::format("particle {}: {}", bad->index, bad->what);
    return r;
  }
  // Mass: the variant holds the masses in its own precision; round the set-up ones alike.
  std::vector<double> m0(start.mass(), start.mass() + n);
  if (f32)
    for (double& m : m0) m = double(float(m));
  const int scale = mass_scale(m0.data(), n);
  const MassSum before = exact_mass_sum(m0.data(), n, scale), after = exact_mass_sum(now.mass(), n, scale);
  if (before.units != after.units) {
    r.ok = false;
    r.what = fmt::format("total mass changed: {:.17g} set up, {:.17g} after the timed steps", std::ldexp(double(before.units), -scale),
                         std::ldexp(double(after.units), -scale));
    return r;
  }
  // Momentum, where gravity is the only effect: p = p0 + M g t.
  const EffectSet& e = params.effects;
  if (e.boundary != Boundary::none || e.damping > 0 || !e.colliders.empty()) {
    r.what = "finite, mass exact; momentum not checked (the scene has a boundary, damping or colliders)";
    return r;
  }
  r.momentum_checked = true;
  // Compensated (Neumaier) sums, so that summing 8M terms adds no error of its own.
  struct Sum {
    double s = 0, c = 0;
    void add(double x) {
      const double t = s + x;
      c += std::fabs(s) >= std::fabs(x) ? (s - t) + x : (x - t) + s;
      s = t;
    }
    double value() const { return s + c; }
  };
  Sum sp0[3], sp[3], sscale, sm;
  for (std::size_t i = 0; i < n; ++i) {
    sm.add(m0[i]);
    for (int d = 0; d < 3; ++d) {
      sp0[d].add(m0[i] * start.v(d)[i]);
      sp[d].add(now.mass()[i] * now.v(d)[i]);
      sscale.add(now.mass()[i] * std::fabs(now.v(d)[i]));
    }
  }
  double p0[3], p[3], scale_p = sscale.value();
  const double M = sm.value();
  for (int d = 0; d < 3; ++d) p0[d] = sp0[d].value(), p[d] = sp[d].value();
  const double t = double(steps) * params.dt, g = e.gravity ? 1.0 : 0.0;
  double err = 0, gnorm = 0;
  for (int d = 0; d < 3; ++d) {
    err = std::max(err, std::fabs(p[d] - (p0[d] + M * g * params.gravity[d] * t)));
    gnorm += params.gravity[d] * params.gravity[d];
  }
  scale_p += M * g * std::sqrt(gnorm) * t;
  r.momentum_error = scale_p > 0 ? err / scale_p : 0;
  if (r.momentum_error > 2000 * eps) {
    r.ok = false;
    r.what = fmt::format("momentum off by {:.3g} of its scale after {} steps (tolerance {:.3g}): gravity's impulse is "
                         "the only change it may have",
                         r.momentum_error, steps, 2000 * eps);
    return r;
  }
  r.what = fmt::format("finite, mass exact, momentum within {:.2g} of p0 + M g t after {} steps", r.momentum_error, steps);
  return r;
}

}  // namespace mpm
