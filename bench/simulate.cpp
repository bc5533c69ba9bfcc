// simulate: runs one variant on a scene file (docs/design.md §6) and writes the particles.
//
//   simulate SCENE.toml --variant=NAME [--steps=N] [--dt=DT] --out=FILE.csv
//            [--every=K --frames=DIR [--format=csv|ply|vtk]] [--threads=N] [--report=FILE.json]
//
// --frames writes every K-th step as DIR/frame_NNNNNN.EXT: the particle CSV (the default),
// or binary PLY or legacy VTK that ParaView and Blender open directly
// (mpm/harness/particle_io.hpp, write_particle_frame).
//
// --report writes, after a successful run, a JSON object with the run's facts and the time
// of its steps alone (each transfer->step() timed with steady_clock; set-up, the per-step
// check and file output are not counted), with the metadata bench records (sysinfo.hpp).
//
// Exit status: 0 done, 1 the simulation failed (NaN, infinity or a particle leaving the
// domain: the message names step, particle and value), 2 bad input (flags, scene file,
// particle file, unknown variant). On failure nothing is written to --out.
//
// [time] integrator = "implicit" (docs/design.md §10-11) runs backward Euler through the variant's
// implicit ops (mpm/implicit/ops.hpp; a variant without them is exit 2, naming those that
// have them) and the shared Newton-CG solver (mpm/implicit/solver.hpp); a Newton or CG that
// does not converge is exit 1 with the step, iteration and residual. --report then also
// records the Newton and CG iterations.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>
#include <vector>

#include "mpm/harness/errors.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/scene.hpp"
#include "mpm/harness/scene_file.hpp"
#include "mpm/harness/sysinfo.hpp"
#include "mpm/implicit/ops.hpp"
#include "mpm/implicit/solver.hpp"
#include "mpm/harness/stats.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/transfer.hpp"

namespace {

struct Options {
  std::string scene;
  std::string variant = "ref-mls";
  std::optional<int> steps;
  std::optional<double> dt;
  std::string out;
  int every = 0;
  std::string frames;
  std::string format;  // of the frames: csv (default), ply, vtk
  int threads = 0;
  std::string report;
  std::string bodies;  // --bodies: the free rigid bodies per step (CSV)
  bool quiet = false;
};

// A JSON string literal.
std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (unsigned char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += char(c);
    } else if (c < 0x20) {
      out += fmt::format("\\u{:04x}", unsigned(c));
    } else {
      out += char(c);
    }
  }
  return out + "\"";
}

// A JSON number in shortest round-trip form, or null where there is none (no steps).
std::string json_number(double x) { return std::isfinite(x) ? fmt::format("{}", x) : "null"; }

using mpm::median;

// The implicit solver's work, summed over the steps.
struct ImplicitTotals {
  std::vector<mpm::ImplicitStats> steps;  // each step's, for --report and the warnings
  long sum(int mpm::ImplicitStats::*field) const {
    long k = 0;
    for (const auto& s : steps) k += s.*field;
    return k;
  }
  int floor_stops() const {
    int k = 0;
    for (const auto& s : steps) k += s.stop == mpm::NewtonStop::rounding_floor;
    return k;
  }
  double worst_residual() const {
    double w = 0;
    for (const auto& s : steps) w = std::max(w, s.residual);
    return w;
  }
};

