// The built-in peak benchmark for SSE (baseline x86-64): 4-wide multiply, then add (no FMA in the baseline ISA): 12 independent accumulators, so that the
// multiply-add latency is hidden and the FP ports are saturated. Compiled with the ISA's flags
// (kernels/CMakeLists.txt); called only where the processor has it, and timed by the
// baseline-compiled caller (peak.cpp), so that no shared inline code is built for this ISA.
#include <immintrin.h>

#include "mpm/harness/peak_chains.hpp"

namespace mpm {

double fma_chain_sse(long iters) {
  constexpr int kAcc = 12;
  __m128 acc[kAcc];
  for (int j = 0; j < kAcc; ++j) acc[j] = _mm_set1_ps(1.0f + 0.001f * j);
  const __m128 a = _mm_set1_ps(0.9999999f), b = _mm_set1_ps(1e-8f);
  for (long i = 0; i < iters; ++i)
#pragma GCC unroll 16
    for (int j = 0; j < kAcc; ++j) acc[j] = _mm_add_ps(_mm_mul_ps(acc[j], a), b);
  __m128 sum = acc[0];
  for (int j = 1; j < kAcc; ++j) sum = _mm_add_ps(sum, acc[j]);
  volatile float sink = _mm_cvtss_f32(sum);
  (void)sink;
  return double(iters) * kAcc * 4 * 2;  // FLOPs done
}

}  // namespace mpm
