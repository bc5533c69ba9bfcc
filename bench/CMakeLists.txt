add_executable(bench bench.cpp cli.cpp protocol.cpp timed_scene.cpp implicit_timing.cpp report.cpp)
target_link_libraries(bench PRIVATE mpm_variants benchmark::benchmark CLI11::CLI11 TBB::tbb)
# likwid's marker API, so that likwid-perfctr -g FLOPS_SP -m bench ... measures each phase
# on a processor with counters.
if(LIKWID_LIBRARY AND LIKWID_INCLUDE_DIR)
  target_compile_definitions(bench PRIVATE MPM_HAVE_LIKWID LIKWID_PERFMON)
  target_include_directories(bench PRIVATE ${LIKWID_INCLUDE_DIR})
  target_link_libraries(bench PRIVATE ${LIKWID_LIBRARY})
endif()

add_executable(simulate simulate.cpp)
target_link_libraries(simulate PRIVATE mpm_variants CLI11::CLI11 TBB::tbb)

# The finite-difference, symmetry and definiteness checks of implicit MLS-MPM's Hessian action.
add_executable(hessian_check hessian_check.cpp)
target_link_libraries(hessian_check PRIVATE mpm_variants CLI11::CLI11 TBB::tbb)

# The materials' 3x3 SVD and polar rotation alone (svd_bench.cpp). The kernel files are
# compiled as variants are: baseline x86-64, their kernels a region of their target.
add_executable(svd_bench svd_bench.cpp matrix_kernels_scalar.cpp matrix_kernels_avx2.cpp matrix_kernels_avx512.cpp)
set_source_files_properties(matrix_kernels_avx2.cpp PROPERTIES COMPILE_DEFINITIONS "MPM_TARGET_NS=avx2;MPM_TARGET_AVX2")
set_source_files_properties(matrix_kernels_avx512.cpp PROPERTIES COMPILE_DEFINITIONS "MPM_TARGET_NS=avx512;MPM_TARGET_AVX512")
target_link_libraries(svd_bench PRIVATE mpm_variants CLI11::CLI11 Eigen3::Eigen)
