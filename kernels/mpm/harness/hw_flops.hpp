// Hardware FLOP counts from likwid-perfctr's marker regions (docs/design.md §5): the CSV's
// hw_flops_per_particle. bench wraps every phase in a region "VARIANT/PHASE"; under
// `likwid-perfctr -m -g GROUP` (or -g EVENT:COUNTER,...) it reads each region's counts back
// (likwid_markerGetRegion) and weights the events that count floating-point work. This file
// holds the parts that need no counters, so that they are tested on any machine: which
// events a measurement has, how many FLOPs each count stands for, and the CSV fields.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace mpm {

// FLOPs per count of a counter event: Intel's FP_ARITH_INST_RETIRED_* (scalar 1, 128-bit
// 4 or 2, 256-bit 8 or 4, 512-bit 16 or 8, single or double; an FMA retires as two) and
// AMD's RETIRED_SSE_AVX_FLOPS_* (already FLOPs: 1). 0 for every other event.
double flop_weight(std::string_view event);

// The events of one likwid event set, in the order of the counts likwid_markerGetRegion
// returns. `event_set` is what likwid-perfctr passes its child in LIKWID_EVENTS: either an
// explicit list "EVENT:COUNTER,EVENT:COUNTER,..." or a group name ("FLOPS_SP"), whose events
// are the EVENTSET lines of `group_file_text` (the group's .txt under likwid's perfgroups/ARCH).
// Empty when the set names several groups ("A|B") or nothing can be read.
std::vector<std::string> likwid_event_names(std::string_view event_set, std::string_view group_file_text = {});

// FLOPs the counts stand for (sum of weight x count), or nothing when no event counts FLOPs.
std::optional<double> flops_from_counts(const std::vector<std::string>& events, const std::vector<double>& counts);

// A region's reading: the counts summed over `calls` entries of the region.
struct HwReading {
  std::vector<double> counts;
  long calls = 0;
};

// FLOPs per particle per call of the region; nothing when there is no reading, no FLOP
// event, or no call.
std::optional<double> hw_flops_per_particle(const std::vector<std::string>& events,
                                            const std::optional<HwReading>& reading, double particles);
// The CSV field: "%.6g", or empty.
std::string hw_flops_field(std::optional<double> flops_per_particle);

// "EVENT=COUNT,EVENT=COUNT": a reading given by hand for every region call (bench's
// MPM_LIKWID_FAKE_READING, the test of this path on machines without counters). Throws
// UsageError naming the bad item.
std::pair<std::vector<std::string>, std::vector<double>> parse_fake_reading(std::string_view text);

}  // namespace mpm
