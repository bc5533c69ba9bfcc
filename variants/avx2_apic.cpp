// avx2-apic: APIC + gradN (docs/design.md §2; f_i = -V_p tau_p gradN_i, F_p <- (I + dt sum v_i gradN_i^T) F_p)
// in the paper's full configuration (supplement 3.2): AVX2 + FMA intrinsics with a grid
// node as one __m128, the 27-node loop unrolled so that every arena address is a
// compile-time offset, particles binned by 4x4x8-node block each step, 6x6x10-node arenas
// in L1, blocks in 8 parity colours across TBB threads. Everything per particle (stencil,
// stress, affine factors, F update) is computed eight particles at a time with the same
// generic kernels on F8 (simd_f8.hpp); avx2-apic-nobatch does it one particle at a time.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-apic", Scheme::apic, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "APIC + gradN, the paper configuration: AVX2+FMA, unrolled, blocked with L1 arenas, TBB; factors 8 at a time", &make_instance<BlockedTransfer<Scheme::apic, Node4ArenaKernel<true>, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
