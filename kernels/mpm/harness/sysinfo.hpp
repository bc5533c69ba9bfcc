// Facts recorded with every result (docs/design.md §5), and memory figures.
#pragma once

#include <cstddef>
#include <string>

namespace mpm {

std::string cpu_model();
int hardware_threads();
std::string compiler_id();
std::string build_flags();   // the flags of the baseline files; variants add their own ISA flags
std::string git_revision();  // of the source tree the binary was built from
std::string utc_now();       // ISO 8601

// Whether hardware FLOP counts can be had here, in words for the CSV: "no hardware
// performance counters (perf_event_open: ...)", or how to measure them with likwid-perfctr.
std::string hardware_counter_status();
bool running_under_likwid();  // started by likwid-perfctr -m (LIKWID_MODE is set)

std::size_t peak_rss_bytes();  // VmHWM of this process
void reset_peak_rss();         // so that the next peak_rss_bytes() covers what follows

}  // namespace mpm
