// svd_bench's scalar kernels (baseline x86-64): the generic SVD and rotations on float and
// double, one matrix at a time, and Eigen's JacobiSVD<Matrix3f> (full U and V) as the
// conventional baseline a C++ user would reach for.
#include <Eigen/SVD>

#include "matrix_kernels_impl.hpp"

namespace mpm {
MPM_TARGET_BEGIN
namespace matrix_bench {

template <class S>
struct ScalarIo {
  static constexpr int lanes = 1;
  static S load(const S* p) { return *p; }
  static void store(S* p, S x) { *p = x; }
};
template <>
struct LaneIo<float> : ScalarIo<float> {};
template <>
struct LaneIo<double> : ScalarIo<double> {};

}  // namespace matrix_bench
MPM_TARGET_END
}  // namespace mpm

namespace bench {
namespace {

void eigen_svd(const MatrixSet& m, MatrixOut& o) {
  for (std::size_t i = 0; i < m.n; ++i) {
    Eigen::Matrix3f F;
    for (int e = 0; e < 9; ++e) F(e / 3, e % 3) = m.f[e][i];
    const Eigen::JacobiSVD<Eigen::Matrix3f> svd(F, Eigen::ComputeFullU | Eigen::ComputeFullV);
    for (int e = 0; e < 9; ++e) {
      o.f[e][i] = svd.matrixU()(e / 3, e % 3);
      o.f[9 + e][i] = svd.matrixV()(e / 3, e % 3);
    }
    for (int k = 0; k < 3; ++k) o.f[18 + k][i] = svd.singularValues()(k);
  }
}

}  // namespace

std::vector<MatrixKernel> matrix_kernels_scalar() {
  std::vector<MatrixKernel> k;
  mpm::matrix_bench::add_kernels<float, false>(k, "f32", mpm::Isa::x86_64);
  mpm::matrix_bench::add_kernels<double, true>(k, "f64", mpm::Isa::x86_64);
  // Eigen's U and V are orthogonal but not rotations (det may be -1) and its sigma >= 0:
  // svd_bench checks its reconstruction only.
  k.push_back({"eigen-jacobisvd-f32", MatrixOp::svd, "eigen-f32", mpm::Isa::x86_64, false, 1, &eigen_svd});
  return k;
}

}  // namespace bench
