// Particles at, and within a few ulps of, the grid's special points (issue 8), for every
// registered variant against the double-precision reference of its scheme, and a grid node
// whose mass sits at the edge of float's normal range.
//
// What went wrong before: a particle a few float ulps off a cell centre on all three axes
// (fx = 0.5 + e per axis, e ~ 1e-7) gives the far node of each axis the weight e^2 / 2 ~
// 1e-14, so the stencil's corner node gets N_i ~ 1e-39 and the mass m_i ~ 1e-44: a float
// subnormal whose reciprocal 1 / m_i overflows to inf in the grid update, and G2P's
// N_i * inf makes the particle's x infinite. Whether a particle at x = 40.5 dx lands there
// depends on the arithmetic: with FMA contraction fx = fma(x, inv_dx, -base) keeps the
// product's exact value (0.5 + 1.2e-7), without it X = x * inv_dx rounds to 40.5 and fx is
// exactly 0.5 (weight exactly 0, an empty node). The old "nodes and faces" case missed it
// because none of its particles sat near a centre on all three axes at once, and its
// particles shared nodes, whose total mass then hid a tiny contribution.
#include <gtest/gtest.h>

#include <cfloat>
#include <cmath>
#include <random>

#include "mpm/harness/compare.hpp"
#include "mpm/physics/grid_update.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/verify.hpp"
#include "test_util.hpp"

