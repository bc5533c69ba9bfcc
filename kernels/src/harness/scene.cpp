#include "mpm/harness/scene.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>
#include <vector>

#include "mpm/harness/errors.hpp"

namespace mpm {

std::string_view to_string(Arrangement a) {
  switch (a) {
    case Arrangement::lattice: return "lattice";
    case Arrangement::jittered: return "jittered";
    case Arrangement::shuffled: return "shuffled";
  }
  return "?";
}

Arrangement parse_arrangement(std::string_view s) {
  if (s == "lattice") return Arrangement::lattice;
  if (s == "jittered") return Arrangement::jittered;
  if (s == "shuffled") return Arrangement::shuffled;
  throw UsageError("unknown particle arrangement '" + std::string(s) +
                   "'; valid: lattice, jittered, shuffled");
}

namespace {
// splitmix64: a small generator whose sequence is the same on every platform.
struct SplitMix64 {
  std::uint64_t s;
  std::uint64_t next() {
    std::uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  double uniform() { return double(next() >> 11) * 0x1.0p-53; }  // [0, 1)
};
}  // namespace

Particles<double> make_lattice(const LatticeSpec& spec, double dx) {
  const int pa = spec.per_axis;
  std::array<long, 3> count{};
  for (int a = 0; a < 3; ++a) {
    if (spec.cell_hi[a] <= spec.cell_lo[a] || pa < 1)
      throw UsageError("lattice: empty cell range or per_axis < 1");
    count[a] = long(spec.cell_hi[a] - spec.cell_lo[a]) * pa;
  }
  const std::size_t n = std::size_t(count[0]) * count[1] * count[2];
  Particles<double> ps(n);
  const double sub = dx / pa;
  const double volume = dx * dx * dx / (pa * pa * pa);
  const double mass = spec.density * volume;
  const bool jitter = spec.arrangement != Arrangement::lattice;
  SplitMix64 rng{spec.seed};
  std::size_t i = 0;
  for (long gx = 0; gx < count[0]; ++gx)
    for (long gy = 0; gy < count[1]; ++gy)
      for (long gz = 0; gz < count[2]; ++gz, ++i) {
        const long g[3] = {gx, gy, gz};
        for (int a = 0; a < 3; ++a) {
          const double offset = jitter ? rng.uniform() : 0.5;
          ps.x(a)[i] = spec.cell_lo[a] * dx + (double(g[a]) + offset) * sub;
        }
      }
  for (std::size_t p = 0; p < n; ++p) {
    ps.F(0, 0)[p] = ps.F(1, 1)[p] = ps.F(2, 2)[p] = 1.0;
    ps.mass()[p] = mass;
    ps.volume()[p] = volume;
  }
  if (spec.arrangement == Arrangement::shuffled) {
    std::vector<std::size_t> perm(n);
    std::iota(perm.begin(), perm.end(), std::size_t(0));
    for (std::size_t k = n; k > 1; --k) std::swap(perm[k - 1], perm[rng.next() % k]);  // Fisher-Yates
    std::vector<double> tmp(n);
    for (int a = 0; a < 3; ++a) {  // only positions differ between particles
      double* x = ps.x(a);
      for (std::size_t p = 0; p < n; ++p) tmp[p] = x[perm[p]];
      std::copy(tmp.begin(), tmp.end(), x);
    }
  }
  return ps;
}

void randomize_state(Particles<double>& ps, std::uint64_t seed, double v_amp, double c_amp, double f_amp) {
  SplitMix64 rng{seed};
  auto sym = [&](double amp) { return amp * (2.0 * rng.uniform() - 1.0); };
  for (std::size_t i = 0; i < ps.size(); ++i) {
    for (int a = 0; a < 3; ++a) ps.v(a)[i] = sym(v_amp);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        ps.C(r, c)[i] = sym(c_amp);
        ps.F(r, c)[i] = (r == c ? 1.0 : 0.0) + sym(f_amp);
      }
  }
}

SimParams benchmark_params(int cells) {
  SimParams p;
  p.dx = 1.0 / 125.0;
  p.dt = 1e-2;
  p.E = 100.0;
  p.nu = 0.3;
  p.gravity = {0.0, -9.8, 0.0};
  p.effects = {.gravity = true, .boundary = Boundary::none};
  const double extent = (cells + 25) * p.dx;
  p.domain.origin = {0.0, 0.0, 0.0};
  p.domain.size = {extent, extent, extent};
  return p;
}

LatticeSpec benchmark_lattice(int cells, Arrangement arrangement, std::uint64_t seed) {
  if (cells < 1 || cells > 100)
    throw UsageError("--cells must be in 1..100 (the paper's setup is 100), got " + std::to_string(cells));
  LatticeSpec s;
  s.cell_lo = {13, 13, 13};
  s.cell_hi = {13 + cells, 13 + cells, 13 + cells};
  s.per_axis = 2;
  s.density = 400.0;
  s.arrangement = arrangement;
  s.seed = seed;
  return s;
}

SimParams steady_params(int cells) {
  SimParams p = benchmark_params(cells);
  p.dt = 5e-3;
  p.gravity = {0.0, 0.0, 0.0};
  p.effects = {.gravity = false, .boundary = Boundary::none};
  return p;
}

void spin_steady(Particles<double>& ps, const SimParams& params) {
  const std::size_t n = ps.size();
  if (n == 0) return;
  double c[3];
  for (int a = 0; a < 3; ++a) {
    const auto [lo, hi] = std::minmax_element(ps.x(a), ps.x(a) + n);
    c[a] = 0.5 * (*lo + *hi);
  }
  // The rate at which the corners of the paper's 100-cell cube (50 sqrt 2 cells from the axis)
  // move kSteadyCellsPerStep cells per step, whatever the cube's size: 20 steps turn any
  // cube by 0.07 rad (a small cube spun faster would turn so far between resets that linear
  // elasticity, which is not rotation invariant, would blow it apart).
  const double r = 50.0 * std::sqrt(2.0) * params.dx;
  const double w = kSteadyCellsPerStep * params.dx / (params.dt * r);
  // w = (0, w, 0): v = w x (x - c) = (w (z - c_z), 0, -w (x - c_x)); C = grad v.
  for (std::size_t i = 0; i < n; ++i) {
    ps.v(0)[i] = w * (ps.x(2)[i] - c[2]);
    ps.v(1)[i] = 0.0;
    ps.v(2)[i] = -w * (ps.x(0)[i] - c[0]);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) ps.C(a, b)[i] = 0.0;
    ps.C(0, 2)[i] = w;
    ps.C(2, 0)[i] = -w;
  }
}

double max_cells_per_step(const Particles<double>& ps, const SimParams& params) {
  double v2 = 0;
  for (std::size_t i = 0; i < ps.size(); ++i)
    v2 = std::max(v2, ps.v(0)[i] * ps.v(0)[i] + ps.v(1)[i] * ps.v(1)[i] + ps.v(2)[i] * ps.v(2)[i]);
  return std::sqrt(v2) * params.dt / params.dx;
}

}  // namespace mpm
