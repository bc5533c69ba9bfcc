// The measurement protocol (docs/design.md §12). Read this file to know what a number in
// bench's CSV means.
//
// A sample is a stretch of whole steps of one variant: on the steady setup at least
// --benchmark_min_time seconds of them, on the falling setup and on scene files whole reset
// cycles (their cost grows along a cycle, so any other stretch would weigh its steps
// unevenly). Each step runs sort, p2g, grid update and g2p in simulation order; each phase
// has its own clock, and the step has one around all of them. A sample's value for a phase
// is that phase's time summed over the sample's steps, per particle and step; its `step`
// value is the steps' own clock. So every phase of a sample comes from the same steps, and
// step = sum of the phases up to the clock's own cost between them (`clock_gap`, checked).
// Resets to the initial state between cycles (set-up and the first binning, as a simulation
// bins once at its start; on the steady setup also 4 settling steps, timed_scene.cpp) are
// outside every clock.
//
// Samples are taken in rounds: each round sets every variant up afresh, runs its untimed
// warm-up and takes one sample, the variants in an order rotated by one per round, so that a
// slow minute of a shared machine falls on all of them alike. A variant stops when the 95 %
// interval of its step, p2g and g2p medians (order statistics, mpm/harness/stats.hpp) is
// within --ci-target of each median, its step median is within 1 % of the sum of its phase
// medians, and it has --min-samples; or at --max-samples; or, once
// it has --min-samples, when its own samples have taken --max-seconds of wall time. --benchmark_repetitions=N
// takes exactly N samples. After a variant's last sample, outside every clock and the
// peak-memory window, the state its timed steps left is checked (mpm/harness/timed_state.hpp).
#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "bench.hpp"
#include "gbench_glue.hpp"
#include "markers.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/harness/stats.hpp"
#include "mpm/harness/sysinfo.hpp"
#include "mpm/harness/timed_state.hpp"