void write_report(const std::string& file, const mpm::VariantInfo& info, const Options& o, std::size_t particles,
                  int steps, double dt, const std::vector<double>& step_s, const std::string& date,
                  const mpm::SimParams& params, const mpm::GridPathCounts& tiles, const ImplicitTotals* imp,
                  const mpm::ImplicitSettings* settings) {
  double wall = 0;
  std::vector<double> per_particle;
  for (double s : step_s) {  // the wall time of each transfer->step()
    wall += s;
    per_particle.push_back(particles > 0 ? s * 1e9 / double(particles) : NAN);
  }
  const double min = per_particle.empty() ? NAN : *std::min_element(per_particle.begin(), per_particle.end());
  const int threads = info.threading == mpm::Threading::serial ? 1 : o.threads > 0 ? o.threads : tbb::info::default_concurrency();
  const std::string flags = fmt::format("{} {}", mpm::build_flags(), mpm::variant_flags(info));
  std::string j = "{\n";
  const auto field = [&](std::string_view key, const std::string& value, bool last = false) {
    j += fmt::format("  {}: {}{}\n", json_string(key), value, last ? "" : ",");
  };
  field("variant", json_string(info.name));
  field("scheme", json_string(mpm::to_string(info.scheme)));
  field("order", std::to_string(info.order));
  field("precision", json_string(mpm::to_string(info.precision)));
  field("impl", json_string(info.impl));
  field("particles", std::to_string(particles));
  field("steps", std::to_string(steps));
  field("dt", json_number(dt));
  field("wall_s", json_number(wall));
  field("ns_per_particle_step_median", json_number(median(per_particle)));
  field("ns_per_particle_step_min", json_number(min));
  field("threads", std::to_string(threads));
  field("model", json_string(mpm::to_string(params.material.model)));
  field("colliders", std::to_string(params.effects.colliders.size()));
  // The grid update's tiles holding mass, summed over the steps, by path (supplement 3.2's
  // per-block choice): plain normalization, or the version with boundary/collider code.
  field("grid_tiles_plain", std::to_string(tiles.plain));
  field("grid_tiles_edge", std::to_string(tiles.edge));
  field("grid_edge_fraction", json_number(tiles.plain + tiles.edge > 0 ? double(tiles.edge) / double(tiles.plain + tiles.edge) : NAN));
  field("integrator", json_string(imp ? "implicit" : "explicit"));
  if (imp) {
    field("newton_iterations", std::to_string(imp->sum(&mpm::ImplicitStats::newton)));
    field("cg_iterations", std::to_string(imp->sum(&mpm::ImplicitStats::cg)));
    field("line_search_cuts", std::to_string(imp->sum(&mpm::ImplicitStats::line_cuts)));
    const mpm::ImplicitSettings& is = *settings;
    field("preconditioner", json_string(mpm::to_string(is.preconditioner)));
    field("newton_tol_requested", json_number(is.newton_tol));
    field("cg_tol_requested", json_number(is.cg_tol));
    field("newton_floor_stops", std::to_string(imp->floor_stops()));
    field("newton_residual_max", json_number(imp->worst_residual()));
    // Per step: the work, the final relative residual |g| / |g_0|, the rule that stopped
    // Newton (tolerance or rounding_floor, mpm/implicit/solver.hpp), the floor as a relative
    // residual, and the tolerances used.
    std::string rows = "[";
    for (std::size_t i = 0; i < imp->steps.size(); ++i) {
      const mpm::ImplicitStats& t = imp->steps[i];
      rows += fmt::format("{}\n    {{\"step\": {}, \"newton\": {}, \"cg\": {}, \"line_cuts\": {}, \"residual\": {}, "
                          "\"stop\": \"{}\", \"floor\": {}, \"newton_tol\": {}, \"cg_tol\": {}, \"nodes\": {}}}",
                          i ? "," : "", i + 1, t.newton, t.cg, t.line_cuts, json_number(t.residual),
                          mpm::to_string(t.stop), json_number(t.floor), json_number(t.newton_tol),
                          json_number(t.cg_tol), t.nodes);
    }
    field("implicit_steps", rows + "\n  ]");
  }
  field("cpu", json_string(mpm::cpu_model()));
  field("compiler", json_string(mpm::compiler_id()));
  field("flags", json_string(flags));
  field("git_revision", json_string(mpm::git_revision()));
  field("date", json_string(date), true);
  j += "}\n";
  mpm::write_file_atomically(file, [&](std::FILE* f) { std::fputs(j.c_str(), f); });
}

// The largest stable time step estimate: dx / (max particle speed + elastic wave speed),
// with the P-wave speed sqrt((lambda + 2 mu) / rho) of the densest particle.
// The compact kernel's stable step as a fraction of cfl_dt's estimate: its M_p^-1 is 2-2.3x
// quadratic's, and so is the stress impulse on a node (docs/design.md §8).
constexpr double kCompactCfl = 0.6;

