// ref-apic: the APIC + gradN reference (the traditional scheme), in double precision,
// written for clarity.
//
// Computes one step of docs/design.md §2 with the APIC momentum transfer, the force
// f_i = -V_p tau_p gradN_i, and the F update F_p = (I + dt sum_i v_i gradN_i^T) F_p: one
// particle at a time through kernels/mpm/physics/transfer_kernels.hpp, dense grid, no SIMD. Every
// apic variant is checked against it before its time counts.
#include "mpm/layouts/scalar_dense.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "ref-apic", mpm::Scheme::apic, "ref", mpm::Layout::dense, mpm::Precision::f64, mpm::Isa::x86_64,
    mpm::Threading::serial, "APIC + gradN reference: double, one particle at a time, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDense<double, mpm::Scheme::apic>>(); }};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
