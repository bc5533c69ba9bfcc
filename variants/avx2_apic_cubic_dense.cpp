// avx2-apic-cubic-dense: APIC + gradN with cubic B-splines (docs/design.md §8: 64 nodes,
// M_p^-1 = 3 inv_dx^2), AVX2 + FMA intrinsics with a grid node as one __m128 (x, y, z, mass),
// the 4 x 4 x 4 node loop unrolled by hand (simd_node4.hpp at width 4), dense grid, one
// particle at a time: avx2-apic-dense at order 3. (The blocked variants' 6 x 6 x 10 arenas
// are sized for the quadratic stencil.)
#include "mpm/layouts/node4_dense.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-apic-cubic-dense", Scheme::apic, "avx2", Layout::dense, Precision::f32, Isa::avx2, Threading::serial,
                            "APIC + gradN with cubic B-splines, AVX2+FMA node-as-__m128, 64-node loop unrolled, dense grid",
                            &make_instance<Node4Dense<Scheme::apic, true, 3>>, 3};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
