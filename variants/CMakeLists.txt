# Every variant is one file here. To add one: write the file (it registers itself, see
# README "Adding a variant") and add one mpm_variant() line below naming its instruction
# set. Every file, this one's too, is compiled for baseline x86-64; the instruction set
# applies only to the code between MPM_TARGET_BEGIN and MPM_TARGET_END (kernels/mpm/target.hpp:
# #pragma GCC target around the per-target namespace), so that the file's registration,
# static initializers and library templates stay baseline code. The registry refuses the
# variant on a processor that lacks the instruction set.
#
#   x86-64   baseline code generation (SSE2), the compiler's own vectorization
#   novec    baseline, auto-vectorization off (the scalar rung of the ladder)
#   avx2     regions for AVX2 + FMA              (what -mavx2 -mfma would give)
#   avx512   regions for AVX-512 F, VL, DQ, BW   (-mavx512f -mavx512vl -mavx512dq -mavx512bw -mavx2 -mfma)
add_library(mpm_variants OBJECT)
target_link_libraries(mpm_variants PUBLIC mpm_core TBB::tbb Eigen3::Eigen)

# Compile options of the whole file (none widens the instruction set), the definitions that
# select its regions' target, and the flags recorded in the CSV's metadata (what the
# regions are compiled as).
set(MPM_ISA_FLAGS_x86-64 "")
set(MPM_ISA_FLAGS_novec -fno-tree-vectorize -fno-tree-slp-vectorize)
set(MPM_ISA_FLAGS_avx2 "")
set(MPM_ISA_FLAGS_avx512 "")
set(MPM_ISA_DEFS_x86-64 "")
set(MPM_ISA_DEFS_novec "")
set(MPM_ISA_DEFS_avx2 MPM_TARGET_AVX2)
set(MPM_ISA_DEFS_avx512 MPM_TARGET_AVX512)
set(MPM_ISA_RECORD_x86-64 "")
set(MPM_ISA_RECORD_novec "-fno-tree-vectorize -fno-tree-slp-vectorize")
set(MPM_ISA_RECORD_avx2 "target(avx2,fma)")
set(MPM_ISA_RECORD_avx512 "target(avx512f,avx512vl,avx512dq,avx512bw,avx2,fma)")
set(MPM_ISA_NS_x86-64 generic)
set(MPM_ISA_NS_novec novec)
set(MPM_ISA_NS_avx2 avx2)
set(MPM_ISA_NS_avx512 avx512)

function(mpm_variant file isa)
  if(NOT DEFINED MPM_ISA_NS_${isa})
    message(FATAL_ERROR "mpm_variant(${file}): unknown instruction set '${isa}'; valid: x86-64 novec avx2 avx512")
  endif()
  target_sources(mpm_variants PRIVATE ${file})
  set_source_files_properties(${file} PROPERTIES
    COMPILE_OPTIONS "${MPM_ISA_FLAGS_${isa}}"
    COMPILE_DEFINITIONS "MPM_TARGET_NS=${MPM_ISA_NS_${isa}};${MPM_ISA_DEFS_${isa}};MPM_VARIANT_FLAGS=\"${MPM_ISA_RECORD_${isa}}\"")
endfunction()

mpm_variant(ref_mls.cpp       x86-64)
mpm_variant(implicit_ref_mls.cpp x86-64)  # implicit ops of ref-mls (mpm/implicit/ops.hpp)
mpm_variant(ref_apic.cpp      x86-64)
mpm_variant(scalar_mls.cpp    novec)
mpm_variant(scalar_apic.cpp   novec)
mpm_variant(baseline_apic.cpp avx2)
mpm_variant(avx2_mls_dense_loop.cpp  avx2)
mpm_variant(avx2_apic_dense_loop.cpp avx2)
mpm_variant(avx2_mls_dense.cpp       avx2)
mpm_variant(avx2_apic_dense.cpp      avx2)
mpm_variant(avx2_mls_loop.cpp        avx2)
mpm_variant(avx2_apic_loop.cpp       avx2)
mpm_variant(avx2_mls.cpp             avx2)
mpm_variant(avx2_mls_resort.cpp      avx2)
mpm_variant(avx2_mls_fused.cpp       avx2)
mpm_variant(avx2_mls_node4.cpp       avx2)
mpm_variant(implicit_avx2_mls.cpp    avx2)  # implicit ops of avx2-mls (mpm/implicit/ops.hpp)
mpm_variant(avx2_apic.cpp            avx2)
mpm_variant(avx512_mls.cpp           avx512)
mpm_variant(avx512_mls_node3.cpp     avx512)
mpm_variant(avx512_apic.cpp          avx512)
mpm_variant(autovec_mls.cpp          avx2)
mpm_variant(autovec_apic.cpp         avx2)
mpm_variant(avx2_mls_nobatch.cpp     avx2)
mpm_variant(avx2_apic_nobatch.cpp    avx2)
# The accuracy knobs (docs/design.md §8): schemes pic and polypic, cubic B-splines.
mpm_variant(ref_pic.cpp              x86-64)
mpm_variant(ref_polypic.cpp          x86-64)
mpm_variant(ref_mls_cubic.cpp        x86-64)
mpm_variant(ref_apic_cubic.cpp       x86-64)
mpm_variant(scalar_polypic.cpp       novec)
mpm_variant(avx2_pic.cpp             avx2)
mpm_variant(avx2_mls_cubic_dense.cpp  avx2)
mpm_variant(avx2_apic_cubic_dense.cpp avx2)
# The compact kernel of CK-MPM (docs/design.md §8): two staggered grids, 2 x 8 nodes.
mpm_variant(ref_mls_ck.cpp           x86-64)
mpm_variant(avx2_mls_ck_dense.cpp    avx2)
# Precision (docs/design.md §8): the paper configuration in double, a node of 4 doubles as one __m256d.
mpm_variant(avx2_mls_f64.cpp          avx2)
mpm_variant(avx2_apic_f64.cpp         avx2)
