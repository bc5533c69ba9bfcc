// avx2-mls-nobatch: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// as avx2-mls (AVX2 + FMA, node as one __m128, unrolled 27-node loop, 4x4x8 blocks with
// 6x6x10 arenas, parity colours across TBB threads), but with everything per particle
// (stencil, stress, affine factors, F update) computed one particle at a time in scalar
// code: the rung that shows what batching that work eight particles at a time buys.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-nobatch", Scheme::mls, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "MLS-MPM, as avx2-mls but per-particle factors one particle at a time (scalar)",
                            &make_instance<BlockedTransfer<Scheme::mls, Node4ArenaKernel<true>, false>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
