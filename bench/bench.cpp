// bench: times every P2G/G2P variant on the paper's setup (docs/design.md §3) with Google Benchmark.
//
// For each selected variant: verify it against the double-precision reference of its
// scheme on a small problem (a failing variant is not timed: FAIL, exit 1), set it up on the
// benchmark scene, run one untimed warm-up step, then time the phases. Each phase is its own
// benchmark (`VARIANT/p2g`, `/grid`, `/g2p`, `/step`, and `/sort` for variants that sort);
// each iteration runs a full step and times that phase alone, so every timed phase sees the
// state a real simulation gives it. Iterations per repetition are fixed from the warm-up
// step: enough timed work for --benchmark_min_time, at most ~3 s of steps. The particle state is reset
// (untimed) every kResetSteps steps so that the scene never drifts out of the domain.
//
// --scene=FILE.toml times a scene file instead (its particles, material and effects; the
// same phases, the same verification, on the verification problem given the scene's
// material and effects): what each effect and material costs (scripts/effects.py).
#include <benchmark/benchmark.h>
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#ifdef MPM_HAVE_LIKWID
#include <likwid-marker.h>
#include <likwid.h>
#endif

#include "mpm/harness/errors.hpp"
#include "mpm/harness/flop_count.hpp"
#include "mpm/harness/hw_flops.hpp"
#include "mpm/harness/peak.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/scene.hpp"
#include "mpm/harness/scene_file.hpp"
#include "mpm/harness/quiet.hpp"
#include "mpm/harness/stats.hpp"
#include "mpm/harness/sysinfo.hpp"
#include "mpm/harness/timed_state.hpp"
#include "mpm/implicit/ops.hpp"
#include "mpm/implicit/solver.hpp"
#include "mpm/transfer.hpp"
#include "mpm/harness/verify.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kResetSteps = 10;  // 10 steps of dt 1e-2 under gravity move a particle 55 g dt^2 = 6.7 cells
constexpr const char* kPreferredDefaults[] = {"avx2-mls", "scalar-mls"};

// The explicit step's phases, then (--hvp) implicit MLS-MPM's: one Hessian action and one
// backward-Euler step (time_implicit).
enum class Phase { sort, p2g, grid, g2p, step, hvp, implicit_step };
constexpr int kPhases = 7;
constexpr Phase kAllPhases[kPhases] = {Phase::sort, Phase::p2g, Phase::grid, Phase::g2p,
                                       Phase::step, Phase::hvp, Phase::implicit_step};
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

// likwid marker regions "VARIANT/PHASE" around every phase, active only when bench runs
// under likwid-perfctr -m (which sets LIKWID_MODE), so a plain run prints nothing extra.
// Their counts fill the CSV's hw_flops_per_particle (mpm/harness/hw_flops.hpp): the events
// come from LIKWID_EVENTS (an explicit EVENT:COUNTER list, or a group name whose EVENTSET is
// read from likwid's perfgroups for this processor). MPM_LIKWID_FAKE_READING="EVENT=COUNT,..."
// stands in for the counters (every region call reads those counts), so that the path from
// a reading to the CSV is tested on machines without them.
class Markers {
 public:
  Markers() {
    if (const char* fake = std::getenv("MPM_LIKWID_FAKE_READING")) {
      auto [events, counts] = mpm::parse_fake_reading(fake);
      events_ = std::move(events);
      fake_ = std::move(counts);
      fake_on_ = true;
      source_ = "MPM_LIKWID_FAKE_READING (a test reading, not a measurement)";
      return;
    }
#ifdef MPM_HAVE_LIKWID
    on_ = mpm::running_under_likwid();
    if (on_) {
      likwid_markerInit();
      const char* set = std::getenv("LIKWID_EVENTS");
      const std::string event_set = set ? set : "";
      std::string group_text;
      if (!event_set.empty() && event_set.find(':') == std::string::npos && event_set.find('|') == std::string::npos) {
        topology_init();
        const CpuInfo_t cpu = get_cpuInfo();
        const char* dir = std::getenv("LIKWID_GROUPPATH");
        const std::string path = fmt::format("{}/{}/{}.txt", dir ? dir : "/usr/share/likwid/perfgroups",
                                             cpu && cpu->short_name ? cpu->short_name : "?", event_set);
        std::ifstream in(path);
        group_text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
      }
      events_ = mpm::likwid_event_names(event_set, group_text);
      source_ = fmt::format("likwid-perfctr {}", event_set.empty() ? "(no LIKWID_EVENTS)" : event_set);
    }
#endif
  }
  ~Markers() {
#ifdef MPM_HAVE_LIKWID
    if (on_) likwid_markerClose();
#endif
  }
  Markers(const Markers&) = delete;
  Markers& operator=(const Markers&) = delete;
  void start([[maybe_unused]] const std::string& region) const {
#ifdef MPM_HAVE_LIKWID
    if (on_) likwid_markerStartRegion(region.c_str());
#endif
  }
  void stop([[maybe_unused]] const std::string& region) const {
    if (fake_on_) ++fake_calls_[region];
#ifdef MPM_HAVE_LIKWID
    if (on_) likwid_markerStopRegion(region.c_str());
#endif
  }
  bool reading_counters() const { return fake_on_ || on_; }
  const std::vector<std::string>& events() const { return events_; }
  const std::string& source() const { return source_; }
  // The counts of a region, summed over its calls (on the calling thread's core).
  std::optional<mpm::HwReading> reading([[maybe_unused]] const std::string& region) const {
    if (fake_on_) {
      const auto it = fake_calls_.find(region);
      if (it == fake_calls_.end()) return std::nullopt;
      mpm::HwReading r{fake_, it->second};
      for (double& c : r.counts) c *= double(it->second);
      return r;
    }
#ifdef MPM_HAVE_LIKWID
    if (on_) {
      double counts[64] = {};
      int n = 64, calls = 0;
      double time = 0;
      likwid_markerGetRegion(region.c_str(), &n, counts, &time, &calls);
      if (calls > 0 && n > 0) return mpm::HwReading{std::vector<double>(counts, counts + n), calls};
    }
#endif
    return std::nullopt;
  }

