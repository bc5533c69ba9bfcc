// ref-mls: the MLS-MPM reference, in double precision, written for clarity.
//
// Computes one step of docs/design.md §2 with the MLS-MPM P2G of supplement 3.1 (the fused
// Q_p = -dt V_p M_p^-1 tau_p + m_p C_p, no gradN) and the MLS F update F_p = (I + dt C_p) F_p:
// one particle at a time through kernels/mpm/physics/transfer_kernels.hpp, dense grid, no SIMD.
// Every mls variant is checked against it before its time counts.
#include "mpm/layouts/scalar_dense.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "ref-mls", mpm::Scheme::mls, "ref", mpm::Layout::dense, mpm::Precision::f64, mpm::Isa::x86_64,
    mpm::Threading::serial, "MLS-MPM reference: double, one particle at a time, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDense<double, mpm::Scheme::mls>>(); }};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
