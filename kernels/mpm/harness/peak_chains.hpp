// The built-in peak kernels, one thread each (kernels/src/harness/peak_*.cpp, each compiled for its
// instruction set): `iters` rounds over independent accumulators; each returns the FLOPs it did.
#pragma once

namespace mpm {
double fma_chain_sse(long iters);
// In the per-target namespaces of their instruction sets (kernels/mpm/target.hpp), which is
// where scripts/check_isa.py expects code for them.
namespace avx2 { double fma_chain_avx2(long iters); }
namespace avx512 { double fma_chain_avx512(long iters); }
}  // namespace mpm
