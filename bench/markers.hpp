// likwid marker regions "VARIANT/PHASE" around every timed phase (protocol.cpp), for the CSV's
// hw_flops_per_particle on machines with hardware counters.
#pragma once

#include <fmt/format.h>

#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <optional>
#include <string>
#include <vector>

#ifdef MPM_HAVE_LIKWID
#include <likwid-marker.h>
#include <likwid.h>
#endif

#include "mpm/harness/hw_flops.hpp"
#include "mpm/harness/sysinfo.hpp"

namespace bench {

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

}  // namespace bench
