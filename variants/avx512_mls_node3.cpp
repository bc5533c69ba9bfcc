// avx512-mls-node3: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// with AVX-512: the three nodes (a, b, 0..2) of the stencil, contiguous along z in the
// arena, in one masked 512-bit register, so the 27-node loop is 9 unrolled (a, b)
// iterations; otherwise as avx2-mls (blocked, 6x6x10 arenas, parity colours, TBB). The
// first AVX-512 design, kept as a rung: it loses to avx2-mls, most likely because the
// masked 48-byte stores of one particle do not forward to the next particle's overlapping
// loads (results/NOTES.md); avx512-mls vectorizes across sixteen particles instead.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/simd/simd_node4x3_avx512.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx512-mls-node3", Scheme::mls, "avx512", Layout::blocked, Precision::f32, Isa::avx512, Threading::tbb,
                            "MLS-MPM, AVX-512, three z-nodes per register, unrolled, blocked with L1 arenas, TBB", &make_instance<BlockedTransfer<Scheme::mls, Avx512ArenaKernel, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
