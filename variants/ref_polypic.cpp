// ref-polypic: PolyPIC (docs/design.md §8; Fu et al. 2017), the reference, in double.
//
// MLS-MPM with the 27-mode particle velocity field of kernels/mpm/physics/polypic.hpp: the linear
// modes and the stress exactly as MLS-MPM (supplement 3.1), plus 23 higher modes projected in G2P
// and scattered in P2G; one particle at a time, dense grid.
#include "mpm/physics/polypic.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "ref-polypic", mpm::Scheme::polypic, "ref", mpm::Layout::dense, mpm::Precision::f64, mpm::Isa::x86_64,
    mpm::Threading::serial, "PolyPIC (MLS-MPM with 27 velocity modes) reference: double, one particle at a time, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::PolyPicDense<double>>(); }};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
