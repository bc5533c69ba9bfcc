// The generic loops of the matrix kernels (matrix_kernels.hpp), included by each
// instruction set's file inside its region: load a batch of lanes, run svd3 / polar /
// rotation_of on it, store the factors. Also X2<V>, two values of a number type V as one
// number (every operation of number_ops.hpp done on both), so that the generic SVD runs two
// independent batches in one instruction stream: the second batch's operations fill the
// first one's latency gaps.
#pragma once

#include <type_traits>

#include "matrix_kernels.hpp"
#include "mpm/math.hpp"
#include "mpm/number_ops.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/target.hpp"

// Region code (kernels/mpm/target.hpp): mpm::<target>::matrix_bench in each including file.
namespace mpm {
MPM_TARGET_BEGIN
namespace matrix_bench {

using bench::MatrixKernel;
using bench::MatrixOut;
using bench::MatrixSet;

// Lane access of a number type: load / store `lanes` consecutive numbers. Specialized per
// type in each file.
template <class V>
struct LaneIo;

template <class V>
struct X2 {
  V a, b;
  X2() = default;
  X2(V x, V y) : a(x), b(y) {}
  explicit X2(double x) : a(x), b(x) {}
  explicit X2(int x) : a(x), b(x) {}
  explicit X2(float x) : a(x), b(x) {}
};
template <class M>
struct M2 {
  M a, b;
};
#define MPM_X2_BINARY(op)                                                                    \
  template <class V>                                                                         \
  [[gnu::always_inline]] inline X2<V> operator op(X2<V> x, X2<V> y) {                        \
    return {x.a op y.a, x.b op y.b};                                                         \
  }
MPM_X2_BINARY(+)
MPM_X2_BINARY(-)
MPM_X2_BINARY(*)
MPM_X2_BINARY(/)
#undef MPM_X2_BINARY
#define MPM_X2_COMPARE(op)                                                                   \
  template <class V>                                                                         \
  [[gnu::always_inline]] inline auto operator op(X2<V> x, X2<V> y) {                         \
    return M2<decltype(x.a op y.a)>{x.a op y.a, x.b op y.b};                                 \
  }
MPM_X2_COMPARE(<)
MPM_X2_COMPARE(<=)
MPM_X2_COMPARE(>)
MPM_X2_COMPARE(>=)
#undef MPM_X2_COMPARE
#define MPM_X2_UNARY(fn)                                                                     \
  template <class V>                                                                         \
  [[gnu::always_inline]] inline X2<V> fn(X2<V> x) {                                          \
    using mpm::fn;                                                                           \
    return {fn(x.a), fn(x.b)};                                                               \
  }
MPM_X2_UNARY(abs_of)
MPM_X2_UNARY(sqrt_of)
MPM_X2_UNARY(rsqrt_of)
MPM_X2_UNARY(log_of)
MPM_X2_UNARY(exp_of)
MPM_X2_UNARY(cbrt_of)
MPM_X2_UNARY(min_normal)
MPM_X2_UNARY(epsilon_of)
#undef MPM_X2_UNARY
template <class V>
[[gnu::always_inline]] inline X2<V> operator-(X2<V> x) {
  return {-x.a, -x.b};
}
template <class V>
[[gnu::always_inline]] inline X2<V> max_of(X2<V> x, X2<V> y) {
  using mpm::max_of;
  return {max_of(x.a, y.a), max_of(x.b, y.b)};
}
template <class V>
[[gnu::always_inline]] inline X2<V> min_of(X2<V> x, X2<V> y) {
  using mpm::min_of;
  return {min_of(x.a, y.a), min_of(x.b, y.b)};
}
template <class M, class V>
[[gnu::always_inline]] inline X2<V> select(M2<M> m, X2<V> x, X2<V> y) {
  using mpm::select;
  return {select(m.a, x.a, y.a), select(m.b, x.b, y.b)};
}
template <class M>
[[gnu::always_inline]] inline bool any_lane(M2<M> m) {
  using mpm::any_lane;
  return any_lane(m.a) || any_lane(m.b);
}

template <class V>
struct LaneIo<X2<V>> {
  static constexpr int lanes = 2 * LaneIo<V>::lanes;
  template <class S>
  static X2<V> load(const S* p) {
    return {LaneIo<V>::load(p), LaneIo<V>::load(p + LaneIo<V>::lanes)};
  }
  template <class S>
  static void store(S* p, X2<V> x) {
    LaneIo<V>::store(p, x.a);
    LaneIo<V>::store(p + LaneIo<V>::lanes, x.b);
  }
};

// n is a multiple of every type's lanes (svd_bench rounds it up to 64). Sweeps: svd3's
// Jacobi sweeps (the materials use kSvdSweeps). svd_warm starts from the guesses `warm`
// (svd3_from) and counts its batches' sweeps in g_warm_sweeps; rotation_warm the same with the
// guesses of R (rotation_from) and its iterations.
template <class V, MatrixOp Op, int Sweeps = kSvdSweeps, class S>
void run_matrix_op(const std::vector<S> (&in)[9], const std::vector<S> (&warm)[4], std::vector<S> (&out)[21], std::size_t n) {
  using Io = LaneIo<V>;
  for (std::size_t i = 0; i < n; i += Io::lanes) {
    mpm::Mat3<V> F;
    for (int e = 0; e < 9; ++e) F(e / 3, e % 3) = Io::load(in[e].data() + i);
    if constexpr (Op == MatrixOp::svd || Op == MatrixOp::svd_warm) {
      mpm::Svd3<V> d;
      if constexpr (Op == MatrixOp::svd) {
        d = mpm::svd3(F, Sweeps);
      } else {
        V q[4];
        for (int e = 0; e < 4; ++e) q[e] = Io::load(warm[e].data() + i);
        int sweeps = 0;
        d = mpm::svd3_from(F, q, &sweeps);
        bench::g_warm_sweeps.sweeps += sweeps;
        ++bench::g_warm_sweeps.batches;
      }
      for (int e = 0; e < 9; ++e) {
        Io::store(out[e].data() + i, d.U(e / 3, e % 3));
        Io::store(out[9 + e].data() + i, d.V(e / 3, e % 3));
      }
      for (int k = 0; k < 3; ++k) Io::store(out[18 + k].data() + i, d.sigma[k]);
    } else if constexpr (Op == MatrixOp::rotation_warm) {
      V q[4];
      for (int e = 0; e < 4; ++e) q[e] = Io::load(warm[e].data() + i);
      int iterations = 0;
      const mpm::Mat3<V> R = mpm::rotation_from(F, q, &iterations);
      bench::g_warm_sweeps.sweeps += iterations;
      ++bench::g_warm_sweeps.batches;
      for (int e = 0; e < 9; ++e) Io::store(out[e].data() + i, R(e / 3, e % 3));
    } else {
      const mpm::Mat3<V> R = Op == MatrixOp::polar_svd ? mpm::polar(F).R : mpm::rotation_of(F);
      for (int e = 0; e < 9; ++e) Io::store(out[e].data() + i, R(e / 3, e % 3));
    }
  }
}

template <class V, MatrixOp Op, int Sweeps = kSvdSweeps>
void run_float(const MatrixSet& m, MatrixOut& o) {
  run_matrix_op<V, Op, Sweeps>(m.f, Op == MatrixOp::rotation_warm ? m.rf : m.qf, o.f, m.n);
}
template <class V, MatrixOp Op, int Sweeps = kSvdSweeps>
void run_double(const MatrixSet& m, MatrixOut& o) {
  run_matrix_op<V, Op, Sweeps>(m.d, Op == MatrixOp::rotation_warm ? m.rd : m.qd, o.d, m.n);
}

// The SVD with fewer Jacobi sweeps than the materials use ("svd3-3sweeps-f8"): what it
// would save, and its error (measured and shown, not held to the tolerance: judged = false).
template <class V>
void add_fewer_sweeps(std::vector<MatrixKernel>& k, const std::string& type, Isa isa) {
  k.push_back({"svd3-3sweeps-" + type, MatrixOp::svd, type, isa, false, LaneIo<V>::lanes, &run_float<V, MatrixOp::svd, 3>, false, 3});
  k.push_back({"svd3-2sweeps-" + type, MatrixOp::svd, type, isa, false, LaneIo<V>::lanes, &run_float<V, MatrixOp::svd, 2>, false, 2});
}

// The ops of one number type, named "<op>-<type>".
template <class V, bool Double>
void add_kernels(std::vector<MatrixKernel>& k, const std::string& type, mpm::Isa isa) {
  const auto run = [](auto op) {
    constexpr MatrixOp o = decltype(op)::value;
    if constexpr (Double)
      return &run_double<V, o>;
    else
      return &run_float<V, o>;
  };
  using Svd = std::integral_constant<MatrixOp, MatrixOp::svd>;
  using Polar = std::integral_constant<MatrixOp, MatrixOp::polar_svd>;
  using Newton = std::integral_constant<MatrixOp, MatrixOp::rotation_newton>;
  using Warm = std::integral_constant<MatrixOp, MatrixOp::svd_warm>;
  using RotationWarm = std::integral_constant<MatrixOp, MatrixOp::rotation_warm>;
  k.push_back({"svd3-" + type, MatrixOp::svd, type, isa, Double, LaneIo<V>::lanes, run(Svd{})});
  k.push_back({"svd3-warm-" + type, MatrixOp::svd_warm, type, isa, Double, LaneIo<V>::lanes, run(Warm{})});
  k.push_back({"polar-svd-" + type, MatrixOp::polar_svd, type, isa, Double, LaneIo<V>::lanes, run(Polar{})});
  k.push_back({"rotation-newton-" + type, MatrixOp::rotation_newton, type, isa, Double, LaneIo<V>::lanes,
               run(Newton{})});
  k.push_back({"rotation-warm-" + type, MatrixOp::rotation_warm, type, isa, Double, LaneIo<V>::lanes,
               run(RotationWarm{})});
}

}  // namespace matrix_bench
MPM_TARGET_END
}  // namespace mpm
