// avx512-mls: MLS-MPM (docs/design.md §2; supplement 3.1: P2G m_i v_i += N_i(x_p) (m_p v_p + A_p (x_i - x_p)),
// A_p = m_p C_p - dt V_p M_p^-1 tau_p with the fused Q_p; G2P v_p = sum N_i v_i,
// C_p = M_p^-1 sum N_i v_i (x_i - x_p)^T, F_p <- (I + dt C_p) F_p) with AVX-512 vectorized
// across sixteen particles: blocked as avx2-mls (4x4x8-node blocks, 6x6x10 arenas, parity
// colours, TBB); per block, batches of up to sixteen particles (F16, simd_f16.hpp) compute
// stencil, stress and factors at once, and the node loops are run-batched: each half of
// eight lanes holds a run of particles sharing one base node (particles ordered by base
// node within a block), P2G sums each node's contributions across the half's lanes and
// writes the node once per half, and G2P broadcasts each node to its half's lanes and
// accumulates per lane (layouts/blocked16_transfer.hpp). Where runs are short (particles
// not ordered by base node) batches take avx2-mls's node loop lane by lane.
// The previous design (three z-nodes per register) is the rung avx512-mls-node3.
#include "mpm/layouts/blocked16_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx512-mls", Scheme::mls, "avx512", Layout::blocked, Precision::f32, Isa::avx512, Threading::tbb,
                            "MLS-MPM, AVX-512 across 16 particles, run-batched node loops, blocked with L1 arenas, TBB", &make_instance<Blocked16Transfer<Scheme::mls>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
