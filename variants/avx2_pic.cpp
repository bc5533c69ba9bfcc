// avx2-pic: PIC (docs/design.md §8: APIC + gradN with C_p = 0) in the paper's configuration:
// AVX2 + FMA, grid node as one __m128, 27-node loop unrolled, 4x4x8-node blocks with
// 6x6x10 L1 arenas, 8 parity colours on TBB, per-particle work 8 particles at a time
// (avx2-apic's body, blocked_transfer.hpp). The node loops drop the affine term in P2G and
// the B sums in G2P (simd_node4.hpp, Scheme::pic), so it does PIC's work, not APIC's.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-pic", Scheme::pic, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "PIC (C = 0), the paper configuration: AVX2+FMA, unrolled, blocked with L1 arenas, TBB; factors 8 at a time",
                            &make_instance<BlockedTransfer<Scheme::pic, Node4ArenaKernel<true>, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
