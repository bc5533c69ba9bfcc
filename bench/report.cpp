// What a run reports: the summary on stdout, the tidy CSV (one row per variant and phase) and
// the per-step CSV.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "bench.hpp"
#include "markers.hpp"
#include "mpm/harness/hw_flops.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/stats.hpp"
#include "mpm/harness/sysinfo.hpp"

namespace bench {
namespace {

// Particles that changed block per incremental sort (those that were not full rebuilds),
// over the particles; -1 where the variant counts none.
double block_change_fraction(const VariantRun& r, std::size_t particles) {
  const mpm::RebinStats& b = r.rebin;
  if (b.sorts <= b.rebuilds || particles == 0) return -1;
  return double(b.moved) / double(b.sorts - b.rebuilds) / double(particles);
}

// The floors of a phase's time (docs/design.md §5, "The memory floor"), ns per particle:
// the bytes it must move (mpm/traffic.hpp) over this machine's bandwidth at its thread
// count, and its useful FLOPs over its peak. NaN where not known: the implicit phases (no
// traffic counted), or a run without the peak and bandwidth (--no-peak).
struct Floors {
  double bytes = NAN;      // per particle
  double memory_ns = NAN;  // bytes / the bandwidth (read-for-ownership included, mpm::Bandwidth)
  double flop_ns = NAN;    // useful FLOPs / the peak
  // The floor that binds (the larger); none where both are unknown or 0 (a fused variant's
  // p2g row, whose work is in its g2p row).
  const char* bound() const {
    return !(memory_ns >= 0 && flop_ns >= 0) || memory_ns + flop_ns == 0 ? "" : memory_ns >= flop_ns ? "memory" : "flops";
  }
  double binding_ns() const { return std::max(memory_ns, flop_ns); }
};

double phase_bytes(const VariantRun& r, Phase p, std::size_t n) {
  const mpm::Traffic& t = r.traffic;
  const double mass = double(r.mass_nodes);
  // The sort's per sort: its particles that changed block, and all of them in a rebuild.
  const mpm::RebinStats& b = r.rebin;
  const double sorts = double(b.sorts);
  const double moved = sorts > 0 ? double(b.moved) / sorts : 0, rebuilt = sorts > 0 ? double(b.rebuilds) / sorts * double(n) : 0;
  switch (p) {
    case Phase::sort: return t.sort_bytes_per_particle(n, mass, moved, rebuilt);
    case Phase::p2g: return t.bytes_per_particle(t.p2g, n, mass);
    case Phase::grid: return t.bytes_per_particle(t.grid, n, mass);
    case Phase::g2p: return t.bytes_per_particle(t.g2p, n, mass);
    case Phase::step:
      return (b.sorts > 0 ? phase_bytes(r, Phase::sort, n) : 0.0) + phase_bytes(r, Phase::p2g, n) + phase_bytes(r, Phase::grid, n) +
             phase_bytes(r, Phase::g2p, n);
    default: return NAN;
  }
}

Floors floors_of(const VariantRun& r, Phase p, const RunFacts& f) {
  Floors fl;
  if (p == Phase::hvp || p == Phase::implicit_step) return fl;
  fl.bytes = phase_bytes(r, p, f.particles);
  const auto bw = f.bandwidth.find(threads_of(*r.info, f));
  if (bw != f.bandwidth.end() && bw->second.moved_gbytes_per_s() > 0) fl.memory_ns = fl.bytes / bw->second.moved_gbytes_per_s();
  // The peak is single precision (mpm/harness/peak.hpp); a double lane does half the FLOPs.
  const double peak = r.peak.gflops * (r.info->precision == mpm::Precision::f64 ? 0.5 : 1.0);
  if (peak > 0) fl.flop_ns = r.flops[int(p)] / peak;
  return fl;
}

}  // namespace

const char* phase_name(Phase p) {
  switch (p) {
    case Phase::sort: return "sort";
    case Phase::p2g: return "p2g";
    case Phase::grid: return "grid";
    case Phase::g2p: return "g2p";
    case Phase::step: return "step";
    case Phase::hvp: return "hvp";
    case Phase::implicit_step: return "implicit_step";
  }
  return "?";
}

int threads_of(const mpm::VariantInfo& v, const RunFacts& f) { return v.threading == mpm::Threading::serial ? 1 : f.threads; }

// The short table at the end of a run: per variant and phase, the median ns per particle and
// step over the samples, their coefficient of variation, the median's 95 % interval, the FPU
// utilization and the ratio to the first variant named (same phase); then the protocol's
// checks (step = sum of phases), the scene's motion and what the sorts did.
void print_summary(const std::vector<const mpm::VariantInfo*>& timed, const Timing& t,
                   const std::map<std::string, VariantRun>& runs, const TimedScene& ts, const RunFacts& f) {
  const Samples& samples = t.samples;
  if (samples.empty()) return;
  const std::string first = timed.front()->name;
  // The sample counts: the explicit phases', and --hvp's own.
  std::size_t lo = SIZE_MAX, hi = 0;
  std::map<std::size_t, std::vector<std::string>> implicit_counts;
  for (const auto& [k, v] : samples) {
    if (k.phase == Phase::hvp || k.phase == Phase::implicit_step) {
      implicit_counts[v.size()].push_back(phase_name(k.phase));
      continue;
    }
    lo = std::min(lo, v.size());
    hi = std::max(hi, v.size());
  }
  std::string counts = lo == SIZE_MAX ? std::string()
                       : lo == hi     ? fmt::format("{} samples (all phases)", lo)
                                      : fmt::format("{} to {} samples per variant", lo, hi);
  for (const auto& [n, names] : implicit_counts) {
    std::string list;
    for (const std::string& p : names)
      if (list.find(p) == std::string::npos) list += (list.empty() ? "" : ", ") + p;
    counts += fmt::format("{}{} ({})", counts.empty() ? "" : "; ", n, list);
  }
  fmt::print("\nsummary: ns per particle and step, median of the samples [{}; {} round(s), {:.1f} s of sampling]; cv = "
             "stddev / mean over them; 95% = the larger half-width of the median's 95 % interval (order statistics; '-' "
             "below 6 samples), '!' past +-5 %; util = useful FLOPs / measured peak; ratio = time / {}'s; floor = the "
             "larger of the memory floor (bytes the phase must move / bandwidth: M) and the FLOP floor (useful FLOPs / "
             "peak: F), and the time over it\n",
             counts, t.rounds, t.seconds, first);
  fmt::print("{:<22} {:<13} {:>10} {:>7} {:>8} {:>7} {:>8} {:>9}\n", "variant", "phase", "median", "cv", "95%", "util", "ratio",
             "floor");
  int wide = 0;
  for (const mpm::VariantInfo* v : timed)
    for (Phase p : kAllPhases) {
      const auto it = samples.find(PhaseKey{v->name, p});
      if (it == samples.end()) continue;
      const std::vector<double>& x = it->second;
      const double med = median(x);
      double mean = 0, var = 0;
      for (double s : x) mean += s / double(x.size());
      for (double s : x) var += (s - mean) * (s - mean) / double(std::max<std::size_t>(1, x.size() - 1));
      const VariantRun& r = runs.at(v->name);
      const double flops = r.flops[int(p)];
      const auto base = samples.find(PhaseKey{first, p});
      const mpm::MedianInterval ci = mpm::median_interval(x);
      const double hw = mpm::relative_half_width(ci, med);
      const bool empty = r.fused && p == Phase::p2g;  // a fused variant's P2G: its work is in G2P's row
      wide += ci.exists && hw > 0.05 && !empty;
      const Floors fl = floors_of(r, p, f);
      fmt::print("{:<22} {:<13} {:>10.2f} {:>6.1f}% {:>8} {:>7} {:>8} {:>9}\n", v->name, phase_name(p), med,
                 x.size() > 1 ? 100 * std::sqrt(var) / mean : 0.0,
                 empty       ? std::string("in g2p")
                 : ci.exists ? fmt::format("{:.1f}%{}", 100 * hw, hw > 0.05 ? "!" : " ")
                             : std::string("- "),
                 flops > 0 && r.peak.gflops > 0 ? fmt::format("{:.0f}%", 100 * flops / med / r.peak.gflops)
                                                : std::string("-"),
                 base != samples.end() ? fmt::format("{:.2f}x", med / median(base->second)) : std::string("-"),
                 *fl.bound() && fl.binding_ns() > 0
                     ? fmt::format("{} {:.2f}x", fl.bound()[0] == 'm' ? 'M' : 'F', med / fl.binding_ns())
                     : std::string("-"));
    }
  if (wide > 0)
    fmt::print("summary: {} row(s) marked '!': their median's 95 % interval is wider than +-5 %; more samples "
               "(--max-samples, --max-seconds) or a quieter machine narrow it\n",
               wide);
  // Step = sum of phases. By construction per sample: its step clock holds its phase clocks,
  // and differs from their sum by the clocks' own cost (checked here, 1 %). The medians over
  // the samples agree to the samples' spread (the stopping rule waits for 1 %).
  double gap = 0;
  std::string gap_of;
  for (const mpm::VariantInfo* v : timed)
    if (runs.at(v->name).clock_gap >= gap) gap = runs.at(v->name).clock_gap, gap_of = v->name;
  if (!gap_of.empty())
    fmt::print("summary: step = sum of phases in every sample {} (largest difference {:.2f} %, {}){}\n",
               gap <= 0.01 ? "within 1 %" : "NOT within 1 %", 100 * gap, gap_of,
               gap <= 0.01 ? "" : ": the clocks' own cost (and likwid's regions, where on) weighs in steps this short");
  std::vector<std::string> off;
  double largest = 0;
  std::string largest_of;
  for (const mpm::VariantInfo* v : timed) {
    const double d = phase_sum_deviation(samples, v->name);
    if (!std::isfinite(d)) continue;
    if (std::fabs(d) >= std::fabs(largest)) largest = d, largest_of = v->name;
    if (std::fabs(d) > 0.01) off.push_back(fmt::format("{} {:+.2f} %", v->name, 100 * d));
  }
  if (!largest_of.empty()) {
    std::string list;
    for (const std::string& s : off) list += (list.empty() ? "" : ", ") + s;
    fmt::print("summary: step median = sum of its phases' medians {} (largest difference {:+.2f} %, {}){}\n",
               off.empty() ? "within 1 % for every variant" : "NOT within 1 % for", 100 * largest, largest_of,
               off.empty() ? std::string() : ": " + list + " (the samples' spread; more samples narrow it)");
  }
  // The scene's motion (at the end of each variant's last sample, from its state).
  double cells = -1;
  for (const mpm::VariantInfo* v : timed) cells = std::max(cells, runs.at(v->name).max_cells_per_step);
  const char* what = ts.setup == Setup::steady    ? "the steady setup (a spinning cube)"
                     : ts.setup == Setup::falling ? "the falling setup (the paper's; fastest at the end of a cycle)"
                                                  : "the scene file";
  if (cells >= 0)
    fmt::print("summary: scene {}: {}; its fastest particle moves {:.3g} cells per step at the end of the last sample; "
               "reset every {} steps (untimed{}); samples of {}\n",
               ts.name, what, cells, ts.reset_steps,
               ts.settle_steps > 0 ? fmt::format(", and so are the {} steps after each reset", ts.settle_steps) : std::string(),
               ts.whole_cycles ? "whole cycles" : "any stretch of the other steps");
  for (const mpm::VariantInfo* v : timed)
    if (runs.at(v->name).fused)
      fmt::print("{:<22} fused: its g2p row is G2P and the next step's P2G in one pass (FLOPs and bytes of both); its "
                 "p2g row is only the P2G pass that starts each cycle after a reset, where one is timed\n",
                 v->name);
  // What the timed sorts did (Transfer::rebin_stats), so that a cheap sort reads as what it is.
  for (const mpm::VariantInfo* v : timed) {
    const VariantRun& r = runs.at(v->name);
    const mpm::RebinStats& b = r.rebin;
    if (b.sorts == 0) continue;
    const double changed = block_change_fraction(r, ts.particles.size());
    fmt::print("{:<22} sort: {} sorts after a step, {} of them full rebuilds; {} of the particles changed block per "
               "sort otherwise; {} blocks outgrew their slots{}\n",
               v->name, b.sorts, b.rebuilds, changed >= 0 ? fmt::format("{:.2f} %", 100 * changed) : std::string("none"),
               b.relocated,
               b.halo_escapes > 0 ? fmt::format("; {} particle(s) moved past the fused halo in a step (scattered one at a time)",
                                                b.halo_escapes)
                                  : std::string());
  }
}

void write_csv(const std::string& file, const Samples& samples, const std::map<std::string, VariantRun>& runs,
               const RunFacts& f, const Markers& markers) {
  // hw_flops_per_particle and its note for one row (Markers above): a phase's own region; the
  // step's, the sum of its four; nothing for the implicit phases (no region) or for rows on
  // more than one thread (a region counts the core of the thread that opened it, the main one).
  const auto hardware_flops = [&](const VariantRun& r, Phase phase, int threads) -> std::pair<std::string, std::string> {
    if (!markers.reading_counters()) return {std::string(), f.hw_note};
    if (threads > 1) return {std::string(), markers.source() + ": not filled on more than one thread (a region counts the main thread's core only)"};
    if (phase == Phase::hvp || phase == Phase::implicit_step) return {std::string(), markers.source() + ": no region for this phase"};
    const auto per = [&](Phase p) {
      return mpm::hw_flops_per_particle(markers.events(), markers.reading(r.region[int(p)]), double(f.particles));
    };
    std::optional<double> value;
    if (phase == Phase::step) {
      const auto sort = per(Phase::sort), p2g = per(Phase::p2g), grid = per(Phase::grid), g2p = per(Phase::g2p);
      if (p2g && grid && g2p) value = sort.value_or(0) + *p2g + *grid + *g2p;
    } else {
      value = per(phase);
    }
    if (!value)
      return {std::string(), markers.source() + ": no reading, or no FLOP event (FP_ARITH_INST_RETIRED_*, RETIRED_SSE_AVX_FLOPS_*) in the set"};
    std::string events;
    for (const std::string& e : markers.events())
      if (mpm::flop_weight(e) > 0) events += (events.empty() ? "" : "+") + e;
    return {mpm::hw_flops_field(value), fmt::format("{}: {}", markers.source(), events)};
  };
  mpm::write_file_atomically(file, [&](std::FILE* out) {
    fmt::print(out,
               "variant,scheme,order,impl,layout,precision,isa,threading,phase,arrangement,cells,particles,grid_nodes,threads,"
               "repetitions,ns_per_particle_median,ns_per_particle_min,ns_per_particle_max,particles_per_second_median,"
               "verify_max_rel_error,useful_flops_per_particle,gflops_median,peak_gflops,peak_source,fpu_utilization,bandwidth_gbs,"
               "hw_flops_per_particle,hw_flops_note,state_bytes,peak_rss_bytes,cpu,compiler,flags,git_revision,date,"
               "scene,model,effects,dispatch,grid_plain_tile_fraction,grid_edge_tile_fraction,newton_per_step,cg_per_step,"
               "samples,ci_low,ci_high,ci_coverage,load_before,load_after,other_cpu_cores,steal_cores,quiet_note,"
               "steps_per_sample,reset_steps,phase_sum_deviation,clock_gap,max_cells_per_step,block_change_fraction,"
               "bytes_per_particle,memory_floor_ns,flop_floor_ns,floor_bound\n");
    for (const auto& [key, values] : samples) {
      const VariantRun& r = runs.at(key.variant);
      const mpm::VariantInfo& v = *r.info;
      const double med = median(values);
      const int threads = threads_of(v, f);
      const std::string flags = fmt::format("{} {}", mpm::build_flags(), mpm::variant_flags(v));
      const double flops = r.flops[int(key.phase)];
      const double gflops = flops / med;  // FLOPs per particle / ns per particle
      // The grid update's tiles with mass by path, as fractions; empty where the update
      // reported none (a variant or build that does not count them).
      const double tiles = double(r.grid_paths.plain + r.grid_paths.edge);
      const auto fraction = [&](std::uint64_t n) { return tiles > 0 ? fmt::format("{:.4g}", double(n) / tiles) : std::string(); };
      // Newton and CG iterations per step, on the implicit_step rows only.
      const auto iters = [&](double x) {
        return key.phase == Phase::implicit_step && x >= 0 ? fmt::format("{:.4g}", x) : std::string();
      };
      // The peak, utilization and bandwidth; empty when not measured (--no-peak).
      const auto measured = [&](double x, const char* spec) {
        return r.peak.gflops > 0 ? fmt::format(fmt::runtime(spec), x) : std::string();
      };
      const auto [hw_flops, hw_note] = hardware_flops(r, key.phase, threads);
      // The median's 95 % interval from order statistics (mpm/harness/stats.hpp); empty
      // below 6 samples, where none reaches 95 %.
      const mpm::MedianInterval ci = mpm::median_interval(values);
      const auto ci_field = [&](double x, const char* spec) {
        return ci.exists ? fmt::format(fmt::runtime(spec), x) : std::string();
      };
      const auto quiet_field = [&](double x) { return f.quiet.measured ? fmt::format("{:.3g}", x) : std::string(); };
      // The protocol's facts (protocol.cpp), on the explicit phases' rows.
      const bool explicit_phase = key.phase != Phase::hvp && key.phase != Phase::implicit_step;
      const auto protocol_field = [&](double x, const char* spec) {
        return explicit_phase && std::isfinite(x) && x >= 0 ? fmt::format(fmt::runtime(spec), x) : std::string();
      };
      const double dev = phase_sum_deviation(samples, key.variant);
      const double changed = block_change_fraction(r, f.particles);
      const Floors fl = floors_of(r, key.phase, f);
      const auto floor_field = [](double x) { return std::isfinite(x) ? fmt::format("{:.4g}", x) : std::string(); };
      fmt::print(out,
                 "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.6g},{:.6g},{:.6g},{:.6g},{:.3g},{:.6g},{:.6g},{},{},{},{},{},{},{},{},"
                 "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                 v.name, mpm::to_string(v.scheme), v.order, v.impl, mpm::to_string(v.layout), mpm::to_string(v.precision),
                 mpm::to_string(v.isa), mpm::to_string(v.threading), phase_name(key.phase), f.arrangement, f.cells,
                 f.particles, f.grid_nodes, threads, values.size(), med,
                 *std::min_element(values.begin(), values.end()), *std::max_element(values.begin(), values.end()),
                 1e9 / med, r.verify_error, flops, gflops, measured(r.peak.gflops, "{:.6g}"), csv_field(r.peak.source),
                 measured(gflops / r.peak.gflops, "{:.4g}"), measured(f.bandwidth.count(threads) ? f.bandwidth.at(threads).gbytes_per_s : 0.0, "{:.4g}"),
                 hw_flops, csv_field(hw_note), r.state_bytes, r.peak_rss, csv_field(mpm::cpu_model()),
                 csv_field(mpm::compiler_id()), csv_field(flags), mpm::git_revision(), f.date, csv_field(f.scene), f.model,
                 csv_field(f.effects), f.dispatch, fraction(r.grid_paths.plain), fraction(r.grid_paths.edge), iters(r.newton_per_step),
                 iters(r.cg_per_step), values.size(), ci_field(ci.low, "{:.6g}"), ci_field(ci.high, "{:.6g}"),
                 ci_field(ci.coverage, "{:.4f}"), quiet_field(f.quiet.load_before), quiet_field(f.quiet.load_after),
                 quiet_field(f.quiet.other_cores), quiet_field(f.quiet.steal_cores), csv_field(f.quiet.note()),
                 explicit_phase ? std::to_string(r.steps_per_sample) : std::string(),
                 explicit_phase ? std::to_string(f.reset_steps) : std::string(),
                 explicit_phase && std::isfinite(dev) ? fmt::format("{:.4g}", dev) : std::string(),
                 protocol_field(r.clock_gap, "{:.3g}"), protocol_field(r.max_cells_per_step, "{:.4g}"),
                 protocol_field(changed, "{:.4g}"), floor_field(fl.bytes), floor_field(fl.memory_ns),
                 floor_field(fl.flop_ns), fl.bound());
    }
  });
}

void write_steps_csv(const std::string& file, const std::vector<StepRecord>& steps, const RunFacts& f) {
  mpm::write_file_atomically(file, [&](std::FILE* out) {
    fmt::print(out, "variant,sample,step,cycle_step,sort_ns,p2g_ns,grid_ns,g2p_ns,step_ns,block_change_fraction,scene,particles,"
                    "threads,reset_steps,git_revision,date\n");
    const std::string rev = mpm::git_revision();
    for (const StepRecord& s : steps)
      fmt::print(out, "{},{},{},{},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{},{},{},{},{},{},{}\n", s.variant, s.sample, s.step,
                 s.cycle_step, s.ns[0], s.ns[1], s.ns[2], s.ns[3], s.ns[4],
                 s.block_change_fraction >= 0 ? fmt::format("{:.4g}", s.block_change_fraction) : std::string(),
                 csv_field(f.scene), f.particles, f.threads, f.reset_steps, rev, f.date);
  });
}

}  // namespace bench
