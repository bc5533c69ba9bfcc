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
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(benchmark REQUIRED)
find_package(GTest REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(fmt REQUIRED)
find_library(LIKWID_LIBRARY likwid)
find_path(LIKWID_INCLUDE_DIR likwid-marker.h)

add_subdirectory(kernels)
add_subdirectory(variants)
add_subdirectory(bench)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
