// The built-in peak kernels, one thread each (kernels/src/peak_*.cpp, each compiled for its
// instruction set): `iters` rounds over independent accumulators; each returns the FLOPs it did.
#pragma once

namespace mpm {
double fma_chain_sse(long iters);
double fma_chain_avx2(long iters);
double fma_chain_avx512(long iters);
}  // namespace mpm
