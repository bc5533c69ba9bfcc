// ref-apic-cubic: APIC + gradN with cubic B-splines (docs/design.md §8: 64 nodes,
// base = floor(X - 1), M_p^-1 = 3 inv_dx^2), the reference, in double.
//
// The kernels of transfer_kernels.hpp at Order = 3, one particle at a time, dense grid.
// Every cubic apic variant is checked against it.
#include "mpm/layouts/scalar_dense.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "ref-apic-cubic", mpm::Scheme::apic, "ref", mpm::Layout::dense, mpm::Precision::f64, mpm::Isa::x86_64,
    mpm::Threading::serial, "APIC + gradN reference with cubic B-splines: double, one particle at a time, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDense<double, mpm::Scheme::apic, 3>>(); },
    3};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
