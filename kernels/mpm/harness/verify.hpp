// The check every variant passes before its time counts: the same small problem run by the
// variant and by the double-precision reference of its scheme, compared particle by
// particle (compare.hpp).
#pragma once

#include <cstdint>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/scene.hpp"
#include "mpm/transfer.hpp"

namespace mpm {

// Largest accepted Deviation::max() after kVerifySteps steps: float variants 1e-4 (float
// rounding, about 1e-7 per operation, grows over the steps and through F), double 1e-12.
double tolerance_for(Precision p);
// The same for one variant: 1e-3 for float PolyPIC (verify.cpp says why), else by precision.
double tolerance_for(const VariantInfo& v);
inline constexpr int kVerifySteps = 3;

// The verification problem: the benchmark's physics on 6^3 cells of jittered, shuffled
// particles with random v, C and F, gravity on, and a slip boundary near the particles.
struct VerifyProblem {
  SimParams params;
  Particles<double> particles;
};
VerifyProblem verification_problem(std::uint64_t seed = 7);

struct VerifyResult {
  Deviation deviation;  // after kVerifySteps steps
  double tolerance = 0;
  bool ok = false;
};

// Runs `steps` steps of both and compares. Throws UsageError if the variant is unavailable.
VerifyResult verify_against_reference(const VariantInfo& v, int steps = kVerifySteps, std::uint64_t seed = 7);
// The same on a given problem (bench --scene: verification_problem() with the scene's
// material and effects).
VerifyResult verify_against_reference(const VariantInfo& v, const VerifyProblem& problem, int steps = kVerifySteps);

}  // namespace mpm
