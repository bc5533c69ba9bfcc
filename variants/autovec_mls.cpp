// autovec-mls: MLS-MPM (docs/design.md §2; supplement 3.1, the fused Q_p, F_p <- (I + dt C_p) F_p)
// written for the compiler: float SoA, batches of 16 particles in SoA scratch arrays, plain
// loops over the batch that gcc vectorizes across particles for AVX2 + FMA, no intrinsics;
// the node scatter kept scalar (kernels/mpm/layouts/autovec_dense.hpp). Dense grid.
#include "mpm/layouts/autovec_dense.hpp"
#include "mpm/variant.hpp"

namespace {
using namespace mpm;
constexpr VariantInfo kInfo{"autovec-mls", Scheme::mls, "autovec", Layout::dense, Precision::f32, Isa::avx2, Threading::serial,
                            "MLS-MPM, float SoA in batches of 16, compiler-vectorized across particles (AVX2), dense grid",
                            &make_instance<AutovecDense<Scheme::mls>>};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
