#include "mpm/harness/flop_count.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "mpm/physics/compact_kernel.hpp"
#include "mpm/physics/grid_update.hpp"
#include "mpm/physics/polypic.hpp"
#include "mpm/harness/scene.hpp"
#include "mpm/physics/transfer_kernels.hpp"
#include "mpm/physics/implicit/implicit_kernels.hpp"

namespace mpm {

namespace {

std::uint64_t g_flops = 0;

// A double that counts the arithmetic done on it.
struct Counted {
  double v = 0;
  Counted() = default;
  explicit Counted(double x) : v(x) {}
  explicit Counted(int x) : v(x) {}
};
Counted op(double x) {
  ++g_flops;
  return Counted(x);
}
Counted operator+(Counted a, Counted b) { return op(a.v + b.v); }
Counted operator-(Counted a, Counted b) { return op(a.v - b.v); }
Counted operator*(Counted a, Counted b) { return op(a.v * b.v); }
Counted operator/(Counted a, Counted b) { return op(a.v / b.v); }
Counted operator-(Counted a) { return Counted(-a.v); }  // a sign flip, not an operation
Counted& operator+=(Counted& a, Counted b) { return a = a + b; }
// The number_ops.hpp set (the materials' code), under flop_convention(): comparisons,
// select, abs, min and max are free (sign and compare operations, no arithmetic result);
// sqrt, 1/sqrt, log, exp and cbrt count 1 each, like a division.
bool operator<(Counted a, Counted b) { return a.v < b.v; }
bool operator<=(Counted a, Counted b) { return a.v <= b.v; }
bool operator>(Counted a, Counted b) { return a.v > b.v; }
bool operator>=(Counted a, Counted b) { return a.v >= b.v; }
Counted select(bool m, Counted a, Counted b) { return m ? a : b; }
Counted abs_of(Counted x) { return Counted(std::fabs(x.v)); }
Counted max_of(Counted a, Counted b) { return Counted(std::max(a.v, b.v)); }
Counted min_of(Counted a, Counted b) { return Counted(std::min(a.v, b.v)); }
Counted sqrt_of(Counted x) { return op(std::sqrt(x.v)); }
Counted rsqrt_of(Counted x) { return op(1.0 / std::sqrt(x.v)); }
Counted log_of(Counted x) { return op(std::log(x.v)); }
Counted exp_of(Counted x) { return op(std::exp(x.v)); }
Counted cbrt_of(Counted x) { return op(std::cbrt(x.v)); }
Counted sin_of(Counted x) { return op(std::sin(x.v)); }
Counted min_normal(Counted) { return Counted(std::numeric_limits<double>::min()); }
Counted epsilon_of(Counted) { return Counted(std::numeric_limits<double>::epsilon()); }
Counted floor_of(Counted x) { return Counted(std::floor(x.v)); }
Counted rounded(Counted x) { return x; }
int to_int(Counted x) { return int(x.v); }

// A particle in the middle of a cell with a generic state (no zeros to skip: the count does
// not depend on values, but a realistic state keeps it honest).
ParticleState<Counted> sample_particle() {
  ParticleState<Counted> p;
  for (int d = 0; d < 3; ++d) {
    p.x[d] = Counted(0.5 + 0.0013 * d);
    p.v[d] = Counted(0.1 * (d + 1));
  }
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      p.C(r, c) = Counted(0.01 * (r + 2 * c + 1));
      p.F(r, c) = Counted((r == c ? 1.0 : 0.0) + 0.001 * (r - c));
    }
  p.mass = Counted(1e-4);
  p.volume = Counted(6.4e-8);
  return p;
}

template <Scheme S, int Order, Model Md>
FlopCounts count() {
  SimParams params = benchmark_params();
  params.material.model = Md;
  const StepConstants<Counted, Order, Md> k(params);
  FlopCounts f;
  Counted node[4];
  Counted coef[kPolyExtra];  // PolyPIC's higher modes
  for (auto& c : coef) c = Counted(0.01);
  const auto scatter = [&](int, int, int, const Counted dmv[3], Counted dm) {
    for (int r = 0; r < 3; ++r) node[r] += dmv[r];
    node[3] += dm;
  };
  g_flops = 0;
  if constexpr (S == Scheme::polypic)
    p2g_polypic_particle<Order>(sample_particle(), coef, k, scatter);
  else
    p2g_particle<S, Order>(sample_particle(), k, scatter);
  f.p2g = double(g_flops);
  for (auto& n : node) n = Counted(0.25);
  ParticleState<Counted> p = sample_particle();
  g_flops = 0;
  if constexpr (S == Scheme::polypic)
    g2p_polypic_particle<Order>(p, coef, k, [&](int, int, int) { return node; });
  else
    g2p_particle<S, Order>(p, k, [&](int, int, int) { return node; });
  f.g2p = double(g_flops);
  const Counted dt(params.dt), g[3] = {Counted(0.0), Counted(-9.8), Counted(0.0)};
  node[3] = Counted(1.0);
  g_flops = 0;
  normalize_node<Effects<true, Boundary::none>>(node, dt, g);
  f.grid_node = double(g_flops);
  return f;
}

// The compact kernel's MLS P2G and G2P (physics/compact_kernel.hpp): both grids' 8 nodes,
// the weights' sin per axis and grid, M_p and its inverse.
template <Model Md>
FlopCounts count_compact() {
  SimParams params = benchmark_params();
  params.material.model = Md;
  const StepConstants<Counted, 2, Md> k(params);
  FlopCounts f;
  Counted node[4];
  g_flops = 0;
  p2g_compact_particle(sample_particle(), k, [&](int, int, int, int, const Counted dmv[3], Counted dm) {
    for (int r = 0; r < 3; ++r) node[r] += dmv[r];
    node[3] += dm;
  });
  f.p2g = double(g_flops);
  for (auto& n : node) n = Counted(0.25);
  ParticleState<Counted> p = sample_particle();
  g_flops = 0;
  g2p_compact_particle(p, k, [&](int, int, int, int) { return node; });
  f.g2p = double(g_flops);
  f.grid_node = count<Scheme::mls, 2, Md>().grid_node;
  return f;
}

// The Hessian action of implicit MLS-MPM (physics/implicit/implicit_kernels.hpp) on one
// particle: the gather of B, dF, the material's dP (at a point linearized beforehand, not
// counted: force() does that once per Newton iteration), the stress factor and the scatter.
template <Model Md>
double count_hvp() {
  if constexpr (!has_stress_derivative(Md)) {
    return 0.0;
  } else {
    SimParams params = benchmark_params();
    params.material.model = Md;
    const StepConstants<Counted, 2, Md> k(params);
    const ParticleState<Counted> p = sample_particle();
    const Stencil<Counted, 2> s = stencil_at<2>(p.x, k.inv_dx);
    ElasticPoint<Md, Counted> pt;
    pt.make(k.mat, p.F);
    Counted node[3] = {Counted(0.25), Counted(-0.5), Counted(0.125)}, out[3];
    g_flops = 0;
    hessian_particle(
        s, p.F, p.volume, k, pt, [&](const auto&) { return node; },
        [&](const auto&, const Counted v[3]) {
          for (int r = 0; r < 3; ++r) out[r] += v[r];
        });
    return double(g_flops);
  }
}

}  // namespace

