// The built-in peak benchmark for AVX2 + FMA: 8-wide vfmadd: 12 independent accumulators, so that the
// FMA latency is hidden and the FP ports are saturated. Compiled for baseline x86-64, the function
// with target("avx2,fma"); called only where the processor has it, and timed by the
// baseline-compiled caller (peak.cpp), so that no shared inline code is built for this ISA.
#include <immintrin.h>

#include "mpm/harness/peak_chains.hpp"

namespace mpm::avx2 {

[[gnu::target("avx2,fma")]] double fma_chain_avx2(long iters) {
  constexpr int kAcc = 12;
  __m256 acc[kAcc];
  for (int j = 0; j < kAcc; ++j) acc[j] = _mm256_set1_ps(1.0f + 0.001f * j);
  const __m256 a = _mm256_set1_ps(0.9999999f), b = _mm256_set1_ps(1e-8f);
  for (long i = 0; i < iters; ++i)
#pragma GCC unroll 16
    for (int j = 0; j < kAcc; ++j) acc[j] = _mm256_fmadd_ps(acc[j], a, b);
  __m256 sum = acc[0];
  for (int j = 1; j < kAcc; ++j) sum = _mm256_add_ps(sum, acc[j]);
  volatile float sink = _mm256_cvtss_f32(sum);
  (void)sink;
  return double(iters) * kAcc * 8 * 2;  // FLOPs done
}

}  // namespace mpm::avx2
