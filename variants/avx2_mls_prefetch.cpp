// avx2-mls-prefetch: avx2-mls (variants/avx2_mls.cpp) whose P2G asks for the particle fields'
// lines 64 particles ahead (Run8ArenaKernel's Prefetch, kernels/mpm/layouts/blocked_transfer.hpp).
// An experiment beside avx2-mls in one bench run (results/P2G.md, "Prefetching P2G's fields").
#include "mpm/layouts/blocked_transfer.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr int kMinRun = 3;  // as avx2-mls
constexpr VariantInfo kInfo{"avx2-mls-prefetch", Scheme::mls, "avx2", Layout::blocked, Precision::f32, Isa::avx2, Threading::tbb,
                            "avx2-mls whose P2G prefetches the particle fields 64 particles ahead (the blocks of a colour are not adjacent in memory)", &make_instance<BlockedTransfer<Scheme::mls, Run8ArenaKernel<kMinRun, true>, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
