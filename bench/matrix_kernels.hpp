// The 3x3 matrix kernels of the materials, one function each, for svd_bench (svd_bench.cpp):
// the SVD (svd3), the rotation of the polar decomposition from it (polar), and the
// rotation by Newton's iteration (rotation_of), on every number type the variants use,
// with two independent batches in flight (X2<V>) as a way to hide the SVD's latency chain,
// and Eigen's JacobiSVD<Matrix3f> as the conventional scalar baseline.
//
// A kernel maps n matrices, stored as nine arrays of n numbers (SoA, entry (r, c) at
// in[3 r + c]), to their factors in the same layout: U (9 arrays), V (9), sigma (3) for an
// SVD; R (9) for a rotation. matrix_kernels_{scalar,avx2,avx512}() list them per instruction
// set (matrix_kernels_*.cpp: each file's kernels are a region of its target,
// kernels/mpm/target.hpp).
#pragma once

#include <string>
#include <vector>

#include "mpm/harness/flop_count.hpp"
#include "mpm/types.hpp"

namespace bench {

using mpm::MatrixOp;

// n matrices in float and in double, SoA, and for the warm-started SVD a guess of each one's
// V as a quaternion (w, x, y, z): the previous step's for the step inputs, else the identity;
// and R's (the guesses of rotation_from), the same way.
struct MatrixSet {
  std::size_t n = 0;
  std::vector<float> f[9], qf[4], rf[4];
  std::vector<double> d[9], qd[4], rd[4];
};
// The Jacobi sweeps (svd_warm) or Newton iterations (rotation_warm) the warm-started kernels'
// batches ran, summed over the calls since the last reset: svd_bench credits the kernel with
// the FLOPs of the sweeps it ran.
struct WarmSweeps {
  long sweeps = 0, batches = 0;
};
inline WarmSweeps g_warm_sweeps;
// The outputs (21 arrays: U, V, sigma; a rotation uses the first 9).
struct MatrixOut {
  std::vector<float> f[21];
  std::vector<double> d[21];
  void resize(std::size_t n) {
    for (auto& a : f) a.assign(n, 0.0f);
    for (auto& a : d) a.assign(n, 0.0);
  }
};

struct MatrixKernel {
  std::string name;  // "svd3-f8x2"
  MatrixOp op;
  std::string type;  // f32, f64, f8, f8x2, f16, f16x2, d4, eigen-f32
  mpm::Isa isa;
  bool is_double;
  int lanes;         // matrices per call of the generic code (x2: two batches of lanes / 2)
  void (*run)(const MatrixSet&, MatrixOut&);
  bool judged = true;  // false: its error is measured and shown, not held to the tolerance (fewer sweeps)
  int sweeps = 0;      // svd3's Jacobi sweeps where not the materials' (0)
};

std::vector<MatrixKernel> matrix_kernels_scalar();
std::vector<MatrixKernel> matrix_kernels_avx2();
std::vector<MatrixKernel> matrix_kernels_avx512();

}  // namespace bench