namespace {

class ExactPositions : public testing::TestWithParam<std::string> {};

// Where a particle sits inside its cell, in grid units: on a node, at the cell centre
// (half-way between two nodes: the far weight vanishes there), or half-way between a node
// and a centre (the benchmark lattice's positions).
constexpr double kPoints[] = {0.0, 0.5, 0.25, 0.75};
const char* const kPointNames[] = {"node", "centre", "quarter", "three-quarter"};

// An exact point moved by k ulps: of the double value (how a double code sees it) or of its
// float rounding (the positions a float variant can actually hold).
double perturb(double x, int k, bool in_float) {
  if (in_float) {
    float f = float(x);
    for (int s = 0; s < std::abs(k); ++s) f = std::nextafter(f, k > 0 ? FLT_MAX : -FLT_MAX);
    return double(f);
  }
  for (int s = 0; s < std::abs(k); ++s) x = std::nextafter(x, k > 0 ? DBL_MAX : -DBL_MAX);
  return x;
}

// 0 (exact), then +-1, 2, 3 ulps in double, then in float: 13 perturbations.
struct Perturbation {
  int k;
  bool in_float;
};
std::vector<Perturbation> perturbations() {
  std::vector<Perturbation> p = {{0, false}};
  for (bool f : {false, true})
    for (int k : {1, 2, 3}) {
      p.push_back({k, f});
      p.push_back({-k, f});
    }
  return p;
}

struct Region {
  const char* name;
  double dx;
  int origin_cells;  // the domain's lower corner, in cells
  int size_cells;    // its extent
  int first_cell;    // the first particle's cell, per axis
  int spacing = 5;   // cells between particles (>= 4: no shared node)
};

// Lone particles, one per slot, 5 cells apart so that no two share a node (a shared node's
// total mass would hide a tiny contribution): on the diagonal every axis has the same
// point and perturbation (three tiny weights at once: the corner node), then random mixes.
mpm::Particles<double> special_particles(const Region& r, std::uint64_t seed) {
  constexpr int kSlots = 5;  // per axis
  const auto pert = perturbations();
  std::vector<std::array<double, 3>> xs;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> pick_point(0, 3), pick_pert(0, int(pert.size()) - 1);
  for (int s = 0; s < kSlots * kSlots * kSlots; ++s) {
    const int cell[3] = {r.first_cell + r.spacing * (s % kSlots), r.first_cell + r.spacing * (s / kSlots % kSlots),
                         r.first_cell + r.spacing * (s / (kSlots * kSlots))};
    std::array<double, 3> x;
    const bool diagonal = s < 4 * int(pert.size());
    for (int a = 0; a < 3; ++a) {
      const int pt = diagonal ? s % 4 : pick_point(rng);
      const Perturbation pp = diagonal ? pert[s / 4] : pert[pick_pert(rng)];
      x[a] = perturb((cell[a] + kPoints[pt]) * r.dx, pp.k, pp.in_float);
    }
    xs.push_back(x);
  }
  mpm::Particles<double> ps(xs.size());
  for (std::size_t i = 0; i < xs.size(); ++i)
    for (int a = 0; a < 3; ++a) ps.x(a)[i] = xs[i][a];
  mpm::randomize_state(ps, seed, 0.5, 2.0, 0.05);  // v, C and F != I: every term is live
  for (std::size_t i = 0; i < ps.size(); ++i) {
    ps.volume()[i] = r.dx * r.dx * r.dx / 8;
    ps.mass()[i] = 400 * ps.volume()[i];
  }
  return ps;
}

// Runs the variant `steps` steps, checking after every step that no particle became NaN or
// infinite or left the domain; returns the final state.
mpm::Particles<double> run_checked(const mpm::VariantInfo& v, const mpm::SimParams& p,
                                   const mpm::Particles<double>& ps, int steps, const std::string& what) {
  auto t = mpm::make_variant(v);
  t->set_up(p, ps);
  mpm::Particles<double> out;
  for (int s = 0; s < steps; ++s) {
    t->step();
    t->read_particles(out);
    const auto bad = mpm::find_bad_particle(out, p.domain);
    EXPECT_FALSE(bad) << v.name << ", " << what << ", step " << s + 1 << ": particle " << bad->index << ": "
                      << bad->what;
    if (bad) break;
  }
  return out;
}

// 1. Every special point, exact and +-1..3 ulps in double and in float, near the origin (X
// of a few cells: float's ulp there is 2e-7 cells, so e is smallest and the weights
// tiniest, and the slip band of the lower faces is in the stencils), in the middle of the
// unit domain, and 1000 cells from the origin (ulp 6e-5 cells); dx = 0.008 (x / dx
// inexact, the user's case) and dx = 1/128 (exact); and particles at the first node of a
// block (the blocked variants' 4 x 4 x 8 blocks start at node 0 when the domain starts at 2
// dx): a kernel whose base node is one below the sort's writes before its block's arena. The scene: E 1e4, dt 1e-4,
// gravity, slip boundary, 5 steps. What can go wrong: a subnormal node mass (inf), a
// weight computed from fx outside [0.5, 1.5) with the wrong sign or a base one node off
// (the reference's answer differs), a NaN from 0 * inf. Tolerances: tolerance_for (1e-4
// float, 1e-12 double); 2e-3 for float 1000 cells out (float holds 4-5 digits of fx there,
// see Stability.OffsetDomains); 5e-2 for float APIC + gradN, whose update of F jumps at
// e = 0 (Stability.NodesAndFacesPickTheSameStencil): where float rounds e to zero and
// double does not, or the other way round, F differs by about 1e-3 here.
TEST_P(ExactPositions, SpecialPointsStayFiniteAndAgree) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  const Region regions[] = {{"near the origin, dx 0.008", 0.008, 0, 30, 2},
                            {"middle, dx 0.008", 0.008, 0, 125, 50},
                            {"1000 cells out, dx 0.008", 0.008, 1000, 30, 1003},
                            {"middle, dx 1/128", 1.0 / 128, 0, 128, 50},
                            {"block corners, origin 2 dx", 0.008, 2, 30, 4, 4}};
  for (const Region& r : regions) {
    mpm::SimParams p = mpm::benchmark_params();
    p.dx = r.dx;
    p.dt = 1e-4;
    p.E = 1e4;
    p.nu = 0.3;
    p.gravity = {0, -9.8, 0};
    p.effects = {.gravity = true, .boundary = mpm::Boundary::slip};
    for (int a = 0; a < 3; ++a) {
      p.domain.origin[a] = r.origin_cells * r.dx;
      p.domain.size[a] = r.size_cells * r.dx;
    }
    const mpm::Particles<double> ps = special_particles(r, 17);
    const auto mine = run_checked(*t_info, p, ps, 5, r.name);
    const auto ref = run_checked(mpm::reference_for(*t_info), p, ps, 5, r.name);
    double tol = mpm::tolerance_for(*t_info);
    if (t_info->precision == mpm::Precision::f32) {
      if (r.origin_cells >= 1000) tol = 2e-3;
      // APIC + gradN and PIC, quadratic: the jump at e = 0. Cubic weights are C^2 (the far
      // node's mass ~ e^3, force ~ e^2: its term vanishes with e), so cubic keeps 1e-4
      // (measured 2e-6).
      if (mpm::uses_grad_n(t_info->scheme) && t_info->order == 2) tol = 5e-2;
    }
    const double d = mpm::compare_particles(mine, ref).max();
    EXPECT_LE(d, tol) << r.name;
    RecordProperty(std::string("deviation ") + r.name, std::to_string(d));
  }
}

