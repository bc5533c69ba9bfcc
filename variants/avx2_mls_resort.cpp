// avx2-mls-resort: avx2-mls (MLS-MPM, docs/design.md §2; supplement 3.1) with the bins rebuilt from scratch
// after every step: a full stable counting sort of all particles by block and base node
// (Rebin::every_step, kernels/src/layouts/blocked.cpp), as every blocked variant did before
// the bins were kept across steps. The rung that shows what the incremental bins of
// avx2-mls save; the transfers are avx2-mls's.
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/simd/simd_run8.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-resort", Scheme::mls, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "avx2-mls with a full re-sort of every particle after every step (the bins not kept across steps)",
                            &make_instance<BlockedTransfer<Scheme::mls, Run8ArenaKernel<3, true>, true, float, Rebin::every_step>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