 private:
  bool on_ = false;
  bool fake_on_ = false;
  std::vector<std::string> events_;
  std::vector<double> fake_;
  std::string source_;
  mutable std::map<std::string, long> fake_calls_;
};

struct Options {
  std::string variant;
  bool list = false;
  int cells = 100;
  std::string arrangement = "lattice";
  int threads = 0;
  std::string csv;
  std::string scene;          // a scene file to time instead of the benchmark scene
  bool lazy_effects = false;  // EffectSet::lazy: the grid update tests each effect per node
  bool no_peak = false;       // skip the peak and bandwidth measurements (sweeps that do not use them)
  bool no_interleave = false;  // a variant's repetitions back to back instead of in rounds
  bool require_quiet = false;  // a noisy run (mpm/harness/quiet.hpp) fails: exit 1, no CSV
  bool allow_noisy = false;    // ... unless this is given too: the CSV then says it was noisy
  bool hvp = false;           // also time implicit MLS-MPM's Hessian action and step (time_implicit)
  int hvp_reps = 5;
  int implicit_steps = 2;
};

// One variant, set up on the benchmark scene, shared by its phase benchmarks.
struct VariantRun {
  const mpm::VariantInfo* info = nullptr;
  std::unique_ptr<mpm::Transfer> transfer;
  const mpm::SimParams* params = nullptr;
  const mpm::Particles<double>* scene = nullptr;
  int steps_since_reset = 0;
  double verify_error = 0;
  std::size_t state_bytes = 0;
  double flops[kPhases] = {};  // useful FLOPs per particle, per Phase
  mpm::Peak peak;
  mpm::GridPathCounts grid_paths;  // the grid update's tiles per path, after the warm-up step
  const Markers* markers = nullptr;
  std::string region[kPhases];  // "VARIANT/PHASE"
  double newton_per_step = -1, cg_per_step = -1;  // the implicit_step phase's (--hvp); -1: none
  bool timed_state_failed = false;  // the state after its timed steps failed check_timed_state
  mpm::RebinStats rebin;  // summed over the set-ups (each starts its own count)
  std::size_t peak_rss = 0;

  void add_rebin_stats() {
    if (const mpm::RebinStats* s = transfer ? transfer->rebin_stats() : nullptr) {
      rebin.sorts += s->sorts;
      rebin.rebuilds += s->rebuilds;
      rebin.moved += s->moved;
      rebin.relocated += s->relocated;
    }
  }

  // Back to the initial state every kResetSteps steps (the body would otherwise fall out of
  // the domain). Untimed, and so is the first binning after it: a simulation bins its
  // particles once at its start, and the `sort` phase measures what keeping the bins valid
  // costs per step (a full re-sort for variants that rebuild their bins every step).
  void maybe_reset() {
    if (steps_since_reset >= kResetSteps) {
      add_rebin_stats();
      transfer->set_up(*params, *scene);
      transfer->sort();
      steps_since_reset = 0;
    }
  }
};

