// ref-mls-ck: the compact-kernel MLS-MPM reference (CK-MPM), in double precision, written for
// clarity.
//
// Computes one step of docs/design.md §2 with the kernel of §8 "Compact kernel": two grids
// staggered by half a cell, 2 x 8 nodes per particle with w(d) = 1 - |d| + sin(2 pi |d|) / (2 pi),
// G2P averaging the two, and MLS-MPM's fused force Q_p = (-dt V_p tau_p + m_p B_p) M_p^-1 with
// the per-particle M_p of the pair (kernels/mpm/physics/compact_kernel.hpp). One particle at
// a time, dense grids, no SIMD. Every compact-kernel variant is checked against it.
#include "mpm/layouts/scalar_dense_ck.hpp"

namespace {
constexpr mpm::VariantInfo kInfo{
    "ref-mls-ck", mpm::Scheme::mls, "ref", mpm::Layout::dense, mpm::Precision::f64, mpm::Isa::x86_64,
    mpm::Threading::serial, "CK-MPM reference: compact C2 kernel on two staggered grids, double, dense",
    []() -> std::unique_ptr<mpm::Transfer> { return std::make_unique<mpm::ScalarDenseCompact<double>>(); },
    mpm::kCompactOrder};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
