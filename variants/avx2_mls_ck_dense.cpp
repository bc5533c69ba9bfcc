// avx2-mls-ck-dense: the compact-kernel MLS-MPM (CK-MPM, docs/design.md §8 "Compact kernel":
// two grids staggered by half a cell, 2 x 8 nodes, w(d) = 1 - |d| + sin(2 pi |d|) / (2 pi),
// Q_p = (-dt V_p tau_p + m_p B_p) M_p^-1, G2P averaging the grids) with AVX2 + FMA: the
// per-particle work eight particles at once (SLEEF's sin, M_p's inverse, the material), the
// node loops one particle at a time with a node as one __m128, two dense grids
// (kernels/mpm/layouts/f8_dense_ck.hpp). Checked against ref-mls-ck.
#include "mpm/layouts/f8_dense_ck.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"avx2-mls-ck-dense", Scheme::mls, "avx2", Layout::dense, Precision::f32, Isa::avx2,
                            Threading::serial,
                            "CK-MPM (compact kernel, two staggered grids, 16 nodes), AVX2+FMA: per-particle work 8 at a "
                            "time, node-as-__m128 loops, dense grids",
                            &make_instance<F8DenseCompact>, kCompactOrder};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