double cfl_dt(const mpm::SimParams& p, const mpm::Particles<double>& ps, double* speed_out) {
  double vmax = 0, rho = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    vmax = std::max(vmax, std::hypot(ps.v(0)[i], ps.v(1)[i], ps.v(2)[i]));
    rho = std::max(rho, ps.mass()[i] / ps.volume()[i]);
  }
  const double c = rho > 0 ? std::sqrt((p.lambda() + 2 * p.mu()) / rho) : 0.0;
  *speed_out = vmax + c;
  return (vmax + c) > 0 ? p.dx / (vmax + c) : INFINITY;
}

// --bodies: one row per free body and step.
constexpr const char* kBodyHeader =
    "step,t,body,x,y,z,vx,vy,vz,wx,wy,wz,qw,qx,qy,qz,px,py,pz\n";

void append_bodies(std::string& rows, int step, const mpm::Transfer& t) {
  const mpm::RigidBodies& b = t.bodies();
  for (std::size_t c = 0; c < b.of_collider.size(); ++c) {
    const int k = b.of_collider[c];
    if (k < 0) continue;
    const mpm::RigidBodyState& s = b.body[std::size_t(k)];
    // The orientation's quaternion (quaternion_of_rotation, svd3.hpp), with w >= 0.
    mpm::Mat3<double> R;
    for (int r = 0; r < 3; ++r)
      for (int j = 0; j < 3; ++j) R(r, j) = s.R[r][j];
    double q[4];
    mpm::quaternion_of_rotation(R, q);
    if (q[0] < 0)
      for (double& x : q) x = -x;
    rows += fmt::format("{},{:.9g},{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},"
                        "{:.9g},{:.9g},{:.9g}\n",
                        step, s.t, c + 1, s.c[0], s.c[1], s.c[2], s.v[0], s.v[1], s.v[2], s.w[0], s.w[1], s.w[2], q[0], q[1],
                        q[2], q[3], s.mass * s.v[0], s.mass * s.v[1], s.mass * s.v[2]);
  }
}

