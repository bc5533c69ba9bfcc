include(GoogleTest)

add_executable(mpm_tests
  test_weights.cpp test_conservation.cpp test_agreement.cpp test_io.cpp test_registry.cpp test_flops.cpp
  test_stability.cpp test_exact_positions.cpp test_materials.cpp test_material_variants.cpp test_effects.cpp
  test_rebin.cpp test_implicit.cpp test_materials_avx2.cpp test_materials_avx512.cpp)
# The F8 material tests: AVX2 + FMA in their own per-target namespace (kernels/mpm/target.hpp);
# each test skips itself where the processor lacks them. Kept last in the list above so that
# the linker meets the baseline copy of any shared inline function (GoogleTest's) first.
set_source_files_properties(test_materials_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma"
                            COMPILE_DEFINITIONS "MPM_TARGET_NS=avx2")
# The F16 material tests: the avx512 variants' flags (variants/CMakeLists.txt), likewise skipped
# where the processor lacks AVX-512.
set_source_files_properties(test_materials_avx512.cpp PROPERTIES
                            COMPILE_OPTIONS "-mavx512f;-mavx512vl;-mavx512dq;-mavx512bw;-mavx2;-mfma"
                            COMPILE_DEFINITIONS "MPM_TARGET_NS=avx512")
target_link_libraries(mpm_tests PRIVATE mpm_variants GTest::gtest GTest::gtest_main TBB::tbb)
gtest_discover_tests(mpm_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# Command-line behaviour of bench and simulate (exit codes, messages, nothing half-written)
# and a comparison of simulate's output with an independent Python implementation of DESIGN 2 and 9.
# Debian's python3 first: the plotting test needs its python3-matplotlib (install-deps.sh).
find_program(MPM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT MPM_PYTHON)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  set(MPM_PYTHON ${Python3_EXECUTABLE})
endif()
add_test(NAME cli COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.py
         --bench $<TARGET_FILE:bench> --simulate $<TARGET_FILE:simulate>)
add_test(NAME independent_physics COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_independent.py
         --simulate $<TARGET_FILE:simulate>)
add_test(NAME result_scripts COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_scripts.py --bench $<TARGET_FILE:bench>)
add_test(NAME scenes COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_scenes.py
         --simulate $<TARGET_FILE:simulate> --bench $<TARGET_FILE:bench>)
add_test(NAME reference_model COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_reference_model.py)
add_test(NAME accuracy COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_accuracy.py
         --simulate $<TARGET_FILE:simulate> --bench $<TARGET_FILE:bench>)
add_test(NAME implicit_cli COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_implicit.py
         --simulate $<TARGET_FILE:simulate> --hessian-check $<TARGET_FILE:hessian_check>
         --bench $<TARGET_FILE:bench>)
add_test(NAME accuracy_scripts COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_accuracy_scripts.py)
set_tests_properties(cli implicit_cli independent_physics result_scripts scenes reference_model accuracy_scripts accuracy PROPERTIES TIMEOUT 900)