const char* to_string(MatrixOp op) {
  switch (op) {
    case MatrixOp::svd: return "svd";
    case MatrixOp::polar_svd: return "polar-svd";
    case MatrixOp::rotation_newton: return "rotation-newton";
    case MatrixOp::svd_warm: return "svd-warm";
    case MatrixOp::rotation_warm: return "rotation-warm";
  }
  return "?";
}

double count_matrix_flops(MatrixOp op, const double F[9], int sweeps, const double* q) {
  Mat3<Counted> A;
  for (int e = 0; e < 9; ++e) A(e / 3, e % 3) = Counted(F[e]);
  g_flops = 0;
  switch (op) {
    case MatrixOp::svd: (void)svd3(A, sweeps > 0 ? sweeps : kSvdSweeps); break;
    case MatrixOp::polar_svd: (void)polar(A); break;
    case MatrixOp::rotation_newton: (void)rotation_of(A); break;
    case MatrixOp::svd_warm: {
      Counted g[4] = {Counted(q ? q[0] : 1.0), Counted(q ? q[1] : 0.0), Counted(q ? q[2] : 0.0), Counted(q ? q[3] : 0.0)};
      (void)svd3_from(A, g, nullptr, sweeps);
      break;
    }
    case MatrixOp::rotation_warm: {
      Counted g[4] = {Counted(q ? q[0] : 1.0), Counted(q ? q[1] : 0.0), Counted(q ? q[2] : 0.0), Counted(q ? q[3] : 0.0)};
      (void)rotation_from(A, g, nullptr, sweeps > 0 ? sweeps : kRotationWarmIterations, /*fall_back=*/false);
      break;
    }
  }
  return double(g_flops);
}

double count_hvp_flops(Model model) {
  double f = 0;
  with_model(model, [&]<Model Md>() { f = count_hvp<Md>(); });
  return f;
}

FlopCounts count_flops(Scheme s, int order, Model model) {
  FlopCounts f;
  // with_model: the model's instantiation, as a variant picks it (a model the build leaves
  // out throws ModelNotBuilt, naming the models it holds).
  with_model(model, [&]<Model Md>() {
    const auto of_order = [&]<int Order>() {
      switch (s) {
        case Scheme::mls: return count<Scheme::mls, Order, Md>();
        case Scheme::apic: return count<Scheme::apic, Order, Md>();
        case Scheme::pic: return count<Scheme::pic, Order, Md>();
        case Scheme::polypic: return count<Scheme::polypic, Order, Md>();
      }
      return FlopCounts{};
    };
    if (order == kCompactOrder) {
      if (s != Scheme::mls) throw std::invalid_argument("count_flops: the compact kernel is built for mls only");
      f = count_compact<Md>();
      return;
    }
    f = order == 3 ? of_order.template operator()<3>() : of_order.template operator()<2>();
  });
  return f;
}

std::string flop_convention() {
  return "useful FLOPs counted by running the reference kernels on a counting type: + - * / = 1, FMA = 2, "
         "sqrt, 1/sqrt, log, exp, cbrt, sin = 1 each; comparisons, select, abs, min, max = 0";
}

}  // namespace mpm
