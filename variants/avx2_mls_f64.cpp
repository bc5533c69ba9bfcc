// avx2-mls-f64: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p) in
// double precision (docs/design.md §8, "Precision"), in the paper's full configuration (supplement
// 3.2): AVX2 + FMA intrinsics with a grid node of 4 doubles (m v_x, m v_y, m v_z, m) as one
// __m256d, the 27-node loop unrolled so that every arena address is a compile-time offset,
// particles binned by 4x4x8-node block each step, 6x6x10-node arenas in L1 (11.3 KiB),
// blocks in 8 parity colours across TBB threads. Particles and grid are stored in double.
// Everything per particle (stencil, stress, affine factors, F update) is computed four
// particles at a time with the same generic kernels on D4 (simd_d4.hpp). avx2-mls is the
// float twin.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-f64", Scheme::mls, "avx2", Layout::blocked, Precision::f64, Isa::avx2, Threading::tbb,
                            "MLS-MPM in double, the paper configuration: AVX2+FMA node-as-__m256d, unrolled, blocked with L1 arenas, TBB; factors 4 at a time",
                            &make_instance<BlockedTransfer<Scheme::mls, Node4ArenaKernel<true>, true, double>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
