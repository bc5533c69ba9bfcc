// avx2-mls-loop: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// with AVX2 + FMA intrinsics, a grid node as one __m128, the 27-node loop kept a loop, on
// the blocked grid: particles binned by 4x4x8-node block each step (the sort phase), each
// block scattering into / gathering from a 6x6x10-node arena in L1, blocks in 8 parity
// colours across TBB threads. The rung that isolates blocking (compare avx2-mls-dense-loop).
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-loop", Scheme::mls, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "MLS-MPM, AVX2+FMA node-as-__m128, 27-node loop, 4x4x8 blocks with 6x6x10 arenas, TBB", &make_instance<BlockedTransfer<Scheme::mls, Node4ArenaKernel<false>, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
