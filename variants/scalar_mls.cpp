// scalar-mls: MLS-MPM (docs/design.md §2, supplement 3.1) in float, scalar code, vectorization off.
//
// The same per-particle kernels as ref-mls (kernels/mpm/physics/transfer_kernels.hpp) in float,
// structure of arrays, dense grid, compiled with -fno-tree-vectorize -fno-tree-slp-vectorize:
// the bottom rung of the optimization ladder, what the arithmetic costs without SIMD.
#include "mpm/layouts/scalar_dense.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "scalar-mls", mpm::Scheme::mls, "scalar", mpm::Layout::dense, mpm::Precision::f32, mpm::Isa::x86_64,
    mpm::Threading::serial, "MLS-MPM, float, scalar loops with vectorization off, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDense<float, mpm::Scheme::mls>>(); }};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
