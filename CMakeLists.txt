cmake_minimum_required(VERSION 3.25)
project(mpm_transfer_bench VERSION 0.1 LANGUAGES CXX)

# Release by default: this is a benchmark suite.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

# The whole program targets baseline x86-64: only the files of a variant that needs an
# instruction set are compiled for it (see variants/CMakeLists.txt), and the registry
# refuses such a variant on a processor without it. Never add -march=native here.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
add_compile_options(-Wall -Wextra -Wno-unknown-pragmas)

option(MPM_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
if(MPM_SANITIZE)
  # Without use-after-scope: its poisoning of every scope's stack arrays in the SIMD loops
  # made the sanitizer build 2-3x slower (one file alone: avx2_mls_fused.cpp 136 s -> 77 s,
  # avx2_mls_cubic_dense.cpp 48 s -> 21 s; the whole build on CI's 2 cores about 1160 s ->
  # 448 s). Overflows of stack arrays are still caught.
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-address-use-after-scope
                      -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

# The material models compiled into every variant's P2G and G2P (docs/design.md §9): each model is
# one more instantiation of every variant's transfer loops (results/NOTES.md measures the
# price in build time and binary size). A scene asking for a model left out is refused with
# the list of those built.
set(MPM_MODELS "linear;corotated;neohookean;fluid;snow;sand" CACHE STRING
    "Material models to compile in (any of: linear corotated neohookean fluid snow sand)")
set(_mpm_all_models linear corotated neohookean fluid snow sand)
set(_mpm_mask 0)
foreach(_m IN LISTS MPM_MODELS)
  list(FIND _mpm_all_models "${_m}" _i)
  if(_i LESS 0)
    message(FATAL_ERROR "MPM_MODELS: unknown model '${_m}'; valid: ${_mpm_all_models}")
  endif()
  math(EXPR _mpm_mask "${_mpm_mask} | (1 << ${_i})")
endforeach()
if(_mpm_mask EQUAL 0)
  message(FATAL_ERROR "MPM_MODELS is empty; give at least one of: ${_mpm_all_models}")
endif()
add_compile_definitions(MPM_MODEL_MASK=${_mpm_mask})
message(STATUS "Material models: ${MPM_MODELS} (mask ${_mpm_mask})")

find_package(benchmark REQUIRED)
find_package(GTest REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(fmt REQUIRED)
# SLEEF: the vectorized log, exp and cbrt of the SIMD number types (mpm/simd/vector_math.hpp).
find_library(SLEEF_LIBRARY sleef)
if(NOT SLEEF_LIBRARY)
  message(FATAL_ERROR "libsleef not found: install Debian's libsleef-dev (scripts/install-deps.sh does)")
endif()
find_library(LIKWID_LIBRARY likwid)
find_path(LIKWID_INCLUDE_DIR likwid-marker.h)

add_subdirectory(kernels)
add_subdirectory(variants)
add_subdirectory(bench)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
