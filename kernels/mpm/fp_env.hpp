// Subnormal numbers flushed to zero while a transfer kernel runs: MXCSR's FTZ (results that
// would be subnormal become 0) and DAZ (subnormal inputs read as 0), for the calling thread,
// restored on exit. Every variant's P2G and G2P run under it (physics/materials/model.hpp's
// with_model for the calling thread, BlockedStateT::for_each_block for each TBB task), the
// references included, so all variants compare in the same arithmetic. Except PolyPIC
// (ref-polypic, scalar-polypic): its per-axis Gram-Schmidt divides by norms of the axis
// weights, and a weight that is subnormal (issue 8's far node, fx = 0.5 + 1 ulp) would
// read as 0 under DAZ on one side of its drop-rule test and not on the other (NaN, seen in
// test_exact_positions); it keeps IEEE arithmetic and its own drop rule.
//
// Why: the Jacobi sweeps of the 3x3 SVD (physics/materials/svd3.hpp) converge
// quadratically, so the off-diagonal entries they leave reach 1e-38 and below within the
// four sweeps, and on this Intel Xeon every AVX operation with a subnormal operand or
// result takes a microcode assist of ~100+ cycles. Measured (results/MATERIALS.md): svd3 on
// F8 473-1317 ns per particle without, 228-273 ns with. A value below FLT_MIN (1.2e-38) is
// far below float's rounding of any quantity the kernels compute (issue 8's node-mass rule
// already treats a subnormal mass as an empty node, which DAZ makes literal).
#pragma once

#include <xmmintrin.h>

namespace mpm {

class FlushSubnormals {
 public:
  FlushSubnormals() : saved_(_mm_getcsr()) { _mm_setcsr(saved_ | kFtz | kDaz); }
  ~FlushSubnormals() { _mm_setcsr(saved_); }
  FlushSubnormals(const FlushSubnormals&) = delete;
  FlushSubnormals& operator=(const FlushSubnormals&) = delete;

 private:
  static constexpr unsigned kFtz = 0x8000, kDaz = 0x0040;
  unsigned saved_;
};

}  // namespace mpm
