#include "mpm/harness/scene.hpp"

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

}  // namespace mpm
