// The built-in peak benchmark for AVX-512: 16-wide vfmadd: 16 independent accumulators, so that the
// FMA latency is hidden and the FP ports are saturated. Compiled for baseline x86-64, the function
// with target("avx512f,avx2,fma"); called only where the processor has it, and timed by the
// baseline-compiled caller (peak.cpp), so that no shared inline code is built for this ISA.
#include <immintrin.h>

#include "mpm/harness/peak_chains.hpp"

namespace mpm::avx512 {

[[gnu::target("avx512f,avx2,fma")]] double fma_chain_avx512(long iters) {
  constexpr int kAcc = 16;
  __m512 acc[kAcc];
  for (int j = 0; j < kAcc; ++j) acc[j] = _mm512_set1_ps(1.0f + 0.001f * j);
  const __m512 a = _mm512_set1_ps(0.9999999f), b = _mm512_set1_ps(1e-8f);
  for (long i = 0; i < iters; ++i)
#pragma GCC unroll 16
    for (int j = 0; j < kAcc; ++j) acc[j] = _mm512_fmadd_ps(acc[j], a, b);
  __m512 sum = acc[0];
  for (int j = 1; j < kAcc; ++j) sum = _mm512_add_ps(sum, acc[j]);
  volatile float sink = _mm512_cvtss_f32(sum);
  (void)sink;
  return double(iters) * kAcc * 16 * 2;  // FLOPs done
}

}  // namespace mpm::avx512
