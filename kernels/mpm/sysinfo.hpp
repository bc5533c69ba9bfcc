// Facts recorded with every result (DESIGN 5), and memory figures.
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

std::size_t peak_rss_bytes();  // VmHWM of this process
void reset_peak_rss();         // so that the next peak_rss_bytes() covers what follows

}  // namespace mpm
