// ref-mls-cubic: MLS-MPM (fused Q_p, F_p <- (I + dt C_p) F_p) with cubic B-splines (docs/design.md §8: 64 nodes,
// base = floor(X - 1), M_p^-1 = 3 inv_dx^2), the reference, in double.
//
// The kernels of transfer_kernels.hpp at Order = 3, one particle at a time, dense grid.
// Every cubic mls variant is checked against it.
#include "mpm/layouts/scalar_dense.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "ref-mls-cubic", mpm::Scheme::mls, "ref", mpm::Layout::dense, mpm::Precision::f64, mpm::Isa::x86_64,
    mpm::Threading::serial, "MLS-MPM reference with cubic B-splines: double, one particle at a time, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDense<double, mpm::Scheme::mls, 3>>(); },
    3};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