// 2. A grid node whose mass is near the smallest normal float, and below it. dx = 1/128 so
// that every quantity is exact in binary: a lone particle at X = c + 0.5 + e on each axis
// gives its corner node N_i = (e^2 / 2)^3 exactly.
//  (a) e = 2^-18 (one float ulp at X = 40.5): N_i = 2^-111, and the particle mass
//      t 2^-15 puts the node mass at t FLT_MIN, t = 1/64 .. 8. Below 1/4, 1 / m_i was inf.
//  (b) mass 1, X = 5.5 + e with e = 2^-20 or 2^-21 per axis: the node's total weight N_i
//      itself is 2^-123, 2^-125, 2^-127 (subnormal) or 2^-129 (subnormal).
// What can go wrong: inf or NaN (a reciprocal of a subnormal, 0 * inf), or a node dropped
// that carries real momentum (the reference's answer differs). 3 steps, random v, C, F.
TEST_P(ExactPositions, NodeMassAtTheEdgeOfFloat) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = mpm::benchmark_params();
  p.dx = 1.0 / 128;
  p.dt = 1e-4;
  p.E = 1e4;
  p.effects = {.gravity = true, .boundary = mpm::Boundary::none};
  struct Case {
    double X[3];
    double mass;
    std::string what;
  };
  std::vector<Case> cases;
  const double e18 = std::ldexp(1.0, -18), e20 = std::ldexp(1.0, -20), e21 = std::ldexp(1.0, -21);
  for (int t_exp = -6; t_exp <= 3; ++t_exp)
    cases.push_back({{40.5 + e18, 40.5 + e18, 40.5 + e18}, std::ldexp(1.0, -15 + t_exp),
                     "node mass 2^" + std::to_string(t_exp) + " FLT_MIN"});
  const double es[4][3] = {{e20, e20, e20}, {e20, e20, e21}, {e20, e21, e21}, {e21, e21, e21}};
  for (int c = 0; c < 4; ++c)
    cases.push_back({{5.5 + es[c][0], 5.5 + es[c][1], 5.5 + es[c][2]}, 1.0,
                     "node weight 2^-" + std::to_string(123 + 2 * c)});
  for (const Case& c : cases) {
    mpm::Particles<double> ps(1);
    for (int a = 0; a < 3; ++a) {
      ps.x(a)[0] = c.X[a] * p.dx;
      p.domain.origin[a] = std::max(0.0, std::floor(c.X[a]) - 5) * p.dx;  // a small grid around it
      p.domain.size[a] = 12 * p.dx;
    }
    mpm::randomize_state(ps, 5, 0.5, 2.0, 0.05);
    ps.mass()[0] = c.mass;
    ps.volume()[0] = c.mass / 400;
    const auto mine = run_checked(*t_info, p, ps, 3, c.what);
    const auto ref = run_checked(mpm::reference_for(*t_info), p, ps, 3, c.what);
    EXPECT_LE(mpm::compare_particles(mine, ref).max(), mpm::tolerance_for(*t_info)) << c.what;
  }
}

INSTANTIATE_TEST_SUITE_P(AllVariants, ExactPositions, testing::ValuesIn(mpm_test::all_variant_names()),
                         mpm_test::param_name);

// 3. The grid update's rule itself, in float and double: a node whose mass is below the
// smallest normal number is empty (v = 0), one at or above it is normalized to a finite,
// correct velocity. Before the fix, m = FLT_MIN / 8 gave v = inf (1 / m overflows).
template <class T>
void check_normalize() {
  const T g[3] = {T(0), T(-9.8), T(0)};
  const T dt = T(1e-4), v[3] = {T(0.3), T(-1.7), T(2.5)};
  const T lo = std::numeric_limits<T>::min();
  for (T m : {std::numeric_limits<T>::denorm_min(), lo / T(8), lo / T(2), std::nextafter(lo, T(0)), lo,
              std::nextafter(lo, T(1)), T(2) * lo, T(1024) * lo, T(1)}) {
    T node[4] = {v[0] * m, v[1] * m, v[2] * m, m};
    mpm::normalize_node<mpm::Effects<true, mpm::Boundary::none>>(node, dt, g);
    for (int a = 0; a < 3; ++a) {
      ASSERT_TRUE(std::isfinite(node[a])) << "m = " << m;
      if (m < lo)
        EXPECT_EQ(node[a], T(0)) << "m = " << m << " (subnormal: empty)";
      else
        EXPECT_NEAR(node[a], v[a] + dt * g[a], 1e-6 * std::abs(v[a])) << "m = " << m;
    }
  }
}
TEST(GridUpdate, NodeMassBelowSmallestNormalIsEmpty) {
  check_normalize<float>();
  check_normalize<double>();
}

}  // namespace
