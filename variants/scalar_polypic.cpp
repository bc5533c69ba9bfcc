// scalar-polypic: PolyPIC (docs/design.md §8) in float, scalar code, vectorization off.
//
// The same kernels as ref-polypic (kernels/mpm/physics/polypic.hpp) in float, structure of arrays
// plus 69 higher-mode coefficients per particle, dense grid.
#include "mpm/physics/polypic.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "scalar-polypic", mpm::Scheme::polypic, "scalar", mpm::Layout::dense, mpm::Precision::f32, mpm::Isa::x86_64,
    mpm::Threading::serial, "PolyPIC, float, scalar loops with vectorization off, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::PolyPicDense<float>>(); }};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
