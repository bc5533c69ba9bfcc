#include "mpm/harness/quiet.hpp"

#include <fmt/format.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <sstream>

namespace mpm {

std::optional<StatTimes> parse_proc_stat(std::string_view text, double ticks_per_s) {
  while (!text.empty()) {
    const std::size_t nl = text.find('\n');
    const std::string line(text.substr(0, nl));
    text.remove_prefix(nl == std::string_view::npos ? text.size() : nl + 1);
    if (line.rfind("cpu ", 0) != 0) continue;
    std::istringstream in(line.substr(4));
    double v[8] = {};  // user nice system idle iowait irq softirq steal
    int n = 0;
    while (n < 8 && in >> v[n]) ++n;
    if (n < 7 || !(ticks_per_s > 0)) return std::nullopt;
    return StatTimes{(v[0] + v[1] + v[2] + v[5] + v[6]) / ticks_per_s, (n == 8 ? v[7] : 0.0) / ticks_per_s};
  }
  return std::nullopt;
}

CpuSnapshot cpu_snapshot() {
  CpuSnapshot s;
  s.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
  rusage ru{};
  if (getrusage(RUSAGE_SELF, &ru) == 0)
    s.own_s = double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) + 1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  std::ifstream stat("/proc/stat"), load("/proc/loadavg");
  if (!stat || !load) return s;
  std::stringstream text;
  text << stat.rdbuf();
  const auto t = parse_proc_stat(text.str(), double(sysconf(_SC_CLK_TCK)));
  if (!t || !(load >> s.load1)) return s;
  s.busy_s = t->busy_s;
  s.steal_s = t->steal_s;
  s.ok = true;
  return s;
}

Quiet quiet_between(const CpuSnapshot& a, const CpuSnapshot& b) {
  Quiet q;
  const double wall = b.wall_s - a.wall_s;
  if (!a.ok || !b.ok || !(wall > 0)) return q;
  q.measured = true;
  q.load_before = a.load1;
  q.load_after = b.load1;
  // The clock ticks of /proc/stat are coarse (10 ms): a negative difference is rounding.
  q.other_cores = std::max(0.0, (b.busy_s - a.busy_s) - (b.own_s - a.own_s)) / wall;
  q.steal_cores = std::max(0.0, b.steal_s - a.steal_s) / wall;
  return q;
}

std::string Quiet::note(double limit) const {
  if (!measured) return "quiet: not measured (no /proc/stat or /proc/loadavg)";
  return fmt::format("{}: other processes took {:.2f} cores and the hypervisor {:.2f} while timing (limit {:.2f}); "
                     "load average {:.2f} before, {:.2f} after",
                     noisy(limit) ? "NOISY" : "quiet", other_cores, steal_cores, limit, load_before, load_after);
}

}  // namespace mpm
