// The vectorized log, exp and cbrt of the SIMD number types (and, for F8, the compact
// kernel's sin) (simd_f8_ops.hpp,
// simd_f16_ops.hpp, simd_d4_ops.hpp): SLEEF's functions of at most 1.0 ulp error (the
// "_u10" family; SLEEF 3.5, Debian's libsleef-dev, linked by kernels/CMakeLists.txt).
//
// They are declared here rather than through <sleef.h>: that header declares its AVX2 and
// AVX-512 functions only when the translation unit is compiled with -mavx2 or -mavx512f,
// and every file of this program is compiled for baseline x86-64 with the wider sets only
// inside MPM_TARGET regions (target.hpp). Declared inside a region, each prototype carries
// the region's target, so that a call passes __m256 / __m512 in registers, as SLEEF's ABI
// expects, and a call from baseline code does not compile. The functions are SLEEF's
// ISA-specific entry points (no run-time dispatch): only code that runs after the
// registry's processor check (target.hpp) reaches them, and SLEEF's AVX2 entry points need
// exactly AVX2 and FMA, its AVX-512 ones AVX-512F.
#pragma once

#include "mpm/target.hpp"

#if !MPM_TARGET_HAS_AVX2
#error "vector_math.hpp declares AVX2 / AVX-512 functions: include it from avx2 or avx512 code"
#endif

#include <immintrin.h>

MPM_TARGET_PRAGMA_BEGIN
extern "C" {
__m256 Sleef_logf8_u10avx2(__m256);
__m256 Sleef_expf8_u10avx2(__m256);
__m256 Sleef_cbrtf8_u10avx2(__m256);
__m256 Sleef_sinf8_u10avx2(__m256);
__m256d Sleef_logd4_u10avx2(__m256d);
__m256d Sleef_expd4_u10avx2(__m256d);
__m256d Sleef_cbrtd4_u10avx2(__m256d);
#if MPM_TARGET_HAS_AVX512
__m512 Sleef_logf16_u10avx512f(__m512);
__m512 Sleef_expf16_u10avx512f(__m512);
__m512 Sleef_cbrtf16_u10avx512f(__m512);
#endif
}
MPM_TARGET_PRAGMA_END
