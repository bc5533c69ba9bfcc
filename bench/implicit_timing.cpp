// --hvp: implicit MLS-MPM's phases, timed after the explicit ones.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "bench.hpp"
#include "mpm/harness/errors.hpp"
#include "mpm/harness/flop_count.hpp"
#include "mpm/implicit/ops.hpp"
#include "mpm/implicit/solver.hpp"

namespace bench {
namespace {

// The state the implicit_step phase starts from: the benchmark scene with a shear wave on
// top of its velocities, v_x += 0.1 (dx / dt) sin(2 pi (y - y_min) / height), so that Newton
// and CG have work (the scene at rest falls rigidly: its first backward-Euler step is solved
// by v* itself, with no Newton iteration).
mpm::Particles<double> sheared(const mpm::Particles<double>& scene, const mpm::SimParams& params) {
  mpm::Particles<double> ps = scene;
  if (ps.size() == 0) return ps;
  const auto [lo, hi] = std::minmax_element(ps.x(1), ps.x(1) + ps.size());
  const double h = std::max(*hi - *lo, params.dx), amp = 0.1 * params.dx / params.dt;
  for (std::size_t i = 0; i < ps.size(); ++i) ps.v(0)[i] += amp * std::sin(2 * M_PI * (ps.x(1)[i] - *lo) / h);
  return ps;
}

}  // namespace

// --hvp: implicit MLS-MPM (docs/design.md §10) for each timed variant with implicit ops
// (mpm/implicit/ops.hpp), on the same scene, after its explicit phases; two more phases in
// the CSV and the summary:
//   hvp            one Hessian action (Eq. 9-10) at the state after begin_step and a force()
//                  at v*: --hvp-reps applications (each a repetition), ns per particle, useful
//                  FLOPs per particle counted (count_hvp_flops), so GFLOP/s and utilization
//   implicit_step  --implicit-steps backward-Euler steps (mpm/implicit/solver.hpp, default
//                  tolerances) from the sheared scene (above) after one untimed step (the first
//                  touch of the solver's vectors, kept between steps), each a repetition: ns per
//                  particle per step, and Newton and CG iterations per step (CSV columns
//                  newton_per_step, cg_per_step)
// The ops use the threads of --threads where they are threaded (avx2-mls's are; ref-mls's
// are serial, like its explicit transfer).
void time_implicit(const std::vector<const mpm::VariantInfo*>& timed, const mpm::SimParams& params,
                   const mpm::Particles<double>& scene, std::map<std::string, VariantRun>& runs,
                   Samples& samples, const Options& o) {
  const double n = double(scene.size());
  const double flops = mpm::count_hvp_flops(params.material.model);
  const mpm::Particles<double> start = sheared(scene, params);
  fmt::print("\nimplicit MLS-MPM ({} particles, model {}, dt = {:g}): hvp = one Hessian action, {} useful FLOPs per particle;"
             " implicit_step from the sheared scene\n",
             scene.size(), mpm::to_string(params.material.model), params.dt, flops);
  fmt::print("{:<12} {:>14} {:>9} {:>7} {:>16} {:>8} {:>8}\n", "variant", "hvp ns/part", "GFLOP/s", "util", "step ns/part",
             "newton", "cg");
  for (const mpm::VariantInfo* v : timed) {
    if (!mpm::find_implicit(v->name)) continue;
    VariantRun& run = runs.at(v->name);
    auto ops = mpm::make_implicit(v->name);
    ops->set_up(params, scene);
    const std::size_t na = ops->begin_step();
    std::vector<double> vel(ops->node_velocity().begin(), ops->node_velocity().end()), f(3 * na), du(3 * na), out(3 * na);
    ops->force(vel, f);
    for (std::size_t i = 0; i < du.size(); ++i) du[i] = params.dx * 1e-3 * std::sin(0.37 * double(i));
    ops->hessian_action(du, out);  // untimed: first touch of the arrays
    std::vector<double>& t = samples[PhaseKey{v->name, Phase::hvp}];
    for (int r = 0; r < std::max(1, o.hvp_reps); ++r)
      t.push_back(seconds_of([&] { ops->hessian_action(du, out); }) * 1e9 / n);
    run.flops[int(Phase::hvp)] = flops;
    const double hvp_ns = median(t);
    const double gflops = flops / hvp_ns;
    ops->set_up(params, start);
    std::vector<double> step_ns;
    long newton = 0, cg = 0;
    std::string failed;
    mpm::ImplicitWorkspace ws;  // kept between steps, as simulate keeps it
    for (int s = -1; s < std::max(1, o.implicit_steps); ++s) {  // step -1: untimed (first touch of the vectors)
      try {
        mpm::ImplicitStats st;
        const double t = seconds_of([&] { st = mpm::implicit_step(*ops, params, mpm::ImplicitSettings{}, ws); });
        if (s < 0) continue;
        step_ns.push_back(t * 1e9 / n);
        newton += st.newton;
        cg += st.cg;
      } catch (const mpm::SimulationError& e) {
        failed = e.what();
        break;
      }
    }
    const double steps = double(step_ns.size());
    if (!step_ns.empty()) {
      samples[PhaseKey{v->name, Phase::implicit_step}] = step_ns;
      run.newton_per_step = double(newton) / steps;
      run.cg_per_step = double(cg) / steps;
    }
    fmt::print("{:<12} {:>14.1f} {:>9.2f} {:>7} {:>16.1f} {:>8.2f} {:>8.1f}\n", v->name, hvp_ns, gflops,
               run.peak.gflops > 0 ? fmt::format("{:.1f}%", 100 * gflops / run.peak.gflops) : std::string("-"),
               step_ns.empty() ? NAN : median(step_ns), steps > 0 ? run.newton_per_step : NAN,
               steps > 0 ? run.cg_per_step : NAN);
    if (!failed.empty()) fmt::print("{:<12} implicit step failed: {}\n", v->name, failed);
  }
}

}  // namespace bench
