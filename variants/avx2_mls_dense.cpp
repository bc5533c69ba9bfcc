// avx2-mls-dense: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// with AVX2 + FMA intrinsics, a grid node as one __m128, the 27-node loop unrolled at
// compile time, dense grid (runtime strides). The rung that isolates hand unrolling
// (compare avx2-mls-dense-loop).
#include "mpm/layouts/node4_dense.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-dense", Scheme::mls, "avx2", Layout::dense, Precision::f32, Isa::avx2, Threading::serial,
                            "MLS-MPM, AVX2+FMA node-as-__m128, 27-node loop unrolled by hand, dense grid", &make_instance<Node4Dense<Scheme::mls, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
