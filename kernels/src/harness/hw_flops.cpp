#include "mpm/harness/hw_flops.hpp"

#include <fmt/format.h>

#include <cstdlib>

#include "mpm/harness/errors.hpp"

namespace mpm {

namespace {
std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}
}  // namespace

double flop_weight(std::string_view e) {
  if (e.starts_with("RETIRED_SSE_AVX_FLOPS")) return 1;  // AMD Zen: counts FLOPs itself
  if (!e.starts_with("FP_ARITH_INST_RETIRED_")) return 0;
  e.remove_prefix(std::string_view("FP_ARITH_INST_RETIRED_").size());
  const bool single = e.ends_with("_SINGLE"), dbl = e.ends_with("_DOUBLE");
  if (!single && !dbl) return 0;
  if (e.starts_with("SCALAR_")) return 1;
  if (e.starts_with("128B_PACKED_")) return single ? 4 : 2;
  if (e.starts_with("256B_PACKED_")) return single ? 8 : 4;
  if (e.starts_with("512B_PACKED_")) return single ? 16 : 8;
  return 0;
}

std::vector<std::string> likwid_event_names(std::string_view set, std::string_view group_file) {
  set = trim(set);
  std::vector<std::string> out;
  if (set.empty() || set.find('|') != std::string_view::npos) return out;
  if (set.find(':') != std::string_view::npos) {  // EVENT:COUNTER[:OPTIONS],...
    while (!set.empty()) {
      const std::size_t comma = set.find(',');
      const std::string_view item = trim(set.substr(0, comma));
      if (!item.empty()) out.emplace_back(item.substr(0, item.find(':')));
      if (comma == std::string_view::npos) break;
      set.remove_prefix(comma + 1);
    }
    return out;
  }
  // A group: its EVENTSET lines "COUNTER EVENT", up to the first blank line.
  bool in_set = false;
  while (!group_file.empty()) {
    const std::size_t nl = group_file.find('\n');
    const std::string_view line = trim(group_file.substr(0, nl));
    group_file.remove_prefix(nl == std::string_view::npos ? group_file.size() : nl + 1);
    if (line == "EVENTSET") {
      in_set = true;
      continue;
    }
    if (!in_set) continue;
    if (line.empty()) break;
    const std::size_t sp = line.find_first_of(" \t");
    if (sp == std::string_view::npos) continue;
    out.emplace_back(trim(line.substr(sp)));
  }
  return out;
}

std::optional<double> flops_from_counts(const std::vector<std::string>& events, const std::vector<double>& counts) {
  double sum = 0;
  bool any = false;
  for (std::size_t i = 0; i < events.size() && i < counts.size(); ++i)
    if (const double w = flop_weight(events[i]); w > 0) {
      sum += w * counts[i];
      any = true;
    }
  if (!any) return std::nullopt;
  return sum;
}

std::optional<double> hw_flops_per_particle(const std::vector<std::string>& events,
                                            const std::optional<HwReading>& reading, double particles) {
  if (!reading || reading->calls <= 0 || particles <= 0) return std::nullopt;
  const std::optional<double> f = flops_from_counts(events, reading->counts);
  if (!f) return std::nullopt;
  return *f / (double(reading->calls) * particles);
}

std::string hw_flops_field(std::optional<double> f) { return f ? fmt::format("{:.6g}", *f) : std::string(); }

std::pair<std::vector<std::string>, std::vector<double>> parse_fake_reading(std::string_view text) {
  std::pair<std::vector<std::string>, std::vector<double>> r;
  while (!text.empty()) {
    const std::size_t comma = text.find(',');
    const std::string_view item = trim(text.substr(0, comma));
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos || eq == 0)
      throw UsageError(fmt::format("MPM_LIKWID_FAKE_READING: '{}' is not EVENT=COUNT", item));
    const std::string value(trim(item.substr(eq + 1)));
    char* end = nullptr;
    const double v = std::strtod(value.c_str(), &end);
    if (value.empty() || *end != '\0' || !(v >= 0))
      throw UsageError(fmt::format("MPM_LIKWID_FAKE_READING: '{}' is not a count >= 0 in '{}'", value, item));
    r.first.emplace_back(trim(item.substr(0, eq)));
    r.second.push_back(v);
    if (comma == std::string_view::npos) break;
    text.remove_prefix(comma + 1);
  }
  return r;
}

}  // namespace mpm
