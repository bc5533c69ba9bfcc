// Per-target code regions: how code for AVX2 or AVX-512 lives in a program that must start,
// and run its baseline parts, on any x86-64 (docs/design.md, "Instruction sets").
//
// Every file of the program is compiled for baseline x86-64. Code for a wider instruction
// set is written between MPM_TARGET_BEGIN and MPM_TARGET_END, which open
// `inline namespace MPM_TARGET_NS { ... }` and, around it, `#pragma GCC target(...)` for the
// translation unit's target. The build picks the target per file (variants/CMakeLists.txt,
// mpm_variant()): it defines MPM_TARGET_NS (generic, novec, avx2, avx512) and, for avx2 or
// avx512, MPM_TARGET_AVX2 or MPM_TARGET_AVX512. Two things follow, and together they are the
// guarantee that no instruction beyond the baseline runs before the processor is checked:
//
//  1. Only functions defined inside a region get the wider instruction set. Static
//     initializers (variant registration, GoogleTest's TEST registration, sanitizer
//     constructors), and every inline or template function defined outside a region
//     (std::, testing::, Eigen::, tbb::, our own baseline helpers) are compiled for the
//     baseline in every file, so whichever copy of a vague-linkage function the linker keeps
//     is baseline code.
//  2. Functions inside a region are in the per-target inline namespace, so their mangled
//     names differ per target (mpm::avx2::foo, mpm::avx512::foo) and the linker can never
//     merge an AVX2 copy with a baseline one, while the source spelling stays `mpm::foo`.
//     Region code is entered only through a variant's factory, which the registry calls
//     after mpm::isa_available (kernels/src/core/registry.cpp), or from a test body that has
//     asked it first.
//
// scripts/check_isa.py checks the result on the linked binaries: every function whose
// machine code uses VEX or EVEX instructions must belong to mpm::avx2 or mpm::avx512.
//
// A region must not contain #include of a system or library header (its inline functions
// would be compiled for the target outside our namespace); include them at the top of the
// file. Regions do not nest.
#pragma once

#ifndef MPM_TARGET_NS
#define MPM_TARGET_NS generic
#endif

#if defined(MPM_TARGET_AVX512) || defined(MPM_TARGET_AVX2)
#if !defined(__GNUC__) || defined(__clang__)
#error "per-target regions use GCC's #pragma GCC target; build with GCC (Debian's g++)"
#endif
#endif

#if defined(MPM_TARGET_AVX512)
// The avx512 variants' set: F, VL, DQ, BW, and AVX2 + FMA beneath them.
#define MPM_TARGET_PRAGMA_BEGIN \
  _Pragma("GCC push_options") _Pragma("GCC target(\"avx512f,avx512vl,avx512dq,avx512bw,avx2,fma\")")
#define MPM_TARGET_PRAGMA_END _Pragma("GCC pop_options")
#define MPM_TARGET_HAS_AVX2 1
#define MPM_TARGET_HAS_AVX512 1
#define MPM_TARGET_ATTRIBUTE "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma"
#elif defined(MPM_TARGET_AVX2)
#define MPM_TARGET_PRAGMA_BEGIN _Pragma("GCC push_options") _Pragma("GCC target(\"avx2,fma\")")
#define MPM_TARGET_PRAGMA_END _Pragma("GCC pop_options")
#define MPM_TARGET_HAS_AVX2 1
#define MPM_TARGET_HAS_AVX512 0
#define MPM_TARGET_ATTRIBUTE "avx2,fma"
#else
#define MPM_TARGET_PRAGMA_BEGIN
#define MPM_TARGET_PRAGMA_END
#define MPM_TARGET_HAS_AVX2 0
#define MPM_TARGET_HAS_AVX512 0
#define MPM_TARGET_ATTRIBUTE ""
#endif

// Opens and closes a region inside `namespace mpm { ... }`.
#define MPM_TARGET_BEGIN MPM_TARGET_PRAGMA_BEGIN inline namespace MPM_TARGET_NS {
#define MPM_TARGET_END } MPM_TARGET_PRAGMA_END
