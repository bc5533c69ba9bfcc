// svd_bench's AVX2 kernels: the generic SVD and rotations on F8 (eight floats), D4 (four
// doubles), and two batches of each in flight (X2, matrix_kernels_impl.hpp).
#include "matrix_kernels_impl.hpp"
#include "mpm/simd/simd_d4_ops.hpp"
#include "mpm/simd/simd_f8_ops.hpp"

namespace mpm {
MPM_TARGET_BEGIN
namespace matrix_bench {

template <>
struct LaneIo<F8> {
  static constexpr int lanes = 8;
  static F8 load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, F8 x) { _mm256_storeu_ps(p, x.v); }
};
template <>
struct LaneIo<D4> {
  static constexpr int lanes = 4;
  static D4 load(const double* p) { return _mm256_loadu_pd(p); }
  static void store(double* p, D4 x) { _mm256_storeu_pd(p, x.v); }
};

std::vector<MatrixKernel> kernels() {
  std::vector<MatrixKernel> k;
  add_kernels<F8, false>(k, "f8", Isa::avx2);
  add_fewer_sweeps<F8>(k, "f8", Isa::avx2);
  add_kernels<X2<F8>, false>(k, "f8x2", Isa::avx2);
  add_kernels<D4, true>(k, "d4", Isa::avx2);
  add_kernels<X2<D4>, true>(k, "d4x2", Isa::avx2);
  return k;
}

}  // namespace matrix_bench
MPM_TARGET_END
}  // namespace mpm

std::vector<bench::MatrixKernel> bench::matrix_kernels_avx2() { return mpm::matrix_bench::kernels(); }
