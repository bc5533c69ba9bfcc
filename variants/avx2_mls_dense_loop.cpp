// avx2-mls-dense-loop: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// with AVX2 + FMA intrinsics, a grid node as one __m128 (x, y, z, mass), the 27-node loop
// kept a loop (#pragma GCC unroll 1), particles as float SoA in input order, dense grid.
// The first SIMD rung: what vectorizing across x, y, z, mass buys over scalar-mls.
#include "mpm/layouts/node4_dense.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-dense-loop", Scheme::mls, "avx2", Layout::dense, Precision::f32, Isa::avx2, Threading::serial,
                            "MLS-MPM, AVX2+FMA node-as-__m128, 27-node loop kept a loop, dense grid", &make_instance<Node4Dense<Scheme::mls, false>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
