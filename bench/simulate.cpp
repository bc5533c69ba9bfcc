// simulate: runs one variant on a scene file (DESIGN 6) and writes the particles.
//
//   simulate SCENE.toml --variant=NAME [--steps=N] [--dt=DT] --out=FILE.csv
//            [--every=K --frames=DIR] [--threads=N]
//
// Exit status: 0 done, 1 the simulation failed (NaN, infinity or a particle leaving the
// domain: the message names step, particle and value), 2 bad input (flags, scene file,
// particle file, unknown variant). On failure nothing is written to --out.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <memory>

#include "mpm/errors.hpp"
#include "mpm/particle_io.hpp"
#include "mpm/scene.hpp"
#include "mpm/scene_file.hpp"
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
  int threads = 0;
  bool quiet = false;
};

// The largest stable time step estimate: dx / (max particle speed + elastic wave speed),
// with the P-wave speed sqrt((lambda + 2 mu) / rho) of the densest particle.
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
  if (!o.out.empty()) {
    const auto parent = std::filesystem::absolute(o.out).parent_path();
    if (!std::filesystem::is_directory(parent)) throw mpm::UsageError("--out: folder '" + parent.string() + "' does not exist");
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

  double speed = 0;
  const double dt_max = cfl_dt(params, particles, &speed);
  if (params.dt > dt_max)
    fmt::print(stderr,
               "simulate: warning: dt = {:g} exceeds the CFL estimate dx / (|v|max + c) = {:g} (speed {:g} m/s); "
               "expect a blow-up\n",
               params.dt, dt_max, speed);

  auto transfer = mpm::make_variant(info);
  if (!o.quiet)
    fmt::print(stderr, "simulate: {} particles, {} steps of dt = {:g}, variant {}{}\n", particles.size(), scene.steps,
               params.dt, info.name,
               info.threading == mpm::Threading::serial && o.threads > 1 ? " (single-threaded: --threads has no effect)" : "");
  transfer->set_up(params, particles);

  const auto start = std::chrono::steady_clock::now();
  auto last_report = start;
  for (int s = 1; s <= scene.steps; ++s) {
    transfer->step();
    transfer->read_particles(particles);
    if (auto bad = mpm::find_bad_particle(particles, params.domain))
      throw mpm::SimulationError(fmt::format("step {}: particle {}: {}", s, bad->index, bad->what));
    if (o.every > 0 && s % o.every == 0)
      mpm::write_particle_csv(std::filesystem::path(o.frames) / fmt::format("frame_{:06d}.csv", s), particles);
    const auto now = std::chrono::steady_clock::now();
    if (!o.quiet && now - last_report > std::chrono::seconds(2)) {
      fmt::print(stderr, "simulate: step {}/{} ({:.1f} s)\n", s, scene.steps, std::chrono::duration<double>(now - start).count());
      last_report = now;
    }
  }
  if (!o.out.empty()) mpm::write_particle_csv(o.out, particles);
  if (!o.quiet)
    fmt::print(stderr, "simulate: done in {:.2f} s{}\n", std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
               o.out.empty() ? "" : ", wrote " + o.out);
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
  app.add_option("--frames", o.frames, "folder for frame_NNNNNN.csv files");
  app.add_option("--threads", o.threads, "TBB thread limit (0: all cores)");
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
