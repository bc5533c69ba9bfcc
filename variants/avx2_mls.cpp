// avx2-mls: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// with run-batched node loops (kernels/mpm/simd/simd_run8.hpp). As avx2-mls-node4 (the
// paper's configuration, supplement 3.2: AVX2 + FMA, particles binned by 4x4x8-node block,
// 6x6x10-node arenas in L1 with compile-time node offsets, 8 parity colours across TBB
// threads, stencil / stress / affine factors / F update eight particles at a time on F8),
// but the 27-node loops work on RUNS: the lanes of an F8 batch that share a base node
// (the blocked sort orders a block's particles by base node, so on the benchmark lattice
// a batch is one run of 8). For a run,
//   P2G:  node_i += sum_p N_ip (m_p v_p + Q_p (x_i - x_p), m_p)      (supplement eq. 3.1's P2G)
//         computed in SoA form (one lane per particle), the lanes reduced to one __m128 per
//         node (vhaddps tree) and ONE load-add-store per node and run;
//   G2P:  v_p = sum_i N_ip v_i, B_p = sum_i N_ip v_i (x_i - x_p)^T, C_p = M_p^-1 B_p,
//         node velocities broadcast to all lanes, sums kept per lane (no cross-lane work).
// Lanes in runs shorter than kMinRun take avx2-mls-node4's per-particle loops. P2G asks for
// each particle field's lines 64 particles ahead (Run8ArenaKernel's Prefetch): it visits the
// blocks colour by colour, so the hardware prefetcher starts over at every block
// (results/P2G.md, attempt 4: P2G 32.9 -> 27.5 ns in one run).
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr int kMinRun = 3;  // results/P2G.md: measured threshold
constexpr VariantInfo kInfo{"avx2-mls", Scheme::mls, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "MLS-MPM: AVX2+FMA run-batched SoA node loops (particles sharing a base node), blocked with L1 arenas, TBB; factors 8 particles at a time; P2G prefetches the particle fields", &make_instance<BlockedTransfer<Scheme::mls, Run8ArenaKernel<kMinRun, true>, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
