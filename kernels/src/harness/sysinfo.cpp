#include "mpm/harness/sysinfo.hpp"

#include <fmt/chrono.h>
#include <fmt/format.h>

#include <chrono>
#include <linux/perf_event.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

namespace mpm {

namespace detail {
extern const char* const kGitRevision;
}

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(' ', colon + 1));
    }
  return "unknown";
}

int hardware_threads() { return int(std::thread::hardware_concurrency()); }

std::string compiler_id() {
#if defined(__clang__)
  return "clang " __clang_version__;
#elif defined(__GNUC__)
  return "gcc " __VERSION__;
#else
  return "unknown";
#endif
}

std::string build_flags() { return MPM_BUILD_FLAGS; }

std::string git_revision() { return detail::kGitRevision; }

std::string utc_now() {
  const auto now = std::chrono::system_clock::now();
  return fmt::format("{:%Y-%m-%dT%H:%M:%SZ}", fmt::gmtime(std::chrono::system_clock::to_time_t(now)));
}

bool running_under_likwid() { return std::getenv("LIKWID_MODE") != nullptr; }

std::string hardware_counter_status() {
  perf_event_attr attr{};
  attr.type = PERF_TYPE_HARDWARE;
  attr.size = sizeof(attr);
  attr.config = PERF_COUNT_HW_INSTRUCTIONS;
  attr.disabled = 1;
  attr.exclude_kernel = 1;
  const long fd = syscall(SYS_perf_event_open, &attr, 0, -1, -1, 0);
  if (fd < 0) return fmt::format("no hardware performance counters (perf_event_open: {})", std::strerror(errno));
  close(int(fd));
  if (running_under_likwid()) return "measured by likwid-perfctr: see its report for regions VARIANT/PHASE";
  return "counters present: run under likwid-perfctr -g FLOPS_SP -m to measure regions VARIANT/PHASE";
}

std::size_t peak_rss_bytes() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stoull(line.substr(6)) * 1024;
  return 0;
}

void reset_peak_rss() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";  // Linux: "5" resets the peak resident set size to the current one
}

}  // namespace mpm
