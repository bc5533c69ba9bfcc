// How far one particle state is from another (a variant's from its reference's): the
// largest absolute difference of each field group, divided by the largest magnitude of
// that group in the reference (at least kScaleFloor).
#pragma once

#include "mpm/particles.hpp"

namespace mpm {

struct Deviation {
  double x = 0, v = 0, C = 0, F = 0;
  double max() const;
};

inline constexpr double kScaleFloor = 1e-12;

Deviation compare_particles(const Particles<double>& a, const Particles<double>& reference);

}  // namespace mpm