double seconds_of(auto&& f) {
  const auto t0 = Clock::now();
  f();
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Every iteration is one full step (sort, p2g, grid, g2p) in simulation order; only the
// benchmark's own phase is timed (all of them for `step`), so each phase sees the state a
// real simulation gives it.
struct StepTimes {
  double phase[5] = {0, 0, 0, 0, 0};  // indexed by Phase
};

StepTimes timed_step(VariantRun& run) {
  mpm::Transfer& t = *run.transfer;
  StepTimes st;
  auto timed = [&](Phase p, auto&& f) {
    run.markers->start(run.region[int(p)]);
    st.phase[int(p)] = seconds_of(f);
    run.markers->stop(run.region[int(p)]);
  };
  timed(Phase::sort, [&] { t.sort(); });
  timed(Phase::p2g, [&] { t.p2g(); });
  timed(Phase::grid, [&] { t.grid_update(); });
  timed(Phase::g2p, [&] { t.g2p(); });
  st.phase[int(Phase::step)] = st.phase[0] + st.phase[1] + st.phase[2] + st.phase[3];
  return st;
}

void run_phase(benchmark::State& st, VariantRun* run, Phase phase) {
  const double n = double(run->scene->size());
  double total = 0;
  for (auto _ : st) {
    run->maybe_reset();
    const double s = timed_step(*run).phase[int(phase)];
    ++run->steps_since_reset;
    st.SetIterationTime(s);
    total += s;
  }
  const double it = double(st.iterations());
  st.counters["ns_per_particle"] = benchmark::Counter(total * 1e9 / (n * it));
  st.counters["particles_per_s"] = benchmark::Counter(n * it / total);
  // The sort does no floating-point work: no FLOP counters for it (their coefficient of
  // variation over repetitions would print as -nan%).
  if (run->flops[int(phase)] > 0) {
    const double gflops = run->flops[int(phase)] * n * it / total * 1e-9;
    st.counters["GFLOPS"] = benchmark::Counter(gflops);
    if (run->peak.gflops > 0) st.counters["FPU_util"] = benchmark::Counter(gflops / run->peak.gflops);
  }
}

// Iterations per repetition: enough for the phase to reach min_time of timed work, but no
// more full steps than fit in max_wall seconds (a cheap phase, such as the grid update of
// a large scene, would otherwise need hundreds of untimed steps).
benchmark::IterationCount iterations_for(double phase_s, double step_s, double min_time, double max_wall) {
  const double want = std::ceil(min_time / std::max(phase_s, 1e-9));
  const double cap = std::floor(max_wall / std::max(step_s, 1e-9));
  return benchmark::IterationCount(std::max(1.0, std::min(want, cap)));
}

// Untimed steps after a round's set-up: 1, 4, 7, 10 (then 3, 6, 9, ...) steps for rounds 0,
// 1, 2, 3, ..., so that the rounds time different parts of the 10-step reset cycle (the
// sort's work grows over it as the body speeds up) instead of all its first steps.
int warm_up_steps(int round) { return 1 + (3 * round) % kResetSteps; }

// A CSV row's identity; its repetitions are collected under it.
struct PhaseKey {
  std::string variant;
  Phase phase;
  bool operator<(const PhaseKey& o) const { return std::tie(variant, phase) < std::tie(o.variant, o.phase); }
};

// Console output as Google Benchmark prints it, but with repetitions collected for the CSV
// and only the median, min, max and cv aggregates shown.
// With --benchmark_out=FILE, every run also goes to `file` (Google Benchmark's own file
// output is reopened, and so emptied, by each RunSpecifiedBenchmarks call, one per variant:
// it would keep the last variant only).
class Reporter : public benchmark::ConsoleReporter {
 public:
  explicit Reporter(std::map<PhaseKey, std::vector<double>>* samples, benchmark::BenchmarkReporter* file = nullptr)
      : samples_(samples), file_(file) {}
  bool ReportContext(const Context& c) override {
    if (context_printed_) return true;
    context_printed_ = true;
    if (file_) file_->ReportContext(c);
    return ConsoleReporter::ReportContext(c);
  }
  void ReportRuns(const std::vector<Run>& runs) override {
    if (file_) file_->ReportRuns(runs);
    std::vector<Run> shown;
    for (const Run& r : runs) {
      if (r.run_type == Run::RT_Iteration && !r.error_occurred) {
        const std::string name = r.run_name.function_name;  // VARIANT/PHASE
        const auto slash = name.rfind('/');
        const auto it = r.counters.find("ns_per_particle");
        if (slash != std::string::npos && it != r.counters.end())
          (*samples_)[PhaseKey{name.substr(0, slash), parse_phase(name.substr(slash + 1))}].push_back(it->second.value);
      }
      const bool aggregate = r.run_type == Run::RT_Aggregate;
      const bool wanted = r.repetitions <= 1 ? !aggregate
                                             : aggregate && (r.aggregate_name == "median" || r.aggregate_name == "min" ||
                                                             r.aggregate_name == "max" || r.aggregate_name == "cv");
      if (wanted || r.error_occurred) shown.push_back(r);
    }
    if (!shown.empty()) ConsoleReporter::ReportRuns(shown);
  }

 private:
  static Phase parse_phase(const std::string& s) {
    for (Phase p : kAllPhases)
      if (s == phase_name(p)) return p;
    return Phase::step;
  }
  std::map<PhaseKey, std::vector<double>>* samples_;
  benchmark::BenchmarkReporter* file_;
  bool context_printed_ = false;
};

// --benchmark_out=FILE and --benchmark_out_format=json|console|csv, kept from Google
// Benchmark (see Reporter) and written by bench for the whole run.
struct FileOutput {
  std::string file;
  std::string format = "json";
  std::ofstream stream;
  std::unique_ptr<benchmark::BenchmarkReporter> reporter;
  void open() {
    if (file.empty()) return;
    if (format == "json")
      reporter = std::make_unique<benchmark::JSONReporter>();
    else if (format == "csv")
      reporter = std::make_unique<benchmark::CSVReporter>();
    else if (format == "console")
      reporter = std::make_unique<benchmark::ConsoleReporter>(benchmark::ConsoleReporter::OO_Tabular);
    else
      throw mpm::UsageError("--benchmark_out_format: unknown format '" + format + "' (json, console or csv)");
    stream.open(file);
    if (!stream) throw mpm::UsageError("--benchmark_out: cannot open '" + file + "' for writing");
    reporter->SetOutputStream(&stream);
    reporter->SetErrorStream(&stream);
  }
};

std::string csv_field(std::string_view s) {
  if (s.find_first_of(",\"\n") == std::string_view::npos) return std::string(s);
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

// The registry as a table (columns separated by spaces; `order` 2 = quadratic, 3 = cubic
// B-splines), or as CSV for scripts.
void print_list(bool csv, std::FILE* out) {
  if (csv) {
    fmt::print(out, "name,scheme,order,impl,layout,precision,isa,threading,available,summary\n");
    for (const mpm::VariantInfo* v : mpm::variants())
      fmt::print(out, "{},{},{},{},{},{},{},{},{},{}\n", v->name, mpm::to_string(v->scheme), v->order, v->impl,
                 mpm::to_string(v->layout), mpm::to_string(v->precision), mpm::to_string(v->isa),
                 mpm::to_string(v->threading), mpm::available(*v) ? "yes" : "no", csv_field(v->summary));
    return;
  }
  fmt::print(out, "{:<22} {:<7} {:<5} {:<9} {:<8} {:<5} {:<9} {:<7} {:<10} {}\n", "name", "scheme", "order", "impl", "layout",
             "prec", "isa", "threads", "available", "summary");
  for (const mpm::VariantInfo* v : mpm::variants())
    fmt::print(out, "{:<22} {:<7} {:<5} {:<9} {:<8} {:<5} {:<9} {:<7} {:<10} {}\n", v->name, mpm::to_string(v->scheme),
               v->order, v->impl, mpm::to_string(v->layout), mpm::to_string(v->precision), mpm::to_string(v->isa),
               mpm::to_string(v->threading), mpm::available(*v) ? "yes" : "no (cpu)", v->summary);
}

std::string default_variant() {
  for (const char* name : kPreferredDefaults)
    if (const mpm::VariantInfo* v = mpm::find_variant(name); v && mpm::available(*v)) return name;
  return "ref-mls";
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}


struct RunFacts {
  std::string scene = "benchmark";  // the scene file's name, or "benchmark"
  std::string model = "linear";
  std::string effects;             // effects_summary()
  std::string dispatch = "compiled";
  std::string hw_note;
  mpm::Quiet quiet;                 // other processes' CPU time while timing
  std::map<int, double> bandwidth;  // GB/s by thread count
  std::string arrangement;
  int cells = 0;
  std::size_t particles = 0;
  std::size_t grid_nodes = 0;
  int threads = 1;
  std::string date;
};

// Threads a variant runs on: its own count for threaded ones, 1 for serial ones.
int threads_of(const mpm::VariantInfo& v, const RunFacts& f) { return v.threading == mpm::Threading::serial ? 1 : f.threads; }

void write_csv(const std::string& file, const std::map<PhaseKey, std::vector<double>>& samples,
               const std::map<std::string, VariantRun>& runs, const std::map<std::string, std::size_t>& peak_rss,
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
               "samples,ci_low,ci_high,ci_coverage,load_before,load_after,other_cpu_cores,steal_cores,quiet_note\n");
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
      fmt::print(out,
                 "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{:.6g},{:.6g},{:.6g},{:.6g},{:.3g},{:.6g},{:.6g},{},{},{},{},{},{},{},{},"
                 "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                 v.name, mpm::to_string(v.scheme), v.order, v.impl, mpm::to_string(v.layout), mpm::to_string(v.precision),
                 mpm::to_string(v.isa), mpm::to_string(v.threading), phase_name(key.phase), f.arrangement, f.cells,
                 f.particles, f.grid_nodes, threads, values.size(), med,
                 *std::min_element(values.begin(), values.end()), *std::max_element(values.begin(), values.end()),
                 1e9 / med, r.verify_error, flops, gflops, measured(r.peak.gflops, "{:.6g}"), csv_field(r.peak.source),
                 measured(gflops / r.peak.gflops, "{:.4g}"), measured(f.bandwidth.count(threads) ? f.bandwidth.at(threads) : 0.0, "{:.4g}"),
                 hw_flops, csv_field(hw_note), r.state_bytes, peak_rss.at(key.variant), csv_field(mpm::cpu_model()),
                 csv_field(mpm::compiler_id()), csv_field(flags), mpm::git_revision(), f.date, csv_field(f.scene), f.model,
                 csv_field(f.effects), f.dispatch, fraction(r.grid_paths.plain), fraction(r.grid_paths.edge), iters(r.newton_per_step),
                 iters(r.cg_per_step), values.size(), ci_field(ci.low, "{:.6g}"), ci_field(ci.high, "{:.6g}"),
                 ci_field(ci.coverage, "{:.4f}"), quiet_field(f.quiet.load_before), quiet_field(f.quiet.load_after),
                 quiet_field(f.quiet.other_cores), quiet_field(f.quiet.steal_cores), csv_field(f.quiet.note()));
    }
  });
}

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
                   std::map<PhaseKey, std::vector<double>>& samples, const Options& o) {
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

// The short table at the end of a run: per variant and phase, the median ns per particle
// over the repetitions, their coefficient of variation, the FPU utilization, and the ratio
// to the first variant named (same phase), so that a side-by-side run reads at a glance.
std::size_t particles_of(const std::map<std::string, VariantRun>& runs, const mpm::VariantInfo* v) {
  return std::max<std::size_t>(1, runs.at(v->name).scene->size());
}

void print_summary(const std::vector<const mpm::VariantInfo*>& timed, const std::map<PhaseKey, std::vector<double>>& samples,
                   const std::map<std::string, VariantRun>& runs) {
  if (samples.empty()) return;
  const std::string first = timed.front()->name;
  // The repetitions: the explicit phases' count, and --hvp's own where they differ.
  std::map<std::size_t, std::vector<std::string>> reps;
  for (const auto& [k, v] : samples) {
    auto& names = reps[v.size()];
    if (std::find(names.begin(), names.end(), phase_name(k.phase)) == names.end()) names.push_back(phase_name(k.phase));
  }
  std::string counts;
  for (const auto& [n, names] : reps) {
    std::string list;
    for (const std::string& p : names) list += (list.empty() ? "" : ", ") + p;
    counts += fmt::format("{}{} ({})", counts.empty() ? "" : "; ", n, reps.size() > 1 ? list : "all phases");
  }
  fmt::print("\nsummary: ns per particle, median of the repetitions [{}]; cv = stddev / mean over them; 95% = the "
             "larger half-width of the median's 95 % interval (order statistics; '-' below 6 repetitions), '!' past "
             "+-5 %; util = useful FLOPs / measured peak; ratio = time / {}'s\n",
             counts, first);
  fmt::print("{:<22} {:<13} {:>10} {:>7} {:>8} {:>7} {:>8}\n", "variant", "phase", "median", "cv", "95%", "util", "ratio");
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
      wide += ci.exists && hw > 0.05;
      fmt::print("{:<22} {:<13} {:>10.2f} {:>6.1f}% {:>8} {:>7} {:>8}\n", v->name, phase_name(p), med,
                 x.size() > 1 ? 100 * std::sqrt(var) / mean : 0.0,
                 ci.exists ? fmt::format("{:.1f}%{}", 100 * hw, hw > 0.05 ? "!" : " ") : std::string("- "),
                 flops > 0 && r.peak.gflops > 0 ? fmt::format("{:.0f}%", 100 * flops / med / r.peak.gflops)
                                                : std::string("-"),
                 base != samples.end() ? fmt::format("{:.2f}x", med / median(base->second)) : std::string("-"));
    }
  if (wide > 0)
    fmt::print("summary: {} row(s) marked '!': their median's 95 % interval is wider than +-5 %; more repetitions "
               "(--benchmark_repetitions) or a quieter machine narrow it\n",
               wide);
  // What the timed sorts did (Transfer::rebin_stats), so that a cheap sort reads as what it is.
  for (const mpm::VariantInfo* v : timed) {
    const mpm::RebinStats& b = runs.at(v->name).rebin;
    if (b.sorts == 0) continue;
    fmt::print("{:<22} sort: {} sorts after a step, {} of them full rebuilds; {:.2f} % of the particles moved per sort "
               "otherwise; {} blocks outgrew their slots\n",
               v->name, b.sorts, b.rebuilds,
               b.sorts > b.rebuilds ? 100.0 * double(b.moved) / double(b.sorts - b.rebuilds) / double(particles_of(runs, v))
                                    : 0.0,
               b.relocated);
  }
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

// What bench times: the benchmark scene (docs/design.md §3, --cells, --arrangement) or a scene file.
struct TimedScene {
  mpm::SimParams params;
  mpm::Particles<double> particles;  // a scene file's, read up front; the benchmark's, generated later
  std::optional<mpm::LatticeSpec> benchmark;  // set for the benchmark scene
  std::string name = "benchmark";
  std::string arrangement;
  int cells = 0;  // N of an N^3-cell lattice; 0 for a particle file or a lattice that is no cube
};

// Reads a scene file and its particles, with simulate's checks (particles inside the domain
// and finite; for float variants, values and constants float holds). Throws UsageError
// naming the file, line and key (the scene reader's errors).
TimedScene read_timed_scene(const std::string& file, const std::vector<const mpm::VariantInfo*>& selected) {
  TimedScene ts;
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

bool is_benchmark_flag(const char* a) { return std::strncmp(a, "--benchmark_", 12) == 0 || std::strncmp(a, "--v=", 4) == 0; }

int run(int argc, char** argv) {
  // Google Benchmark's flags go to it, with this tool's defaults placed first so that the
  // user's own flags override them; the rest is parsed here.
  // Repetitions are bench's own (rounds, see --no-interleave): Google Benchmark runs each
  // registration as many times as bench asks it to.
  std::vector<std::string> gb_args = {argv[0], "--benchmark_counters_tabular=true"};
  int repetitions = 5;
  std::vector<std::string> own_args = {argv[0]};
  double min_time = 0.5;  // Google Benchmark's default; bench turns it into iteration counts
  FileOutput file_out;
  for (int i = 1; i < argc; ++i) {
    if (std::strncmp(argv[i], "--benchmark_out=", 16) == 0) {
      file_out.file = argv[i] + 16;
      continue;
    }
    if (std::strncmp(argv[i], "--benchmark_out_format=", 23) == 0) {
      file_out.format = argv[i] + 23;
      continue;
    }
    if (std::strncmp(argv[i], "--benchmark_repetitions=", 24) == 0) {
      char* end = nullptr;
      const long r = std::strtol(argv[i] + 24, &end, 10);
      if (end == argv[i] + 24 || *end != '\0' || r < 1 || r > 1000)
        throw mpm::UsageError(std::string("bad value in ") + argv[i] + " (an integer, 1 to 1000)");
      repetitions = int(r);
      continue;
    }
    (is_benchmark_flag(argv[i]) ? gb_args : own_args).push_back(argv[i]);
    if (std::strncmp(argv[i], "--benchmark_min_time=", 21) == 0) {
      char* end = nullptr;
      min_time = std::strtod(argv[i] + 21, &end);
      if (end == argv[i] + 21 || !(min_time > 0))
        throw mpm::UsageError(std::string("bad value in ") + argv[i] + " (seconds, > 0)");
    }
  }

  CLI::App app{
      "Times MPM P2G/G2P transfer variants on the MLS-MPM paper's benchmark setup\n"
      "(8 particles per cell, 100^3 cells, 8,000,000 particles, float, quadratic B-splines)."};
  app.footer(
      "Phases: p2g (stress, scatter; grid cleared first), grid (normalize, gravity, boundary), g2p (gather, F update,\n"
      "advection), step (all of them, and sort where a variant sorts). Counters: ns_per_particle and particles_per_s;\n"
      "Repetitions (--benchmark_repetitions=N, default 5) run in rounds: each round sets up and times every variant\n"
      "once, in an order rotated by one per round, after 1, 4, 7, 10, 3, ... untimed steps (so that the rounds see\n"
      "different parts of the 10-step reset cycle; --no-interleave: a variant's repetitions back to back). The summary\n"
      "at the end gives per variant and phase the median ns per particle, the coefficient of variation over the\n"
      "repetitions, the half-width of the median's 95 % interval (order statistics: needs 6 or more repetitions; the\n"
      "CSV's ci_low, ci_high, ci_coverage; '!' past +-5 %), the FPU utilization and the ratio to the first variant\n"
      "named, and what the sorts did.\n"
      "Every variant is checked against the double reference of its scheme first; a FAIL is not timed (exit 1).\n"
      "After its last round the state its timed steps left is checked (finite, total mass exact, and on the benchmark\n"
      "scene momentum = p0 + M g t to rounding); a FAIL there has no rows in the CSV (exit 1).\n"
      "Google Benchmark flags pass through, e.g. --benchmark_repetitions=9 --benchmark_filter=/p2g\n"
      "--benchmark_min_time=2 --benchmark_format=json --benchmark_out=FILE.\n"
      "--scene=FILE.toml times a scene file (README 'File formats'; its particles from its file or lattice, its\n"
      "material and effects) instead of the benchmark scene, phases as above. The check before timing runs the usual\n"
      "small problem with the scene's model and effects (its colliders moved and scaled with the body). The particle\n"
      "state is reset every 10 steps (and the clock of moving colliders with it). Without --scene: the benchmark.\n"
      "CSV columns after date: scene (file name or benchmark), model, effects (e.g. gravity+damping+collider:plane+\n"
      "boundary:slip, or none), dispatch (compiled, or lazy with --lazy-effects), grid_plain_tile_fraction and\n"
      "grid_edge_tile_fraction (the grid update's 4x4x8-node tiles with mass on each path after one step; empty where\n"
      "the update counts none). scripts/effects.sh sweeps one effect at a time from the benchmark scene.\n"
      "Exit status: 0 ok, 1 a variant failed verification, 2 bad input (flags, scene or particle file).");
  Options o;
  o.variant = default_variant();
  app.add_option("--variant", o.variant, "one name, a comma list, or all")->capture_default_str();
  app.add_flag("--list", o.list,
               "print the variants (name, scheme, B-spline order, layout, precision, ISA, threading, available) and exit; "
               "with --csv as CSV (header name,scheme,order,impl,layout,precision,isa,threading,available,summary), "
               "to stdout or to --csv=FILE");
  app.add_option("--cells", o.cells, "cube of N^3 cells at 8 particles per cell (100: the paper's 8M particles)")
      ->capture_default_str()
      ->check(CLI::Range(1, 100));
  app.add_option("--arrangement", o.arrangement, "particle arrangement: lattice, jittered, shuffled")
      ->capture_default_str()
      ->check(CLI::IsMember({"lattice", "jittered", "shuffled"}));
  app.add_option("--threads", o.threads, "TBB thread limit (0: all cores)")->capture_default_str()->check(CLI::NonNegativeNumber);
  CLI::Option* csv_opt =
      app.add_option("--csv", o.csv, "write a tidy CSV, one row per variant and phase (with --list: the registry)")
          ->expected(0, 1);
  CLI::Option* scene_opt =
      app.add_option("--scene", o.scene,
                     "time this scene file (TOML) instead of the benchmark scene: its particles (file or lattice), "
                     "material and effects; its [time] steps are ignored (bench runs as many as timing needs)");
  app.add_flag("--lazy-effects", o.lazy_effects,
               "run the grid update the lazy way: one kernel that tests each effect's flag at every node, instead of the "
               "instantiation compiled for the scene's effects (measures what compiling them in saves)");
  app.add_flag("--no-interleave", o.no_interleave,
               "run each variant's repetitions back to back (one set-up per variant) instead of in rounds: by default "
               "every repetition is a round that sets up and times each variant once, in an order rotated from round "
               "to round, so that a slow minute of a shared machine hits every variant alike");
  app.add_flag("--hvp", o.hvp, "also time implicit MLS-MPM for the variants with implicit ops (ref-mls, avx2-mls): "
               "phases hvp (one Hessian action: ns per particle, 1495 useful FLOPs per particle counted, utilization) "
               "and implicit_step (one backward-Euler step from the scene with a shear wave added to its velocities; "
               "Newton and CG iterations per step in the CSV's newton_per_step, cg_per_step), in the CSV and summary");
  app.add_option("--hvp-reps", o.hvp_reps, "Hessian actions timed per variant with --hvp (repetitions of phase hvp)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--implicit-steps", o.implicit_steps,
                 "backward-Euler steps timed per variant with --hvp (repetitions of phase implicit_step)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_flag("--require-quiet", o.require_quiet,
               "fail (exit 1, no CSV written) when other processes took more than a tenth of a core, or the "
               "hypervisor stole as much, while the variants were timed (scripts/reproduce-results.sh uses it); "
               "without it such a run only warns. The CSV records it either way (load_before, load_after, "
               "other_cpu_cores, steal_cores, quiet_note)");
  app.add_flag("--allow-noisy", o.allow_noisy,
               "with --require-quiet: write the results of a noisy run anyway, the warning in their quiet_note");
  app.add_flag("--no-peak", o.no_peak,
               "skip measuring the FMA peak and the memory bandwidth (about 13 s here): the CSV's peak_gflops, "
               "fpu_utilization and bandwidth_gbs are then empty (for sweeps that compare times only)");
  std::vector<char*> own_argv;
  for (auto& a : own_args) own_argv.push_back(a.data());
  try {
    app.parse(int(own_argv.size()), own_argv.data());
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }

  if (o.list) {
    if (csv_opt->count() == 0 || o.csv.empty())
      print_list(csv_opt->count() > 0, stdout);
    else
      mpm::write_file_atomically(o.csv, [](std::FILE* f) { print_list(true, f); });
    return 0;
  }
  if (csv_opt->count() > 0 && o.csv.empty()) throw mpm::UsageError("--csv needs a file name: --csv=FILE");
  if (scene_opt->count() > 0) {
    if (o.scene.empty()) throw mpm::UsageError("--scene needs a file name: --scene=FILE.toml");
    for (const char* flag : {"--cells", "--arrangement"})
      if (app.get_option(flag)->count() > 0)
        throw mpm::UsageError(std::string(flag) + " sets up the benchmark scene; with --scene the scene file gives the particles");
  }

  std::vector<const mpm::VariantInfo*> selected = mpm::select_variants(o.variant);
  if (o.variant != "all") {
    for (const mpm::VariantInfo* v : selected) mpm::make_variant(*v);  // refuses an unavailable one, clearly
  } else {
    std::erase_if(selected, [](const mpm::VariantInfo* v) {
      if (!mpm::available(*v)) fmt::print(stderr, "bench: skipping {}: this processor lacks {}\n", v->name, mpm::to_string(v->isa));
      return !mpm::available(*v);
    });
  }
  if (!o.csv.empty()) {
    const auto parent = std::filesystem::absolute(o.csv).parent_path();
    if (!std::filesystem::is_directory(parent)) throw mpm::UsageError("--csv: folder '" + parent.string() + "' does not exist");
  }

  file_out.open();  // before anything is measured: a bad --benchmark_out fails at once

  // What is timed: the scene file, read (and checked) before anything is measured, or the
  // benchmark scene, whose particles are generated after verification as before.
  TimedScene ts;
  if (!o.scene.empty()) {
    ts = read_timed_scene(o.scene, selected);
  } else {
    ts.params = mpm::benchmark_params(o.cells);
    ts.benchmark = mpm::benchmark_lattice(o.cells, mpm::parse_arrangement(o.arrangement));
    ts.arrangement = o.arrangement;
    ts.cells = o.cells;
  }
  ts.params.effects.lazy = o.lazy_effects;
  const mpm::Model model = ts.params.material.model;

  std::vector<char*> gb_argv;
  for (auto& a : gb_args) gb_argv.push_back(a.data());
  int gb_argc = int(gb_argv.size());
  benchmark::Initialize(&gb_argc, gb_argv.data());
  if (benchmark::ReportUnrecognizedArguments(gb_argc, gb_argv.data())) return 2;

  std::unique_ptr<tbb::global_control> limit;
  if (o.threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, o.threads);
  RunFacts facts;
  facts.threads = o.threads > 0 ? o.threads : tbb::info::default_concurrency();
  facts.arrangement = ts.arrangement;
  facts.cells = ts.cells;
  facts.scene = ts.name;
  facts.model = std::string(mpm::to_string(model));
  facts.effects = effects_summary(ts.params.effects);
  facts.dispatch = ts.params.effects.lazy ? "lazy" : "compiled";
  facts.date = mpm::utc_now();

  benchmark::AddCustomContext("cpu_model", mpm::cpu_model());
  benchmark::AddCustomContext("compiler", mpm::compiler_id());
  benchmark::AddCustomContext("flags", mpm::build_flags());
  benchmark::AddCustomContext("git_revision", mpm::git_revision());
  benchmark::AddCustomContext("threads", std::to_string(facts.threads));
  benchmark::AddCustomContext(
      "scene", ts.benchmark ? fmt::format("{}^3 cells, 8 per cell, {}", o.cells, o.arrangement)
                            : fmt::format("{}: {} particles ({}), model {}, effects {}", ts.name, ts.particles.size(),
                                          ts.arrangement, facts.model, facts.effects));
  if (!ts.benchmark || ts.params.effects.lazy) benchmark::AddCustomContext("dispatch", facts.dispatch);

  // Verification first: a variant that fails is never timed.
  std::map<std::string, VariantRun> runs;
  std::vector<const mpm::VariantInfo*> timed;
  bool any_failed = false;
  // A scene is checked on the verification problem with its material and effects; the
  // benchmark scene on the problem itself (a slip boundary, gravity, linear).
  std::optional<mpm::VerifyProblem> scene_problem;
  if (!ts.benchmark || ts.params.effects.lazy) scene_problem = verification_for_scene(ts.params, ts.particles);
  for (const mpm::VariantInfo* v : selected) {
    const mpm::VerifyResult r =
        scene_problem ? mpm::verify_against_reference(*v, *scene_problem) : mpm::verify_against_reference(*v);
    const bool is_ref = v == &mpm::reference_for(*v);
    fmt::print(stderr, "bench: verify {:<20} vs {:<9} max rel. error {:.2e} (tolerance {:.0e}) {}\n", v->name,
               mpm::reference_for(*v).name, r.deviation.max(), r.tolerance,
               is_ref ? "(is the reference)" : r.ok ? "ok" : "FAIL");
    if (!r.ok) {
      fmt::print(stderr, "bench: {} FAILED verification (x {:.2e}, v {:.2e}, C {:.2e}, F {:.2e}); not timed\n", v->name,
                 r.deviation.x, r.deviation.v, r.deviation.C, r.deviation.F);
      any_failed = true;
      continue;
    }
    runs[v->name].info = v;
    runs[v->name].verify_error = r.deviation.max();
    timed.push_back(v);
  }

  // Useful FLOPs (counted) and the peak of each instruction set and thread count in use.
  std::map<std::pair<mpm::Scheme, int>, mpm::FlopCounts> counts;
  fmt::print(stderr, "bench: useful FLOPs ({}):\n", mpm::flop_convention());
  for (const mpm::VariantInfo* v : timed) {
    const auto key = std::make_pair(v->scheme, v->order);
    if (counts.count(key)) continue;
    const mpm::FlopCounts c = counts[key] = mpm::count_flops(v->scheme, v->order, model);
    fmt::print(stderr, "bench:   {:<7} {:<9} {}p2g {:g} and g2p {:g} per particle, grid update {:g} per node with mass\n",
               mpm::to_string(v->scheme), mpm::order_name(v->order),
               model == mpm::Model::linear ? std::string() : fmt::format("{} ", mpm::to_string(model)), c.p2g, c.g2p,
               c.grid_node);
  }
  std::map<std::pair<mpm::Isa, int>, mpm::Peak> peaks;
  for (const mpm::VariantInfo* v : timed) {
    const int threads = threads_of(*v, facts);
    auto key = std::make_pair(v->isa, threads);
    if (peaks.count(key)) continue;
    if (o.no_peak) {
      peaks[key].source = "not measured (--no-peak)";
      continue;
    }
    const mpm::Peak pk = mpm::measure_peak(v->isa, threads);
    peaks[key] = pk;
    fmt::print(stderr, "bench: peak {} x {} thread(s): {:.1f} GFLOP/s from {} (built-in FMA chain {:.1f}{})\n", pk.kernel,
               threads, pk.gflops, pk.source, pk.builtin_gflops,
               pk.likwid_gflops ? fmt::format(", likwid-bench {:.1f}", *pk.likwid_gflops) : std::string(", no likwid-bench"));
  }
  for (const auto& [key, pk] : peaks)
    if (!o.no_peak && !facts.bandwidth.count(key.second)) {
      const mpm::Bandwidth bw = mpm::measure_bandwidth(key.second);
      facts.bandwidth[key.second] = bw.gbytes_per_s;
      fmt::print(stderr, "bench: memory bandwidth x {} thread(s): {:.1f} GB/s from {}\n", key.second, bw.gbytes_per_s, bw.source);
    }
  facts.hw_note = mpm::hardware_counter_status();
  fmt::print(stderr, "bench: hardware FLOPs: {}\n", facts.hw_note);
  const Markers markers;

  const mpm::SimParams& params = ts.params;
  mpm::Particles<double>& scene = ts.particles;
  if (ts.benchmark) {
    fmt::print(stderr, "bench: generating the scene: {}^3 cells x 8 = {} particles ({}) ...", o.cells,
               std::size_t(o.cells) * o.cells * o.cells * 8, o.arrangement);
    std::fflush(stderr);
    const double gen_s = seconds_of([&] { scene = mpm::make_lattice(*ts.benchmark, params.dx); });
    fmt::print(stderr, " {:.1f} s\n", gen_s);
  } else {
    fmt::print(stderr, "bench: scene {}: {} particles ({}), model {}, effects {}, {} dispatch\n", o.scene, scene.size(),
               ts.arrangement, facts.model, facts.effects, facts.dispatch);
  }
  facts.particles = scene.size();
  {
    mpm::DenseGrid<float> g;
    g.allocate(params.domain, params.dx);
    facts.grid_nodes = g.nodes();
  }

  std::map<PhaseKey, std::vector<double>> samples;
  Reporter reporter(&samples, file_out.reporter.get());
  for (const mpm::VariantInfo* v : timed) {
    VariantRun& run = runs[v->name];
    run.params = &params;
    run.scene = &scene;
    run.markers = &markers;
    run.peak = peaks.at({v->isa, threads_of(*v, facts)});
    for (Phase p : kAllPhases)
      run.region[int(p)] = fmt::format("{}/{}", v->name, phase_name(p));
  }
  // Rounds: each sets up every variant afresh and times it once (one repetition of each of
  // its phases), the order rotated by one from round to round; --no-interleave makes it one
  // round of all the repetitions per variant.
  const int rounds = o.no_interleave ? 1 : repetitions;
  const int reps_per_round = o.no_interleave ? repetitions : 1;
  const mpm::CpuSnapshot quiet_start = mpm::cpu_snapshot();
  for (int round = 0; round < rounds; ++round) {
    if (rounds > 1) fmt::print(stderr, "bench: round {} of {}\n", round + 1, rounds);
    for (std::size_t k = 0; k < timed.size(); ++k) {
      const mpm::VariantInfo* v = timed[(k + std::size_t(round)) % timed.size()];
      VariantRun& run = runs[v->name];
      mpm::reset_peak_rss();
      fmt::print(stderr, "bench: {}: set-up ...", v->name);
      std::fflush(stderr);
      const double setup_s = seconds_of([&] {
        run.transfer = mpm::make_variant(*v);
        run.transfer->set_up(params, scene);
      });
      const StepTimes warm = timed_step(run);
      const double warm_s = warm.phase[int(Phase::step)];
      run.steps_since_reset = 1;
      // (At most about max_wall seconds of them: a slow variant starts earlier in the cycle.)
      const double warm_cap = std::max(3.0, 6 * min_time);
      double warmed = warm_s;
      for (int w = 1; w < warm_up_steps(o.no_interleave ? 0 : round) && warmed < warm_cap; ++w) {
        run.maybe_reset();
        warmed += timed_step(run).phase[int(Phase::step)];
        ++run.steps_since_reset;
      }
      if (round == 0) {
        run.grid_paths = run.transfer->grid_paths();
        // Useful FLOPs per particle of each phase; the grid update's are per node with mass.
        mpm::DenseGrid<double> g;
        run.transfer->read_grid(g);
        std::size_t with_mass = 0;
        for (std::size_t i = 0; i < g.nodes(); ++i) with_mass += g.node(std::ptrdiff_t(i))[3] > 0;
        const mpm::FlopCounts& c = counts.at({v->scheme, v->order});
        run.flops[int(Phase::p2g)] = c.p2g;
        run.flops[int(Phase::g2p)] = c.g2p;
        run.flops[int(Phase::grid)] = c.grid_node * double(with_mass) / double(scene.size());
        run.flops[int(Phase::step)] = run.flops[1] + run.flops[2] + run.flops[3];
        run.state_bytes = run.transfer->state_bytes();
      }
      fmt::print(stderr, " {:.1f} s, warm-up step {:.2f} s{}\n", setup_s, warm_s,
                 v->threading == mpm::Threading::serial && facts.threads > 1 ? " (single-threaded variant)" : "");

      std::vector<Phase> phases = {Phase::p2g, Phase::grid, Phase::g2p, Phase::step};
      if (run.transfer->has_sort()) phases.insert(phases.begin(), Phase::sort);
      for (Phase p : phases)
        benchmark::RegisterBenchmark(fmt::format("{}/{}", v->name, phase_name(p)).c_str(),
                                     [&run, p](benchmark::State& st) { run_phase(st, &run, p); })
            ->UseManualTime()
            ->Repetitions(reps_per_round)
            ->Iterations(iterations_for(warm.phase[int(p)], warm_s, min_time, std::max(3.0, 6 * min_time)))
            ->Unit(benchmark::kMillisecond)
            ->ComputeStatistics("min", [](const std::vector<double>& x) { return *std::min_element(x.begin(), x.end()); })
            ->ComputeStatistics("max", [](const std::vector<double>& x) { return *std::max_element(x.begin(), x.end()); });
      benchmark::RunSpecifiedBenchmarks(&reporter);
      benchmark::ClearRegisteredBenchmarks();
      // The peak memory first: the checks below read a double copy of the state.
      run.peak_rss = std::max(run.peak_rss, mpm::peak_rss_bytes());
      const bool last_round = round + 1 == rounds;
      if (!ts.benchmark || last_round) {
        mpm::Particles<double> now;
        run.transfer->read_particles(now);
        // A scene file may be one that leaves its domain within the steps between resets.
        if (!ts.benchmark)
          if (auto bad = mpm::find_bad_particle(now, params.domain))
            fmt::print(stderr, "bench: warning: {} on {}: after the timed steps particle {}: {}; the times are not those of "
                       "a sound simulation\n", v->name, ts.name, bad->index, bad->what);
        // The state the timed steps left (mpm/harness/timed_state.hpp), after the last round.
        if (last_round) {
          const mpm::TimedStateCheck c = mpm::check_timed_state(scene, now, run.steps_since_reset, params, v->precision);
          if (c.ok) {
            fmt::print(stderr, "bench: {}: timed state ok: {}\n", v->name, c.what);
          } else {
            fmt::print(stderr, "bench: FAIL {}: the state after its timed steps: {}; its times are not reported\n", v->name,
                       c.what);
            run.timed_state_failed = true;
            any_failed = true;
          }
        }
      }
      run.add_rebin_stats();
      run.transfer.reset();
    }
  }
  std::map<std::string, std::size_t> peak_rss;
  for (const auto& [name, run] : runs) peak_rss[name] = run.peak_rss;
  benchmark::Shutdown();
  if (file_out.reporter) file_out.reporter->Finalize();
  if (o.hvp) time_implicit(timed, params, scene, runs, samples, o);
  // A variant whose timed state failed its check has no figures: drop all its samples.
  for (auto it = samples.begin(); it != samples.end();)
    it = runs.at(it->first.variant).timed_state_failed ? samples.erase(it) : std::next(it);
  facts.quiet = mpm::quiet_between(quiet_start, mpm::cpu_snapshot());
  print_summary(timed, samples, runs);
  fmt::print("summary: {}\n", facts.quiet.note());
  if (facts.quiet.noisy()) {
    fmt::print(stderr, "bench: warning: {}\n", facts.quiet.note());
    if (o.require_quiet && !o.allow_noisy) {
      fmt::print(stderr, "bench: error: --require-quiet: the machine was not quiet while timing; nothing written "
                         "(run again on a quiet machine, or add --allow-noisy to keep these results marked as noisy)\n");
      return 1;
    }
  }

  if (!o.csv.empty() && !samples.empty()) {
    write_csv(o.csv, samples, runs, peak_rss, facts, markers);
    fmt::print(stderr, "bench: wrote {}\n", o.csv);
  }
  return any_failed ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const mpm::UsageError& e) {
    fmt::print(stderr, "bench: error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "bench: error: {}\n", e.what());
    return 2;
  }
}
