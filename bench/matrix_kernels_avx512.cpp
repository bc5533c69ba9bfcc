// svd_bench's AVX-512 kernels: the generic SVD and rotations on F16 (sixteen floats) and two
// batches of F16 in flight (X2, matrix_kernels_impl.hpp).
#include "matrix_kernels_impl.hpp"
#include "mpm/simd/simd_f16_ops.hpp"

namespace mpm {
MPM_TARGET_BEGIN
namespace matrix_bench {

template <>
struct LaneIo<F16> {
  static constexpr int lanes = 16;
  static F16 load(const float* p) { return _mm512_loadu_ps(p); }
  static void store(float* p, F16 x) { _mm512_storeu_ps(p, x.v); }
};

std::vector<MatrixKernel> kernels() {
  std::vector<MatrixKernel> k;
  add_kernels<F16, false>(k, "f16", Isa::avx512);
  add_fewer_sweeps<F16>(k, "f16", Isa::avx512);
  add_kernels<X2<F16>, false>(k, "f16x2", Isa::avx512);
  return k;
}

}  // namespace matrix_bench
MPM_TARGET_END
}  // namespace mpm

std::vector<bench::MatrixKernel> bench::matrix_kernels_avx512() { return mpm::matrix_bench::kernels(); }
