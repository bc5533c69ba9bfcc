#include "mpm/harness/verify.hpp"

namespace mpm {

double tolerance_for(Precision p) { return p == Precision::f64 ? 1e-12 : 1e-4; }

// PolyPIC keeps 23 more velocity modes than MLS and damps less, so float rounding grows
// faster: on the LongRun scene a 1e-7 perturbation of the start grows 1650x in 500 steps in
// ref-polypic against 20x in ref-mls (both double), and float PolyPIC ends 1.8e-4 from its
// reference after 5 steps of the verification problem where float MLS ends at 2e-6.
double tolerance_for(const VariantInfo& v) {
  if (v.precision == Precision::f32 && v.scheme == Scheme::polypic) return 1e-3;
  return tolerance_for(v.precision);
}

VerifyProblem verification_problem(std::uint64_t seed) {
  VerifyProblem vp;
  vp.params = benchmark_params();
  // A domain just around the particles, so that the slip boundary is exercised too.
  LatticeSpec spec = benchmark_lattice(6, Arrangement::shuffled, seed);
  vp.params.domain.origin = {10 * vp.params.dx, 10 * vp.params.dx, 10 * vp.params.dx};
  vp.params.domain.size = {12 * vp.params.dx, 12 * vp.params.dx, 12 * vp.params.dx};
  vp.params.effects.boundary = Boundary::slip;
  vp.particles = make_lattice(spec, vp.params.dx);
  randomize_state(vp.particles, seed + 1, 0.05, 1.0, 0.05);
  return vp;
}

VerifyResult verify_against_reference(const VariantInfo& v, int steps, std::uint64_t seed) {
  return verify_against_reference(v, verification_problem(seed), steps);
}

VerifyResult verify_against_reference(const VariantInfo& v, const VerifyProblem& vp, int steps) {
  auto run = [&](const VariantInfo& info) {
    auto t = make_variant(info);
    t->set_up(vp.params, vp.particles);
    for (int s = 0; s < steps; ++s) t->step();
    Particles<double> out;
    t->read_particles(out);
    return out;
  };
  const Particles<double> mine = run(v);
  const Particles<double> ref = run(reference_for(v));
  VerifyResult r;
  r.deviation = compare_particles(mine, ref);
  r.tolerance = tolerance_for(v);
  r.ok = r.deviation.max() <= r.tolerance;
  return r;
}

}  // namespace mpm
