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
