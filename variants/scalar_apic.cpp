// scalar-apic: APIC + gradN (docs/design.md §2, the traditional scheme) in float, scalar code,
// vectorization off.
//
// The same per-particle kernels as ref-apic (kernels/mpm/physics/transfer_kernels.hpp) in float,
// structure of arrays, dense grid, compiled with -fno-tree-vectorize -fno-tree-slp-vectorize.
#include "mpm/layouts/scalar_dense.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "scalar-apic", mpm::Scheme::apic, "scalar", mpm::Layout::dense, mpm::Precision::f32, mpm::Isa::x86_64,
    mpm::Threading::serial, "APIC + gradN, float, scalar loops with vectorization off, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDense<float, mpm::Scheme::apic>>(); }};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