namespace bench {
namespace {

using Clock = std::chrono::steady_clock;
constexpr Phase kSamplePhases[5] = {Phase::sort, Phase::p2g, Phase::grid, Phase::g2p, Phase::step};  // a sample's values
constexpr Phase kHeadline[3] = {Phase::step, Phase::p2g, Phase::g2p};  // the medians whose intervals stop sampling
// Whether phase p of a run is one whose interval stops sampling: a fused variant's P2G row
// times an empty call (its G2P does both transfers), a few ten-thousandths of a nanosecond
// whose interval never narrows: it kept avx2-mls-fused sampling to the cap.
bool headline(const VariantRun& run, Phase p) { return !(p == Phase::p2g && run.fused); }

double seconds_between(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// The relative half-width of a row's median's 95 % interval: INFINITY below the samples an
// interval needs, NaN for a row the variant does not have (a sort of a variant that does not sort).
double half_width(const Samples& s, const std::string& variant, Phase p) {
  const auto it = s.find(PhaseKey{variant, p});
  if (it == s.end()) return NAN;
  const mpm::MedianInterval ci = mpm::median_interval(it->second);
  return ci.exists ? mpm::relative_half_width(ci, median(it->second)) : INFINITY;
}

struct StepTimes {
  double phase[5] = {};  // sort, p2g, grid, g2p on their own clocks; step on the clock around them
};

// One step in simulation order (the likwid regions open and close inside the step's clock,
// outside the phase's).
StepTimes timed_step(VariantRun& run, const Markers& markers) {
  mpm::Transfer& t = *run.transfer;
  StepTimes st;
  const auto timed = [&](Phase p, auto&& f) {
    markers.start(run.region[int(p)]);
    const auto a = Clock::now();
    f();
    const auto b = Clock::now();
    markers.stop(run.region[int(p)]);
    st.phase[int(p)] = seconds_between(a, b);
  };
  const auto begin = Clock::now();
  timed(Phase::sort, [&] { t.sort(); });
  timed(Phase::p2g, [&] { t.p2g(); });
  timed(Phase::grid, [&] { t.grid_update(); });
  timed(Phase::g2p, [&] { t.g2p(); });
  st.phase[int(Phase::step)] = seconds_between(begin, Clock::now());
  return st;
}

void add_rebin_stats(VariantRun& run) {
  if (const mpm::RebinStats* s = run.transfer ? run.transfer->rebin_stats() : nullptr) {
    run.rebin.sorts += s->sorts;
    run.rebin.rebuilds += s->rebuilds;
    run.rebin.moved += s->moved;
    run.rebin.relocated += s->relocated;
  }
}

// The initial state, binned (untimed: a simulation bins its particles once at its start, and
// the `sort` phase measures what keeping the bins valid costs per step), then, for a variant
// that bins its particles, the setup's settling steps (untimed: on the steady setup the
// first steps after binning run in an order of the particles that a long simulation does
// not have, timed_scene.cpp; a variant that does not bin keeps its particles' order, and
// a reset gives it no such state).
void fresh_start(VariantRun& run, const TimedScene& ts) {
  add_rebin_stats(run);
  run.transfer->set_up(ts.params, ts.particles);
  run.transfer->sort();
  run.steps_since_reset = 0;
  const int settle = run.transfer->has_sort() ? ts.settle_steps : 0;
  for (int s = 0; s < settle; ++s) {
    run.transfer->step();
    ++run.steps_since_reset;
  }
}

class Sampler {
 public:
  Sampler(std::map<std::string, VariantRun>& runs, const TimedScene& ts,
          const std::map<std::pair<mpm::Scheme, int>, mpm::FlopCounts>& counts, const Options& o, const Markers& markers,
          Reporter& reporter, Timing& out)
      : runs_(runs), ts_(ts), counts_(counts), o_(o), markers_(markers), reporter_(reporter), out_(out) {}

  // Sets the variant up, runs its warm-up, takes one sample (all of them with
  // --no-interleave), checks its state if that was its last, and frees it.
  void visit(const mpm::VariantInfo& v, int round) {
    VariantRun& run = runs_.at(v.name);
    mpm::reset_peak_rss();
    fmt::print(stderr, "bench: {}: set-up ...", v.name);
    std::fflush(stderr);
    const double setup_s = seconds_of([&] {
      run.transfer = mpm::make_variant(v);
      fresh_start(run, ts_);
    });
    if (ts_.setup == Setup::file && run.samples_taken == 0) {
      // A scene file's cycle, once, untimed, checked after every step: a scene that blows up
      // (a dt past the explicit limit) is a FAIL here, before a particle outside the grid
      // can be scattered in a timed step.
      if (const std::string why = dry_cycle(run); !why.empty()) {
        fmt::print(stderr, " FAIL\nbench: FAIL {} on {}: {}; not timed\n", v.name, ts_.name, why);
        run.timed_state_failed = true;
        out_.any_failed = true;
        run.done = true;
        run.transfer.reset();
        return;
      }
      // Afresh, and the peak-memory window with it: the check's steps grew the arrays.
      run.transfer.reset();
      mpm::reset_peak_rss();
      run.transfer = mpm::make_variant(v);
      fresh_start(run, ts_);
    }
    // Warm-up, untimed: the first touch of every array (after the settling steps, if any),
    // then on the steady setup, for a variant that bins, 0 to 3 more steps by round, so that
    // its samples start at different places in the cycle (the sort's work varies along it).
    const StepTimes warm = timed_step(run, markers_);
    ++run.steps_since_reset;
    if (run.samples_taken == 0) first_round_facts(run, v);
    double step_s = warm.phase[int(Phase::step)];
    if (ts_.whole_cycles) {
      fresh_start(run, ts_);
    } else {
      for (int w = 0; w < (run.transfer->has_sort() ? round % 4 : 0); ++w) {
        maybe_reset(run);
        step_s = timed_step(run, markers_).phase[int(Phase::step)];
        ++run.steps_since_reset;
      }
    }
    if (run.steps_per_sample == 0) run.steps_per_sample = steps_per_sample(step_s);
    fmt::print(stderr, " {:.1f} s, warm-up step {:.3g} s; samples of {} step(s){}\n", setup_s,
               warm.phase[int(Phase::step)], run.steps_per_sample,
               v.threading == mpm::Threading::serial && o_.threads != 1 ? " (single-threaded variant)" : "");
    do {
      run.sampling_s += seconds_of([&] { take_sample(run, v); });
      run.done = finished(run);
    } while (o_.no_interleave && !run.done);
    run.peak_rss = std::max(run.peak_rss, mpm::peak_rss_bytes());  // before the check's double copy
    if (run.done) check_state(run, v);
    add_rebin_stats(run);
    run.transfer.reset();
  }

  void start_clock() { t0_ = Clock::now(); }
  double seconds_of_sampling() const { return seconds_between(t0_, Clock::now()); }

 private:
  // One reset cycle of steps from the fresh start, with every particle checked after each:
  // what went wrong first, or "" when nothing did.
  std::string dry_cycle(VariantRun& run) const {
    mpm::Particles<double> now;
    for (int k = run.steps_since_reset; k < ts_.reset_steps; ++k) {
      run.transfer->step();
      run.transfer->read_particles(now);
      if (auto bad = mpm::find_bad_particle(now, ts_.params.domain))
        return fmt::format("in an untimed check of one reset cycle, step {}: particle {}: {} (the scene is not stable "
                           "at dt = {:g}; simulate prints its CFL estimate)",
                           k + 1, bad->index, bad->what, ts_.params.dt);
    }
    return "";
  }

  void maybe_reset(VariantRun& run) {
    if (run.steps_since_reset >= ts_.reset_steps) fresh_start(run, ts_);
  }

  // Steps per sample: whole cycles or a stretch of at least min_time of timed work; at most
  // about max(3 s, 6 min_time) of steps (beyond one cycle where cycles are whole).
  int steps_per_sample(double step_s) const {
    const double s = std::max(step_s, 1e-9), cap_s = std::max(3.0, 6 * o_.min_time);
    const double want = std::ceil(o_.min_time / s), cap = std::max(1.0, std::floor(cap_s / s));
    const double steps = std::min(want, cap);
    if (!ts_.whole_cycles) return int(std::clamp(steps, 1.0, 1e6));
    const double cycles = std::clamp(std::ceil(steps / ts_.reset_steps), 1.0, 1e6 / ts_.reset_steps);
    return int(cycles) * ts_.reset_steps;
  }

  // Useful FLOPs per particle of each phase (the grid update's per node with mass, after the
  // warm-up step), the grid update's paths and the state's size.
  void first_round_facts(VariantRun& run, const mpm::VariantInfo& v) {
    run.grid_paths = run.transfer->grid_paths();
    std::size_t with_mass = 0;  // over every grid the variant has (the compact kernel's two)
    for (int k = 0; k < run.transfer->grid_count(); ++k) {
      mpm::DenseGrid<double> g;
      run.transfer->read_grid_of(k, g);
      for (std::size_t i = 0; i < g.nodes(); ++i) with_mass += g.node(std::ptrdiff_t(i))[3] > 0;
    }
    const mpm::FlopCounts& c = counts_.at({v.scheme, v.order});
    run.flops[int(Phase::p2g)] = c.p2g;
    run.flops[int(Phase::g2p)] = c.g2p;
    run.flops[int(Phase::grid)] = c.grid_node * double(with_mass) / double(ts_.particles.size());
    run.fused = run.transfer->fused_p2g();
    if (run.fused) {  // the next step's P2G is done inside G2P's pass
      run.flops[int(Phase::g2p)] += run.flops[int(Phase::p2g)];
      run.flops[int(Phase::p2g)] = 0;
    }
    run.flops[int(Phase::step)] = run.flops[int(Phase::p2g)] + run.flops[int(Phase::grid)] + run.flops[int(Phase::g2p)];
    run.state_bytes = run.transfer->state_bytes();
    run.traffic = run.transfer->traffic();
    run.mass_nodes = with_mass;
  }

  // One sample: a Google Benchmark run of steps_per_sample iterations, one step each.
  void take_sample(VariantRun& run, const mpm::VariantInfo& v) {
    const double n = double(ts_.particles.size());
    const bool sorts = run.transfer->has_sort();
    const int sample = run.samples_taken;
    double total[5] = {};
    long steps = 0;
    const auto per_step = [&](Phase p) { return total[int(p)] * 1e9 / (n * double(steps)); };  // ns per particle and step
    const auto body = [&](benchmark::State& st) {
      for (auto _ : st) {
        maybe_reset(run);
        const mpm::RebinStats* rs = run.transfer->rebin_stats();
        const mpm::RebinStats before = rs ? *rs : mpm::RebinStats{};
        const int cycle_step = run.steps_since_reset;
        const StepTimes s = timed_step(run, markers_);
        ++run.steps_since_reset;
        st.SetIterationTime(s.phase[int(Phase::step)]);
        for (int p = 0; p < 5; ++p) total[p] += s.phase[p];
        if (!o_.steps_csv.empty()) {
          StepRecord r{v.name, sample, int(steps), cycle_step};
          for (int p = 0; p < 5; ++p) r.ns[p] = s.phase[p] * 1e9 / n;
          if (rs && rs->sorts > before.sorts && rs->rebuilds == before.rebuilds)
            r.block_change_fraction = double(rs->moved - before.moved) / n;
          out_.steps.push_back(std::move(r));
        }
        ++steps;
      }
      // (sort_ns is 0 for a variant that does not sort, so that every sample prints under one header.)
      for (Phase p : kSamplePhases) st.counters[fmt::format("{}_ns", phase_name(p))] = benchmark::Counter(per_step(p));
      st.counters["particles_per_s"] = benchmark::Counter(n * double(steps) / total[int(Phase::step)]);
    };
    benchmark::RegisterBenchmark(fmt::format("{}/sample", v.name).c_str(), body)
        ->UseManualTime()
        ->Iterations(run.steps_per_sample)
        ->Repetitions(1)
        ->Unit(benchmark::kMillisecond);
    benchmark::RunSpecifiedBenchmarks(&reporter_);
    benchmark::ClearRegisteredBenchmarks();
    if (steps == 0) throw std::runtime_error(fmt::format("Google Benchmark ran no steps of {}", v.name));
    for (Phase p : kSamplePhases)
      if (p != Phase::sort || sorts) out_.samples[PhaseKey{v.name, p}].push_back(per_step(p));
    const double inner = total[0] + total[1] + total[2] + total[3];
    run.clock_gap = std::max(run.clock_gap, std::fabs(total[int(Phase::step)] - inner) / total[int(Phase::step)]);
    ++run.samples_taken;
  }

  // The headline medians' intervals within --ci-target, and the step median within 1 % of
  // the sum of its phases' medians (each sample's step is their sum up to the clocks' cost;
  // the medians agree once the samples' spread is small).
  bool converged(const VariantRun& run) const {
    if (std::fabs(phase_sum_deviation(out_.samples, run.info->name)) > 0.01) return false;
    for (Phase p : kHeadline)
      if (headline(run, p) && half_width(out_.samples, run.info->name, p) > o_.ci_target) return false;  // (NaN: no such row)
    return true;
  }

  // Each variant's own cap: --max-seconds of its own samples' wall time, so that a run of many
  // variants gives each as long as a run of one would (a cap on the whole run left 25
  // variants at 6 samples each).
  bool finished(const VariantRun& run) const {
    const int n = run.samples_taken;
    if (o_.fixed_samples > 0) return n >= o_.fixed_samples;
    if (n >= o_.max_samples) return true;
    return n >= o_.min_samples && (converged(run) || run.sampling_s >= o_.max_seconds);
  }

  // The state the timed steps left (mpm/harness/timed_state.hpp), after the variant's last sample.
  void check_state(VariantRun& run, const mpm::VariantInfo& v) {
    mpm::Particles<double> now;
    run.transfer->read_particles(now);
    run.max_cells_per_step = mpm::max_cells_per_step(now, ts_.params);
    // A scene file may be one that leaves its domain within the steps between resets.
    if (ts_.setup == Setup::file)
      if (auto bad = mpm::find_bad_particle(now, ts_.params.domain))
        fmt::print(stderr, "bench: warning: {} on {}: after the timed steps particle {}: {}; the times are not those of "
                   "a sound simulation\n", v.name, ts_.name, bad->index, bad->what);
    const mpm::TimedStateCheck c = mpm::check_timed_state(ts_.particles, now, run.steps_since_reset, ts_.params, v.precision);
    if (c.ok) {
      fmt::print(stderr, "bench: {}: timed state ok: {}\n", v.name, c.what);
    } else {
      fmt::print(stderr, "bench: FAIL {}: the state after its timed steps: {}; its times are not reported\n", v.name, c.what);
      run.timed_state_failed = true;
      out_.any_failed = true;
    }
  }

  std::map<std::string, VariantRun>& runs_;
  const TimedScene& ts_;
  const std::map<std::pair<mpm::Scheme, int>, mpm::FlopCounts>& counts_;
  const Options& o_;
  const Markers& markers_;
  Reporter& reporter_;
  Timing& out_;
  Clock::time_point t0_;
};

// The widest headline interval among the variants still sampling, for the progress line.
std::string widest(const std::vector<const mpm::VariantInfo*>& active, const Samples& s,
                   const std::map<std::string, VariantRun>& runs) {
  double worst = -1;
  std::string what;
  for (const mpm::VariantInfo* v : active)
    for (Phase p : kHeadline) {
      if (!headline(runs.at(v->name), p)) continue;
      const double hw = half_width(s, v->name, p);
      if (hw > worst) {
        worst = hw;
        what = std::isfinite(hw) ? fmt::format("widest interval {} {} +-{:.1f} %", v->name, phase_name(p), 100 * hw)
                                 : fmt::format("{} {}: too few samples for an interval", v->name, phase_name(p));
      }
    }
  return what;
}

}  // namespace

double phase_sum_deviation(const Samples& s, const std::string& variant) {
  const auto step = s.find(PhaseKey{variant, Phase::step});
  if (step == s.end()) return NAN;
  double sum = 0;
  for (Phase p : kStepPhases)
    if (const auto it = s.find(PhaseKey{variant, p}); it != s.end()) sum += median(it->second);
  const double m = median(step->second);
  return (sum - m) / m;
}

Timing time_variants(const std::vector<const mpm::VariantInfo*>& timed, std::map<std::string, VariantRun>& runs,
                     const TimedScene& ts, const std::map<std::pair<mpm::Scheme, int>, mpm::FlopCounts>& counts,
                     const Options& o, const Markers& markers, benchmark::BenchmarkReporter* file_reporter) {
  Timing out;
  Reporter reporter(o.console_color, file_reporter);
  Sampler sampler(runs, ts, counts, o, markers, reporter, out);
  sampler.start_clock();
  std::vector<const mpm::VariantInfo*> active = timed;
  for (int round = 0; !active.empty(); ++round) {
    if (!o.no_interleave)
      fmt::print(stderr, "bench: round {}: {} variant(s) sampling{}{}\n", round + 1, active.size(),
                 round > 0 ? "; " : "", round > 0 ? widest(active, out.samples, runs) : std::string());
    for (std::size_t k = 0; k < active.size(); ++k)
      sampler.visit(*active[(k + std::size_t(round)) % active.size()], round);
    std::erase_if(active, [&](const mpm::VariantInfo* v) { return runs.at(v->name).done; });
    out.rounds = round + 1;
  }
  out.seconds = sampler.seconds_of_sampling();
  return out;
}

}  // namespace bench
