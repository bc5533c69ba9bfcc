// avx2-apic-dense: APIC + gradN (docs/design.md §2; f_i = -V_p tau_p gradN_i, F_p <- (I + dt sum v_i gradN_i^T) F_p)
// with AVX2 + FMA intrinsics, a grid node as one __m128, the 27-node loop unrolled at
// compile time, dense grid (runtime strides). The rung that isolates hand unrolling
// (compare avx2-apic-dense-loop).
#include "mpm/layouts/node4_dense.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-apic-dense", Scheme::apic, "avx2", Layout::dense, Precision::f32, Isa::avx2, Threading::serial,
                            "APIC + gradN, AVX2+FMA node-as-__m128, 27-node loop unrolled by hand, dense grid", &make_instance<Node4Dense<Scheme::apic, true>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
