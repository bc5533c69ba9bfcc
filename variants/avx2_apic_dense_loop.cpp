// avx2-apic-dense-loop: APIC + gradN (docs/design.md §2; f_i = -V_p tau_p gradN_i, F_p <- (I + dt sum v_i gradN_i^T) F_p)
// with AVX2 + FMA intrinsics, a grid node as one __m128 (x, y, z, mass), the 27-node loop
// kept a loop (#pragma GCC unroll 1), particles as float SoA in input order, dense grid.
// The first SIMD rung: what vectorizing across x, y, z, mass buys over scalar-apic.
#include "mpm/layouts/node4_dense.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-apic-dense-loop", Scheme::apic, "avx2", Layout::dense, Precision::f32, Isa::avx2, Threading::serial,
                            "APIC + gradN, AVX2+FMA node-as-__m128, 27-node loop kept a loop, dense grid", &make_instance<Node4Dense<Scheme::apic, false>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