int run(const Options& o) {
  const auto selected = mpm::select_variants(o.variant);
  if (selected.size() != 1) throw mpm::UsageError("--variant takes one name for simulate, got '" + o.variant + "'");
  const mpm::VariantInfo& info = *selected.front();
  std::unique_ptr<tbb::global_control> limit;
  if (o.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);
  if (o.every < 0) throw mpm::UsageError("--every must be >= 0");
  if (o.every > 0 && o.frames.empty()) throw mpm::UsageError("--every needs --frames=DIR");
  if (!o.frames.empty() && !std::filesystem::is_directory(o.frames))
    throw mpm::UsageError("--frames: '" + o.frames + "' is not a directory");
  if (!o.format.empty() && o.frames.empty()) throw mpm::UsageError("--format is the frames' format: it needs --every=K --frames=DIR");
  const mpm::FrameFormat frame_format = mpm::parse_frame_format(o.format.empty() ? "csv" : o.format);
  for (const auto& [flag, file] : {std::pair{"--out", &o.out}, std::pair{"--report", &o.report}, std::pair{"--bodies", &o.bodies}}) {
    if (file->empty()) continue;
    const auto parent = std::filesystem::absolute(*file).parent_path();
    if (!std::filesystem::is_directory(parent))
      throw mpm::UsageError(std::string(flag) + ": folder '" + parent.string() + "' does not exist");
  }

  mpm::SceneFile scene = mpm::read_scene_file(o.scene);
  mpm::SimParams& params = scene.params;
  if (o.steps) {
    if (*o.steps < 0) throw mpm::UsageError("--steps must be >= 0");
    scene.steps = *o.steps;
  }
  if (o.dt) {
    if (!(*o.dt > 0)) throw mpm::UsageError("--dt must be positive");
    params.dt = *o.dt;
  }

  mpm::Particles<double> particles =
      scene.particle_file ? mpm::read_particle_csv(*scene.particle_file) : mpm::make_lattice(*scene.lattice, params.dx);
  const std::string source = scene.particle_file ? scene.particle_file->string() : o.scene + " [particles] lattice";
  if (auto bad = mpm::find_bad_particle(particles, params.domain))
    throw mpm::UsageError(fmt::format("{}: particle {} (data row {}): {}", source, bad->index, bad->index + 1, bad->what));
  // A float variant computes in float: refuse values it would turn into inf or subnormals.
  const auto double_variants = [] {
    std::string names;
    for (const mpm::VariantInfo* v : mpm::variants())
      if (v->precision == mpm::Precision::f64) names += (names.empty() ? "" : ", ") + std::string(v->name);
    return names;
  };
  if (auto bad = mpm::find_unrepresentable(particles, info.precision))
    throw mpm::UsageError(fmt::format("{}: particle {} (data row {}): {}; variant {} computes in float (use a double "
                                      "variant: {}, or other units)",
                                      source, bad->index, bad->index + 1, bad->what, info.name, double_variants()));
  if (auto problem = mpm::float_range_problem(params, info.precision))
    throw mpm::UsageError(fmt::format("{}: {}; variant {} computes in float (use a double variant: {}, or other units)",
                                      o.scene, *problem, info.name, double_variants()));
  const double nodes = mpm::dense_grid_nodes(params);
  const double node_bytes = 4.0 * (info.precision == mpm::Precision::f32 ? 4 : 8);
  const double ram = double(sysconf(_SC_PHYS_PAGES)) * double(sysconf(_SC_PAGESIZE));
  if (nodes * node_bytes > ram || nodes > 2e9)
    throw mpm::UsageError(fmt::format("{}: the grid over the domain at dx = {:g} has {:.3g} nodes ({:.3g} GiB), more than "
                                      "this machine holds ({:.3g} GiB) or the grid can index (2e9 nodes); use a larger dx "
                                      "or a smaller [grid] size",
                                      o.scene, params.dx, nodes, nodes * node_bytes / 1073741824.0, ram / 1073741824.0));

  const bool implicit = scene.integrator == mpm::Integrator::implicit_euler;
  std::unique_ptr<mpm::ImplicitOps> ops;
  if (implicit) ops = mpm::make_implicit(info.name);  // UsageError (exit 2) for a variant without them

  double speed = 0;
  const double dt_max = cfl_dt(params, particles, &speed);
  if (implicit) {
    if (!o.quiet && params.dt > dt_max)
      fmt::print(stderr, "simulate: implicit: dt = {:g} is {:.3g} times the explicit CFL estimate {:g}\n", params.dt,
                 params.dt / dt_max, dt_max);
  } else if (params.dt > dt_max) {
    fmt::print(stderr,
               "simulate: warning: dt = {:g} exceeds the CFL estimate dx / (|v|max + c) = {:g} (speed {:g} m/s); "
               "expect a blow-up\n",
               params.dt, dt_max, speed);
  } else if (info.order == mpm::kCompactOrder && params.dt > kCompactCfl * dt_max) {
    fmt::print(stderr,
               "simulate: warning: dt = {:g} is {:.2g} of the CFL estimate {:g}: the compact kernel is stable to about "
               "{:g} of it (docs/design.md §8); expect a blow-up\n",
               params.dt, params.dt / dt_max, dt_max, kCompactCfl);
  }

  auto transfer = implicit ? nullptr : mpm::make_variant(info);
  if (!o.quiet)
    fmt::print(stderr, "simulate: {} particles, {} {}steps of dt = {:g}, variant {}, material {}{}{}\n", particles.size(),
               scene.steps, implicit ? "implicit " : "", params.dt, info.name, mpm::to_string(params.material.model),
               params.effects.colliders.empty() ? "" : fmt::format(", {} collider(s)", params.effects.colliders.size()),
               info.threading == mpm::Threading::serial && o.threads > 1 ? " (single-threaded: --threads has no effect)" : "");
  const std::string date = mpm::utc_now();
  if (implicit)
    ops->set_up(params, particles);
  else
    transfer->set_up(params, particles);
  ImplicitTotals totals;
  scene.implicit = mpm::with_test_control(scene.implicit);
  if (implicit && scene.implicit.return_vstar)
    fmt::print(stderr, "simulate: MPM_TEST_IMPLICIT_RETURN_VSTAR=1: the implicit solver returns v* (a test control)\n");

  const bool with_jp = mpm::is_plastic(params.material.model);  // docs/design.md §9: jp is written for the plastic models
  std::vector<double> step_s;
  step_s.reserve(std::size_t(scene.steps));
  const auto start = std::chrono::steady_clock::now();
  auto last_report = start;
  mpm::GridPathCounts tiles;
  double cpic_share = 0.0, cpic_pairs = 0.0;  // CPIC (mpm/physics/cpic.hpp): summed over the steps
  const char* cpic_unit = nullptr;
  mpm::ImplicitWorkspace workspace;  // the implicit solver's vectors, kept between steps
  std::string body_rows = kBodyHeader;
  for (int s = 1; s <= scene.steps; ++s) {
    const auto t0 = std::chrono::steady_clock::now();
    if (implicit) {
      mpm::ImplicitStats st;
      try {
        st = mpm::implicit_step(*ops, params, scene.implicit, workspace);
      } catch (const mpm::SimulationError& e) {
        throw mpm::SimulationError(fmt::format("step {}: {}", s, e.what()));
      }
      step_s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      totals.steps.push_back(st);
      ops->read_particles(particles);
    } else {
      transfer->step();
      step_s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
      tiles.plain += transfer->grid_paths().plain;
      tiles.edge += transfer->grid_paths().edge;
      if (const mpm::CpicStats* cs = transfer->cpic_stats(); cs && cs->units > 0) {
        cpic_share += double(cs->on_path) / double(cs->units);
        cpic_pairs += double(cs->pairs);
        cpic_unit = cs->unit;
      }
      transfer->read_particles(particles);
      if (!o.bodies.empty()) append_bodies(body_rows, s, *transfer);
      // A free body is not held by the domain boundary (that acts on grid nodes): one that
      // leaves the domain would go on in free fall, out of the material's reach.
      const mpm::RigidBodies& rb = transfer->bodies();
      for (std::size_t c = 0; c < rb.of_collider.size(); ++c)
        if (const int k = rb.of_collider[c]; k >= 0) {
          const auto& x = rb.body[std::size_t(k)].c;
          if (!params.domain.contains(x[0], x[1], x[2]))
            throw mpm::SimulationError(fmt::format("step {}: the free body of [[collider]] #{} left the domain: its "
                                                   "centre is at ({:g}, {:g}, {:g})", s, c + 1, x[0], x[1], x[2]));
        }
    }
    if (auto bad = mpm::find_bad_particle(particles, params.domain))
      throw mpm::SimulationError(fmt::format("step {}: particle {}: {}", s, bad->index, bad->what));
    if (o.every > 0 && s % o.every == 0)
      mpm::write_particle_frame(std::filesystem::path(o.frames) / fmt::format("frame_{:06d}.{}", s, mpm::extension(frame_format)),
                                particles, with_jp, frame_format,
                                fmt::format("step {}, t = {:g} s, {} particles, variant {}", s, s * params.dt, particles.size(),
                                            info.name));
    const auto now = std::chrono::steady_clock::now();
    if (!o.quiet && now - last_report > std::chrono::seconds(2)) {
      fmt::print(stderr, "simulate: step {}/{} ({:.1f} s)\n", s, scene.steps, std::chrono::duration<double>(now - start).count());
      last_report = now;
    }
  }
  if (!o.out.empty()) mpm::write_particle_csv(o.out, particles, with_jp);
  if (!o.bodies.empty()) {
    if (implicit) throw mpm::UsageError("--bodies: the implicit step has no free rigid bodies");
    mpm::write_file_atomically(o.bodies, [&](std::FILE* f) { std::fputs(body_rows.c_str(), f); });
  }
  if (!o.report.empty()) write_report(o.report, info, o, particles.size(), scene.steps, params.dt, step_s, date, params, tiles,
                                     implicit ? &totals : nullptr, &scene.implicit);
  if (!o.quiet && implicit) {
    const long newton = totals.sum(&mpm::ImplicitStats::newton), cg = totals.sum(&mpm::ImplicitStats::cg);
    fmt::print(stderr, "simulate: implicit: {} Newton iterations, {} CG iterations, {} line-search halvings ({:.2f} Newton, "
               "{:.1f} CG per step)\n", newton, cg, totals.sum(&mpm::ImplicitStats::line_cuts),
               scene.steps ? double(newton) / scene.steps : 0.0, scene.steps ? double(cg) / scene.steps : 0.0);
  }
  if (implicit && !totals.steps.empty()) {
    // Where float could not do what the scene asked, say so (also with -q): the tolerances
    // are never changed in silence.
    const mpm::ImplicitStats& t = totals.steps.front();
    if (t.cg_tol > scene.implicit.cg_tol)
      fmt::print(stderr, "simulate: implicit: warning: cg_tol = {:g} is below what {}'s Hessian action resolves; CG used "
                 "cg_tol = {:g} (1024 eps)\n", scene.implicit.cg_tol, info.name, t.cg_tol);
    if (const int k = totals.floor_stops())
      fmt::print(stderr, "simulate: implicit: warning: {} of {} steps stopped at the rounding floor of {}'s arithmetic "
                 "before newton_tol = {:g} (largest relative residual {:.2e}); per step in --report\n", k,
                 totals.steps.size(), info.name, scene.implicit.newton_tol, totals.worst_residual());
  }
  if (!o.quiet && cpic_unit && scene.steps > 0)
    fmt::print(stderr, "simulate: CPIC: {:.1f} % of the {} on its path, {:.0f} incompatible particle-node pairs a step (means "
               "over the steps)\n", 100.0 * cpic_share / scene.steps, cpic_unit, cpic_pairs / scene.steps);
  if (!o.quiet)
    fmt::print(stderr, "simulate: done in {:.2f} s{}{}\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
               o.out.empty() ? "" : ", wrote " + o.out, o.report.empty() ? "" : ", report " + o.report);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Runs one P2G/G2P variant on a scene file and writes the final particles."};
  app.footer(
      "Exit status: 0 done; 1 the simulation failed (NaN, infinity, or a particle left the domain);\n"
      "2 bad input. Scene and particle formats: README.md, section 'File formats'.\n"
      "Variants: `bench --list`.");
  Options o;
  app.add_option("scene", o.scene, "scene file (TOML)")->required();
  app.add_option("--variant", o.variant, "variant to run (see `bench --list`)")->capture_default_str();
  app.add_option("--steps", o.steps, "number of steps (overrides [time] steps)");
  app.add_option("--dt", o.dt, "time step (overrides [time] dt)");
  app.add_option("--out", o.out, "write the final particles to this CSV");
  app.add_option("--every", o.every, "also write every K-th step to --frames");
  app.add_option("--frames", o.frames, "folder for the frames, frame_NNNNNN.csv (or .ply, .vtk with --format)");
  app.add_option("--format", o.format,
                 "the frames' format: csv (the particle CSV, default), ply (binary PLY: Blender, ParaView) or vtk "
                 "(legacy VTK polydata, binary: ParaView); PLY and VTK carry x, v, mass, volume, J = det F (and jp) in float");
  app.add_option("--threads", o.threads, "TBB thread limit (0: all cores)");
  app.add_option("--report", o.report, "after a successful run, write its timing and metadata to this JSON file");
  app.add_option("--bodies", o.bodies,
                 "write the free rigid bodies' state after every step to this CSV: step, t, body (its [[collider]] "
                 "number), centre, velocity, angular velocity, orientation quaternion (w, x, y, z), momentum");
  app.add_flag("--quiet,-q", o.quiet, "no progress lines");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  try {
    return run(o);
  } catch (const mpm::SimulationError& e) {
    fmt::print(stderr, "simulate: simulation failed: {}\n", e.what());
    return 1;
  } catch (const mpm::UsageError& e) {
    fmt::print(stderr, "simulate: error: {}\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {
    fmt::print(stderr, "simulate: error: out of memory (the grid or the particles do not fit; try a larger dx)\n");
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "simulate: error: {}\n", e.what());
    return 2;
  }
}
