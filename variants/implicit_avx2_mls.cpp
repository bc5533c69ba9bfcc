// Implicit ops of avx2-mls: implicit MLS-MPM (docs/design.md §10, seed Eq. 5-10) in float with AVX2 +
// FMA, eight particles at a time with F8 (mpm/implicit/implicit_f8.hpp): the force on the
// fictitiously moved grid (Eq. 5-7) and the Hessian action -df (Eq. 9-10) through the same
// generic kernels as the double reference (ref-mls's, variants/implicit_ref_mls.cpp), which
// tests/test_implicit.cpp checks it against.
#include "mpm/implicit/implicit_f8.hpp"

namespace {
constexpr mpm::ImplicitInfo kInfo{"avx2-mls", mpm::Precision::f32, mpm::Isa::avx2,
                                  "implicit MLS-MPM: float, AVX2+FMA, 8 particles at a time (F8), blocked 4x4x8, TBB",
                                  []() -> std::unique_ptr<mpm::ImplicitOps> {
                                    return std::make_unique<mpm::ImplicitF8>();
                                  }};
MPM_REGISTER_IMPLICIT(kInfo);
}  // namespace
