// ref-pic: PIC (docs/design.md §8: APIC + gradN with C_p = 0), the reference, in double.
//
// P2G sends m_i += N_i m_p, (mv)_i += N_i m_p v_p + dt f_i with f_i = -V_p tau_p gradN_i;
// G2P sets v_p = sum N_i v_i, keeps C_p = 0, and updates F_p = (I + dt sum v_i gradN_i^T) F_p
// (transfer_kernels.hpp, Scheme::pic), one particle at a time, dense grid. PIC keeps no
// affine velocity, so it damps rotation: the accuracy study's lowest rung.
#include "mpm/layouts/scalar_dense.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "ref-pic", mpm::Scheme::pic, "ref", mpm::Layout::dense, mpm::Precision::f64, mpm::Isa::x86_64,
    mpm::Threading::serial, "PIC (APIC + gradN with C = 0) reference: double, one particle at a time, dense grid",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDense<double, mpm::Scheme::pic>>(); }};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
