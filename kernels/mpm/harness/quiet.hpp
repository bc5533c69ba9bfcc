// Was the machine quiet while bench timed? (docs/design.md §12.) The CPU time that other
// processes took during the timed rounds: the growth of /proc/stat's busy time (all CPUs:
// user, nice, system, irq, softirq) minus this process's own CPU time (getrusage, all its
// threads), as a number of cores (seconds of CPU per second of wall time); the hypervisor's
// steal time beside it; and /proc/loadavg's 1-minute load before and after. bench warns when
// others took more than a tenth of a core, and `--require-quiet` makes that a failure.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace mpm {

struct CpuSnapshot {
  bool ok = false;      // /proc/stat and /proc/loadavg were readable
  double busy_s = 0;    // all CPUs' busy time since boot, seconds (steal excluded)
  double steal_s = 0;   // time the hypervisor gave to other guests, seconds
  double own_s = 0;     // this process's CPU time, user + system, seconds
  double wall_s = 0;    // a monotonic clock, seconds
  double load1 = 0;     // 1-minute load average
};

// The aggregate "cpu" line of /proc/stat: busy (user nice system irq softirq) and steal, in
// seconds at `ticks_per_s`; nothing when the text has no such line.
struct StatTimes {
  double busy_s, steal_s;
};
std::optional<StatTimes> parse_proc_stat(std::string_view text, double ticks_per_s);

CpuSnapshot cpu_snapshot();

struct Quiet {
  bool measured = false;
  double load_before = 0, load_after = 0;
  double other_cores = 0;  // others' CPU time / wall time
  double steal_cores = 0;
  bool noisy(double limit = 0.1) const { return measured && (other_cores > limit || steal_cores > limit); }
  // One line for the summary and the CSV: "quiet: ..." or "NOISY: ...".
  std::string note(double limit = 0.1) const;
};

Quiet quiet_between(const CpuSnapshot& before, const CpuSnapshot& after);

}  // namespace mpm
