// Per-target namespace for code that is compiled with different instruction sets.
//
// Every header of kernels/ that holds executable code (loops, inline functions) wraps it in
// `namespace mpm { inline namespace MPM_TARGET_NS { ... } }`. The build defines
// MPM_TARGET_NS per translation unit (variants/CMakeLists.txt): `generic`, `novec`, `avx2`,
// and so on. Without it, an inline function compiled with -mavx2 in one file and without it
// in another would be one weak symbol, the linker would keep either copy, and a baseline
// caller could end up running AVX2 code on a processor that lacks it. Inline namespaces keep
// the source spelling `mpm::foo` while the mangled names differ per target.
#pragma once

#ifndef MPM_TARGET_NS
#define MPM_TARGET_NS generic
#endif
