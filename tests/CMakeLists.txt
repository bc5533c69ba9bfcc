include(GoogleTest)

add_executable(mpm_tests
  test_weights.cpp test_conservation.cpp test_agreement.cpp test_io.cpp test_registry.cpp test_traffic.cpp test_rigid.cpp test_cpic.cpp test_fused.cpp test_carried_stress.cpp test_flops.cpp
  test_stability.cpp test_exact_positions.cpp test_materials.cpp test_material_variants.cpp test_effects.cpp
  test_rebin.cpp test_implicit.cpp test_hw_flops.cpp test_stats.cpp test_quiet.cpp test_timed_state.cpp test_compact.cpp test_materials_avx2.cpp test_materials_avx512.cpp)
# The F8 and F16 material tests: compiled for baseline x86-64 like every file, their checks a
# region for AVX2 + FMA or AVX-512 (kernels/mpm/target.hpp), their TESTs baseline code that
# skip where the processor lacks the instruction set.
set_source_files_properties(test_materials_avx2.cpp PROPERTIES COMPILE_DEFINITIONS "MPM_TARGET_NS=avx2;MPM_TARGET_AVX2")
set_source_files_properties(test_materials_avx512.cpp PROPERTIES COMPILE_DEFINITIONS "MPM_TARGET_NS=avx512;MPM_TARGET_AVX512")
target_link_libraries(mpm_tests PRIVATE mpm_variants GTest::gtest GTest::gtest_main TBB::tbb)
gtest_discover_tests(mpm_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)

# Command-line behaviour of bench and simulate (exit codes, messages, nothing half-written)
# and a comparison of simulate's output with an independent Python implementation of docs/design.md §2 and 9.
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
add_test(NAME scenes COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_scenes.py
         --simulate $<TARGET_FILE:simulate> --bench $<TARGET_FILE:bench>)
add_test(NAME accuracy COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_accuracy.py
         --simulate $<TARGET_FILE:simulate> --bench $<TARGET_FILE:bench>)
add_test(NAME implicit_cli COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_implicit.py
         --simulate $<TARGET_FILE:simulate> --hessian-check $<TARGET_FILE:hessian_check>
         --bench $<TARGET_FILE:bench>)
add_test(NAME svd_bench COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_svd_bench.py
         --svd-bench $<TARGET_FILE:svd_bench>)
set_tests_properties(cli implicit_cli independent_physics scenes accuracy svd_bench PROPERTIES TIMEOUT 900)
# The Python side alone (the result scripts on a tiny real run, the independent Python model,
# the accuracy scripts on a synthetic CSV): in the release suite only, since no C++ of theirs
# differs under the sanitizers (bench's own paths there are the cli tests'), and running them
# twice cost CI about 100 core-seconds.
if(NOT MPM_SANITIZE)
  add_test(NAME result_scripts COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_scripts.py --bench $<TARGET_FILE:bench>)
  add_test(NAME reference_model COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_reference_model.py)
  add_test(NAME accuracy_scripts COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_accuracy_scripts.py)
  set_tests_properties(result_scripts reference_model accuracy_scripts PROPERTIES TIMEOUT 900)
endif()
# These exit 77 when all they ran passed but they left out variants this processor cannot run
# (named on their last line): ctest reports them as skipped, not passed.
set_tests_properties(independent_physics scenes implicit_cli PROPERTIES SKIP_RETURN_CODE 77)
# Under the sanitizers the Python tests know it (MPM_SANITIZE=1): the few that only check
# numerical agreement over long runs, whose code paths the shorter tests already run under
# the sanitizers, are left to the release suite there (each says so where it skips), and
# scenes runs every scene with one variant per code family instead of all six, and
# independent_physics compares a few variants of each layout, precision and instruction set.
if(MPM_SANITIZE)
  set_tests_properties(implicit_cli scenes independent_physics PROPERTIES ENVIRONMENT MPM_SANITIZE=1)
endif()

# Instruction sets (docs/design.md §14). isa_regions: no function outside mpm::avx2 and
# mpm::avx512 of any program uses an instruction beyond x86-64 baseline (objdump; both builds).
# emulated_cpu: the test binary and bench under QEMU emulating a Haswell (no AVX-512) and bare
# x86-64 (no AVX); not in the sanitizer build, whose shadow memory QEMU cannot map.
# Both run in the release build only: the release binaries are the ones users run, and
# objdump of the sanitizer build's instrumented binaries alone took 155 s of CI's 2 cores.
if(NOT MPM_SANITIZE)
  add_test(NAME isa_regions COMMAND ${MPM_PYTHON} ${PROJECT_SOURCE_DIR}/scripts/check_isa.py
           $<TARGET_FILE:mpm_tests> $<TARGET_FILE:bench> $<TARGET_FILE:simulate> $<TARGET_FILE:hessian_check>
           $<TARGET_FILE:svd_bench>)
  set_tests_properties(isa_regions PROPERTIES TIMEOUT 600)
  add_test(NAME emulated_cpu COMMAND ${MPM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_emulated_cpu.py
           --tests $<TARGET_FILE:mpm_tests> --bench $<TARGET_FILE:bench>)
  # COST: start it first, so that its minutes under emulation overlap the other tests.
  set_tests_properties(emulated_cpu PROPERTIES TIMEOUT 1200 SKIP_RETURN_CODE 77 COST 10000)
endif()
