// The check of the state a timed run leaves (docs/design.md §12): bench times 8M particles
// but verifies the physics on a small problem, so after the timed rounds, outside any timed
// or peak-memory window, it checks what the timed steps produced against what they must
// conserve: every value finite, the total mass exactly (a particle's mass never changes;
// summed order-independently, since the blocked variants reorder particles), and the total
// momentum, which with gravity as the only effect changes by exactly M g t (P2G, the grid
// update and G2P conserve it), to the rounding of the variant's precision.
#pragma once

#include <cstddef>
#include <string>

#include "mpm/particles.hpp"
#include "mpm/types.hpp"

namespace mpm {

struct TimedStateCheck {
  bool ok = true;
  std::string what;               // the first failure, or what was checked
  bool momentum_checked = false;  // false where effects other than gravity act
  double momentum_error = 0;      // |p - p_expected| / (sum m |v| + M |g| t)
};

// `start`: the state the variant was set up from (double); `now`: its state after `steps`
// steps of `params`, read back from a variant of `precision` (which holds its masses in that
// precision). The momentum tolerance is 2000 units of that precision's roundoff of the
// momentum scale.
TimedStateCheck check_timed_state(const Particles<double>& start, const Particles<double>& now, int steps,
                                  const SimParams& params, Precision precision);

// The masses' sum as an integer of 2^-scale units (each mass truncated to them), the same
// for any order of the particles; `scale` from the largest mass, so that it has 62 bits.
struct MassSum {
  __int128 units = 0;
  int scale = 0;
};
MassSum exact_mass_sum(const double* m, std::size_t n, int scale);
int mass_scale(const double* m, std::size_t n);

}  // namespace mpm
