// The benchmark's constitutive model (docs/design.md §2, "Linear elasticity"):
//   P(F) = mu (F + F^T - 2 I) + lambda (tr F - 3) I   (first Piola-Kirchhoff stress)
//   tau  = P F^T                                       (Kirchhoff stress)
// Written with (r, c) access so that it serves Mat3<T> and Eigen matrices alike.
#pragma once

#include "mpm/target.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <class M, class T>
M linear_piola(const M& F, T mu, T lambda) {
  const T tr = F(0, 0) + F(1, 1) + F(2, 2);
  const T lam_term = lambda * (tr - T(3));
  M P;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) P(r, c) = mu * (F(r, c) + F(c, r));
  for (int i = 0; i < 3; ++i) P(i, i) = P(i, i) - T(2) * mu + lam_term;
  return P;
}

template <class M, class T>
M linear_kirchhoff(const M& F, T mu, T lambda) {
  const M P = linear_piola(F, mu, lambda);
  M tau;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      tau(r, c) = P(r, 0) * F(c, 0) + P(r, 1) * F(c, 1) + P(r, 2) * F(c, 2);
  return tau;
}

MPM_TARGET_END
}  // namespace mpm
