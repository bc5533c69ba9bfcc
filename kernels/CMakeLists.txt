# mpm_core: storage, registry, scene generation, file formats, system facts. Compiled for
# baseline x86-64; the physics headers in mpm/ are included by variants and compiled with
# their flags (see mpm/target.hpp).
set(MPM_GIT_REV_CPP ${CMAKE_BINARY_DIR}/generated/git_rev.cpp)
add_custom_target(mpm_git_rev
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${MPM_GIT_REV_CPP}
          -P ${CMAKE_SOURCE_DIR}/scripts/cmake/git_rev.cmake
  BYPRODUCTS ${MPM_GIT_REV_CPP}
  COMMENT "Recording the git revision")

add_library(mpm_core STATIC
  src/core/particles.cpp src/core/grid.cpp src/core/registry.cpp src/core/rigid.cpp src/harness/scene.cpp src/harness/compare.cpp
  src/harness/particle_io.cpp src/harness/scene_file.cpp src/harness/sysinfo.cpp src/harness/verify.cpp src/layouts/blocked.cpp src/harness/flop_count.cpp src/harness/hw_flops.cpp src/harness/stats.cpp src/harness/quiet.cpp src/harness/timed_state.cpp src/harness/peak.cpp
  src/harness/peak_sse.cpp src/harness/peak_avx2.cpp src/harness/peak_avx512.cpp src/implicit/solver.cpp
  src/implicit/registry.cpp src/implicit/implicit_blocked.cpp src/implicit/two_level.cpp ${MPM_GIT_REV_CPP})
# All of mpm_core is baseline x86-64; the peak kernels' functions carry a target attribute
# (peak_avx2.cpp, peak_avx512.cpp) and peak.cpp calls each only where the processor has it.
add_dependencies(mpm_core mpm_git_rev)
target_include_directories(mpm_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
string(TOUPPER "${CMAKE_BUILD_TYPE}" _mpm_bt)
string(STRIP "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_mpm_bt}}" _mpm_flags)
target_compile_definitions(mpm_core PRIVATE MPM_BUILD_FLAGS="${_mpm_flags}")
target_link_libraries(mpm_core PUBLIC fmt::fmt TBB::tbb ${SLEEF_LIBRARY} PRIVATE tomlplusplus::tomlplusplus Eigen3::Eigen)
