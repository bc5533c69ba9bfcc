// avx512-apic: APIC + gradN (docs/design.md §2; f_i = -V_p tau_p gradN_i, F_p <- (I + dt sum v_i gradN_i^T) F_p)
// with AVX-512: the three nodes (a, b, 0..2) of the stencil, contiguous along z in the
// arena, in one masked 512-bit register, so the 27-node loop is 9 unrolled (a, b)
// iterations; otherwise as avx2-apic (blocked, 6x6x10 arenas, parity colours, TBB).
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/simd/simd_node4x3_avx512.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx512-apic", Scheme::apic, "avx512", Layout::blocked, Precision::f32, Isa::avx512, Threading::tbb,
                            "APIC + gradN, AVX-512, three z-nodes per register, unrolled, blocked with L1 arenas, TBB", &make_instance<BlockedTransfer<Scheme::apic, Avx512ArenaKernel, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
