// Random 3x3 matrices for the material tests and svd_bench: a uniformly random rotation (a
// normalized Gaussian quaternion) and R1 diag(s) R2^T, a matrix of given singular values.
#pragma once

#include <array>
#include <cmath>
#include <random>

#include "mpm/math.hpp"
#include "mpm/physics/materials/svd3.hpp"

namespace mpm {

// A uniformly random unit quaternion (w, x, y, z): a normalized Gaussian 4-vector.
template <class Rng>
std::array<double, 4> random_unit_quaternion(Rng& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::array<double, 4> q;
  double s = 0;
  for (double& x : q) {
    x = n(rng);
    s += x * x;
  }
  s = 1.0 / std::sqrt(s);
  for (double& x : q) x *= s;
  return q;
}

template <class Rng>
Mat3<double> random_rotation(Rng& rng) {
  const std::array<double, 4> q = random_unit_quaternion(rng);
  return rotation_of_quaternion(q[0], q[1], q[2], q[3]);
}

// R1 diag(s0, s1, s2) R2^T with R1, R2 random rotations.
template <class Rng>
Mat3<double> with_singular_values(Rng& rng, double s0, double s1, double s2) {
  const double s[3] = {s0, s1, s2};
  const Mat3<double> R1 = random_rotation(rng);
  return mul_udvt(R1, s, random_rotation(rng));
}

}  // namespace mpm
