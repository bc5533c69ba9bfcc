// --hvp: implicit MLS-MPM's phases, timed after the explicit ones.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "bench.hpp"
#include "mpm/harness/errors.hpp"
#include "mpm/harness/flop_count.hpp"
#include "mpm/harness/verify.hpp"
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

double rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0, n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    d += (a[i] - b[i]) * (a[i] - b[i]);
    n += b[i] * b[i];
  }
  return n > 0 ? std::sqrt(d / n) : std::sqrt(d);
}

// The tolerances of verify_implicit, for the ops' precision (float, double). Measured on
// the verification problem: float's force and Hessian action within 1.5e-6 of the double
// ones' norm for linear, and one step's velocity change within 5e-7 (newton_tol 1e-6,
// float's CG at 1.2e-4); the tolerances leave a factor 60-2000 for the other models and
// scenes. A solver or ops with a real defect (a missing term, a sign) is off by O(1).
constexpr double kOpsTolerance[2] = {1e-4, 1e-10};  // float, double
constexpr double kStepTolerance[2] = {1e-3, 1e-8};

// Before timing, the variant's implicit ops against ref-mls's (the double reference) on the
// explicit verification's problem (verification_for_scene) with the shear wave: the force at
// v*, one Hessian action, and one backward-Euler step's node velocities, each as the
// relative difference of their norms. Returns what failed, or "" when all agree.
std::string verify_implicit(const char* name, const mpm::SimParams& scene_params, const mpm::Particles<double>& scene) {
  const mpm::VerifyProblem vp = verification_for_scene(scene_params, scene);
  const mpm::Particles<double> ps = sheared(vp.particles, vp.params);
  auto ops = mpm::make_implicit(name), ref = mpm::make_implicit("ref-mls");
  const int prec = ops->epsilon() > 1e-10 ? 0 : 1;
  ops->set_up(vp.params, ps);
  ref->set_up(vp.params, ps);
  const std::size_t na = ops->begin_step();
  if (ref->begin_step() != na) return fmt::format("{} active nodes, the reference {}", na, ref->begin_step());
  const std::size_t n = 3 * na;
  std::vector<double> v(ops->node_velocity().begin(), ops->node_velocity().end()), f(n), fr(n), du(n), h(n), hr(n);
  ops->force(v, f);
  ref->force(v, fr);
  for (std::size_t i = 0; i < n; ++i) du[i] = vp.params.dx * 1e-3 * std::sin(0.37 * double(i));
  ops->hessian_action(du, h);
  ref->hessian_action(du, hr);
  const double ef = rel_diff(f, fr), eh = rel_diff(h, hr);
  if (!(ef <= kOpsTolerance[prec]))
    return fmt::format("force differs from ref-mls's by {:.2e} of its norm (tolerance {:g})", ef, kOpsTolerance[prec]);
  if (!(eh <= kOpsTolerance[prec]))
    return fmt::format("Hessian action differs from ref-mls's by {:.2e} of its norm (tolerance {:g})", eh,
                       kOpsTolerance[prec]);
  // One step from a fresh start: the particles' velocity change against the reference's.
  ops->set_up(vp.params, ps);
  ref->set_up(vp.params, ps);
  mpm::implicit_step(*ops, vp.params, mpm::with_test_control(mpm::ImplicitSettings{}));
  mpm::implicit_step(*ref, vp.params, mpm::ImplicitSettings{});
  mpm::Particles<double> a, b;
  ops->read_particles(a);
  ref->read_particles(b);
  std::vector<double> dva, dvb;
  for (int c = 0; c < 3; ++c)
    for (std::size_t i = 0; i < ps.size(); ++i) {
      dva.push_back(a.v(c)[i] - ps.v(c)[i]);
      dvb.push_back(b.v(c)[i] - ps.v(c)[i]);
    }
  const double es = rel_diff(dva, dvb);
  if (!(es <= kStepTolerance[prec]))
    return fmt::format("one implicit step's velocity change differs from ref-mls's by {:.2e} of its norm (tolerance {:g})",
                       es, kStepTolerance[prec]);
  fmt::print(stderr, "bench: {} implicit ops verified against ref-mls: force {:.1e}, Hessian action {:.1e}, step {:.1e}\n",
             name, ef, eh, es);
  return "";
}

}  // namespace

// --hvp: implicit MLS-MPM (docs/design.md §10) for each timed variant with implicit ops
// (mpm/implicit/ops.hpp), on the same scene, after its explicit phases; two more phases in
// the CSV and the summary:
//   hvp            one Hessian action (Eq. 9-10) at the state after begin_step and a force()
//                  at v*: --hvp-reps applications (each a repetition), ns per particle, useful
//                  FLOPs per particle counted (count_hvp_flops), so GFLOP/s and utilization
// Before timing, verify_implicit checks the variant's ops against ref-mls's; a variant that
// fails it, or whose timed implicit steps fail (SimulationError), is a FAIL: no rows of its
// implicit phases, and bench's exit status 1.
//   implicit_step  --implicit-steps backward-Euler steps (mpm/implicit/solver.hpp, default
//                  tolerances) from the sheared scene (above) after one untimed step (the first
//                  touch of the solver's vectors, kept between steps), each a repetition: ns per
//                  particle per step, and Newton and CG iterations per step (CSV columns
//                  newton_per_step, cg_per_step)
// The ops use the threads of --threads where they are threaded (avx2-mls's are; ref-mls's
// are serial, like its explicit transfer).
bool time_implicit(const std::vector<const mpm::VariantInfo*>& timed, const mpm::SimParams& params,
                   const mpm::Particles<double>& scene, std::map<std::string, VariantRun>& runs,
                   Samples& samples, const Options& o) {
  bool any_failed = false;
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
    try {
      if (const std::string why = verify_implicit(v->name, params, scene); !why.empty()) {
        fmt::print("{:<12} FAIL: implicit ops not verified: {}; not timed\n", v->name, why);
        any_failed = true;
        continue;
      }
    } catch (const mpm::SimulationError& e) {
      fmt::print("{:<12} FAIL: implicit ops not verified: {}; not timed\n", v->name, e.what());
      any_failed = true;
      continue;
    }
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
    if (!failed.empty()) {  // a FAIL: none of the variant's implicit rows
      samples.erase(PhaseKey{v->name, Phase::hvp});
      fmt::print("{:<12} FAIL: implicit step failed: {}; no implicit rows written\n", v->name, failed);
      any_failed = true;
      continue;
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
  }
  return any_failed;
}

}  // namespace bench
