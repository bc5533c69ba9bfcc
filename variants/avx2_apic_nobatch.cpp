// avx2-apic-nobatch: APIC + gradN (docs/design.md §2; f_i = -V_p tau_p gradN_i, F_p <- (I + dt sum v_i gradN_i^T) F_p)
// as avx2-apic (AVX2 + FMA, node as one __m128, unrolled 27-node loop, 4x4x8 blocks with
// 6x6x10 arenas, parity colours across TBB threads), but with everything per particle
// (stencil, stress, affine factors, F update) computed one particle at a time in scalar
// code: the rung that shows what batching that work eight particles at a time buys.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-apic-nobatch", Scheme::apic, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "APIC + gradN, as avx2-apic but per-particle factors one particle at a time (scalar)",
                            &make_instance<BlockedTransfer<Scheme::apic, Node4ArenaKernel<true>, false>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
