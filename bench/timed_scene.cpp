// What bench times: the steady and falling setups (docs/design.md §3), or a scene file; and
// the problem on which a scene's variants are verified before they are timed.
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>

#include "bench.hpp"
#include "mpm/harness/errors.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/scene_file.hpp"

namespace bench {

// The verification problem for a scene: verification_problem()'s small problem (6^3 cells
// of shuffled particles with random v, C, F; its dx, dt, E and nu, so that its 3 steps are
// stable whatever the scene's units) with the scene's material model and keys, gravity on
// or off (along the scene's direction at the problem's 9.8), damping, dispatch and
// colliders, and the scene's boundary (slip where the scene has none, as for the
// benchmark). The colliders move with the body: the scene's particles' bounding box maps
// onto the problem's (centre onto centre, one scale, from the largest extent), and a
// collider's point or centre, radius, half extents and velocity scale with it. Then the
// geometry is kept off the places where a collider's response jumps and float and double
// may rightly disagree (a node at a sphere's centre, whose normal is then rounding; a node
// on a plane, or on a box's faces or the diagonal planes where its normal switches axis):
// each point or centre is moved to the nearest node plus (0.31, 0.17, 0.23) dx, and a
// box's half extents to a whole number of cells plus 0.5, so that no node is nearer than
// 0.14 dx to any of those.
mpm::VerifyProblem verification_for_scene(const mpm::SimParams& scene, const mpm::Particles<double>& ps) {
  mpm::VerifyProblem vp = mpm::verification_problem();
  mpm::SimParams& p = vp.params;
  p.material = scene.material;
  p.effects.gravity = scene.effects.gravity;
  const double g = std::hypot(scene.gravity[0], scene.gravity[1], scene.gravity[2]);
  for (int a = 0; a < 3; ++a) p.gravity[a] = g > 0 ? 9.8 * scene.gravity[a] / g : 0.0;
  p.effects.damping = scene.effects.damping;
  p.effects.lazy = scene.effects.lazy;
  if (scene.effects.boundary != mpm::Boundary::none) p.effects.boundary = scene.effects.boundary;
  const auto box = [](const mpm::Particles<double>& q, std::array<double, 3>& centre) {
    double extent = 0;
    for (int a = 0; a < 3 && q.size() > 0; ++a) {
      const auto [lo, hi] = std::minmax_element(q.x(a), q.x(a) + q.size());
      centre[a] = 0.5 * (*lo + *hi);
      extent = std::max(extent, *hi - *lo);
    }
    return extent;
  };
  std::array<double, 3> from{}, to{};
  const double from_extent = box(ps, from), to_extent = box(vp.particles, to);
  const double scale = from_extent > 0 ? to_extent / from_extent : 1.0;
  p.effects.colliders = scene.effects.colliders;
  constexpr double kOffNode[3] = {0.31, 0.17, 0.23};  // in cells; no sum or difference of two is a whole number
  const double dx = p.dx;
  for (mpm::Collider& c : p.effects.colliders) {
    for (int a = 0; a < 3; ++a) {
      const double mapped = to[a] + (c.center[a] - from[a]) * scale;
      c.center[a] = (std::round(mapped / dx) + kOffNode[a]) * dx;
      c.velocity[a] *= scale;
      c.half[a] = (std::floor(c.half[a] * scale / dx) + 0.5) * dx;
    }
    c.radius *= scale;
  }
  return vp;
}


TimedScene builtin_setup(const Options& o) {
  TimedScene ts;
  const bool falling = o.setup == "falling";
  ts.setup = falling ? Setup::falling : Setup::steady;
  ts.name = falling ? "falling" : "steady";
  ts.params = falling ? mpm::benchmark_params(o.cells) : mpm::steady_params(o.cells);
  ts.lattice = mpm::benchmark_lattice(o.cells, mpm::parse_arrangement(o.arrangement));
  ts.arrangement = o.arrangement;
  ts.cells = o.cells;
  // Falling: 10 steps of dt 1e-2 under gravity move a particle 55 g dt^2 = 6.7 cells, and the
  // samples are whole cycles (its cost grows along one). Steady: 20 steps turn the cube by
  // 0.07 rad (its corners stay 5 cells inside the domain); any stretch of steps is a sample.
  ts.reset_steps = falling ? 10 : 20;
  ts.whole_cycles = falling;
  // Steady: the first 4 steps after a reset are untimed for variants that bin. A reset bins the particles afresh,
  // each block ordered by base node, and the spinning particles lose that order within 3
  // steps (avx2-mls's run-batched G2P: 14.7 ns per particle at the first step, 25 at the
  // third, 27 +- 2 from then on; avx2-mls-node4, which does not use the order, 26 from the
  // first): a long simulation runs in the state after them, not in the one a reset makes.
  ts.settle_steps = falling ? 0 : 4;
  ts.params.effects.lazy = o.lazy_effects;
  return ts;
}

void generate_particles(TimedScene& ts) {
  if (!ts.lattice) return;
  ts.particles = mpm::make_lattice(*ts.lattice, ts.params.dx);
  if (ts.setup == Setup::steady) mpm::spin_steady(ts.particles, ts.params);
}

std::optional<mpm::VerifyProblem> verification_for(const TimedScene& ts) {
  // The falling setup is checked on the verification problem itself (a slip boundary,
  // gravity, linear); the steady one and scene files on it with their material and effects.
  if (ts.setup == Setup::falling && !ts.params.effects.lazy) return std::nullopt;
  return verification_for_scene(ts.params, ts.particles);  // (a setup's particles are not made yet: no colliders to place)
}

// The scene's effects as one CSV field, in the grid update's order: "gravity",
// "damping", each collider "collider:SHAPE" (":sticky" for a sticky one), then
// "boundary:slip|sticky"; joined by '+', "none" for none. The dispatch (compiled or lazy)
// has its own column.
std::string effects_summary(const mpm::EffectSet& e) {
  std::vector<std::string> parts;
  if (e.gravity) parts.push_back("gravity");
  if (e.damping > 0) parts.push_back("damping");
  for (const mpm::Collider& c : e.colliders)
    parts.push_back(fmt::format("collider:{}{}", mpm::to_string(c.shape), c.surface == mpm::Surface::sticky ? ":sticky" : ""));
  if (e.boundary != mpm::Boundary::none) parts.push_back(fmt::format("boundary:{}", mpm::to_string(e.boundary)));
  if (parts.empty()) return "none";
  std::string out = parts.front();
  for (std::size_t i = 1; i < parts.size(); ++i) out += "+" + parts[i];
  return out;
}

// Reads a scene file and its particles, with simulate's checks (particles inside the domain
// and finite; for float variants, values and constants float holds). Throws UsageError
// naming the file, line and key (the scene reader's errors).
TimedScene read_timed_scene(const std::string& file, const std::vector<const mpm::VariantInfo*>& selected) {
  TimedScene ts;
  ts.setup = Setup::file;
  ts.whole_cycles = true;
  ts.reset_steps = 10;
  const mpm::SceneFile sf = mpm::read_scene_file(file);
  ts.params = sf.params;
  ts.name = std::filesystem::path(file).filename().string();
  if (sf.particle_file) {
    ts.particles = mpm::read_particle_csv(*sf.particle_file);
    ts.arrangement = "file";
  } else {
    const mpm::LatticeSpec& l = *sf.lattice;
    ts.particles = mpm::make_lattice(l, ts.params.dx);
    ts.arrangement = std::string(mpm::to_string(l.arrangement));
    const int n = l.cell_hi[0] - l.cell_lo[0];
    if (l.cell_hi[1] - l.cell_lo[1] == n && l.cell_hi[2] - l.cell_lo[2] == n) ts.cells = n;
  }
  const std::string source = sf.particle_file ? sf.particle_file->string() : file + " [particles] lattice";
  if (ts.particles.size() == 0) throw mpm::UsageError(source + ": no particles");
  if (auto bad = mpm::find_bad_particle(ts.particles, ts.params.domain))
    throw mpm::UsageError(fmt::format("{}: particle {} (data row {}): {}", source, bad->index, bad->index + 1, bad->what));
  for (const mpm::VariantInfo* v : selected) {
    if (auto bad = mpm::find_unrepresentable(ts.particles, v->precision))
      throw mpm::UsageError(fmt::format("{}: particle {} (data row {}): {}; variant {} computes in float", source,
                                        bad->index, bad->index + 1, bad->what, v->name));
    if (auto problem = mpm::float_range_problem(ts.params, v->precision))
      throw mpm::UsageError(fmt::format("{}: {}; variant {} computes in float", file, *problem, v->name));
  }
  return ts;
}

}  // namespace bench
