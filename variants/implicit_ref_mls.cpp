// Implicit ops of ref-mls: the implicit MLS-MPM reference (docs/design.md §10, seed Eq. 5-10).
//
// In double, one particle at a time: the force on the fictitiously moved grid
// f_i = -sum_p N_i V_p D_p^-1 P(F_p(v)) F_p^nT (x_i^n - x_p^n) with
// F_p(v) = (I + dt C_p(v)) F_p^n (Eq. 5-7), and the Hessian action -df (Eq. 9-10), through
// kernels/mpm/physics/implicit/implicit_kernels.hpp (mpm/implicit/implicit_dense.hpp).
// Every implicit variant is checked against it (tests/test_implicit.cpp).
#include "mpm/implicit/implicit_dense.hpp"

namespace {
constexpr mpm::ImplicitInfo kInfo{"ref-mls", mpm::Precision::f64, mpm::Isa::x86_64,
                                  "implicit MLS-MPM reference: double, one particle at a time",
                                  []() -> std::unique_ptr<mpm::ImplicitOps> {
                                    return std::make_unique<mpm::ImplicitDense<double>>();
                                  }};
MPM_REGISTER_IMPLICIT(kInfo);
}  // namespace
