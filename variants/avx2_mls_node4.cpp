// avx2-mls-node4: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// in the paper's full configuration (supplement 3.2): AVX2 + FMA intrinsics with a grid
// node as one __m128, the 27-node loop unrolled so that every arena address is a
// compile-time offset, particles binned by 4x4x8-node block each step, 6x6x10-node arenas
// in L1, blocks in 8 parity colours across TBB threads. Everything per particle (stencil,
// stress, affine factors, F update) is computed eight particles at a time with the same
// generic kernels on F8 (simd_f8.hpp); the node loops then run per particle (one
// load-FMA-store per node and particle, factors broadcast lane by lane out of the batch).
// This was avx2-mls until the run-batched node loops (avx2_mls.cpp) replaced it.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-node4", Scheme::mls, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "MLS-MPM, the paper configuration: AVX2+FMA node-as-__m128 per particle, unrolled, blocked with L1 arenas, TBB; factors 8 particles at a time", &make_instance<BlockedTransfer<Scheme::mls, Node4ArenaKernel<true>, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
