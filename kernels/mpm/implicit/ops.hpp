// Implicit MLS-MPM (docs/design.md §10-11): what a variant supplies to the shared backward-Euler
// solver (solver.hpp), and the registry of the variants that supply it.
//
// Its own registry, keyed by variant name, so that a variant's explicit transfer
// (transfer.hpp) and its implicit operators can change independently. Everything crosses
// this interface in double; node vectors are 3 values per active node (a node some
// particle's stencil touches), in the order begin_step() chose.
//
//   set_up(params, particles)   the problem, as Transfer::set_up
//   begin_step()                P2G of mass and momentum (no stress): the active nodes,
//                               m_i, and v*_i = (mv)_i / m_i + dt g (the velocity without
//                               the elastic force); returns the number of active nodes
//   force(v, f)                 Eq. 5 at the node velocities v (x_i = x_i^n + dt v_i):
//                               f, and returns the elastic energy sum_p V_p psi(F_p(v));
//                               the material is linearized at this v for what follows
//   hessian_action(du, out)     out = -df = H du (Eq. 9-10) at the last force() point, du a
//                               node position increment
//   diagonal(d)                 an approximation of H's diagonal (the Jacobi preconditioner)
//   off_diagonal(o)             the same approximation's off-diagonal entries of each node's
//                               3x3 block (xy, yz, xz per node: block-Jacobi's)
//   finish_step(v)              G2P with the solved velocities: v_p, C_p, F_p = F_p(v), x_p
//   read_particles(out)         the particles, in double, input order
#pragma once

#include <array>
#include <cstddef>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "mpm/particles.hpp"
#include "mpm/transfer.hpp"
#include "mpm/types.hpp"

namespace mpm {

class ImplicitOps {
 public:
  virtual ~ImplicitOps() = default;
  virtual void set_up(const SimParams& params, const Particles<double>& initial) = 0;
  virtual std::size_t begin_step() = 0;
  virtual std::span<const double> node_mass() const = 0;       // m_i, one per active node
  virtual std::span<const double> node_velocity() const = 0;   // v*_i, 3 per active node
  virtual std::array<int, 3> node_index(std::size_t slot) const = 0;  // global (i, j, k)
  virtual double force(std::span<const double> v, std::span<double> f) = 0;
  virtual void hessian_action(std::span<const double> du, std::span<double> out) = 0;
  virtual void diagonal(std::span<double> d) = 0;
  virtual void off_diagonal(std::span<double> o) = 0;
  virtual void finish_step(std::span<const double> v) = 0;
  virtual void read_particles(Particles<double>& out) const = 0;
  virtual std::size_t particles() const = 0;
  virtual double epsilon() const = 0;  // the unit roundoff of the ops' arithmetic
};

struct ImplicitInfo {
  const char* name;  // the variant name (bench --list) it belongs to
  Precision precision;
  Isa isa;
  const char* summary;
  std::unique_ptr<ImplicitOps> (*make)();
};

bool register_implicit(const ImplicitInfo& info);
const ImplicitInfo* find_implicit(std::string_view variant);
std::string implicit_names();  // "avx2-mls, ref-mls": the variants that have implicit ops
std::vector<const ImplicitInfo*> implicit_variants();  // the same, in name order
// Creates the ops; throws UsageError naming the variants that have them, or when the
// processor lacks the instruction set.
std::unique_ptr<ImplicitOps> make_implicit(std::string_view variant);

// The models with a stress differential (stress_derivative.hpp), for messages.
inline constexpr const char* kImplicitModels = "linear, corotated, neohookean";

}  // namespace mpm

#define MPM_REGISTER_IMPLICIT(info)                                                  \
  [[maybe_unused]] static const bool MPM_CONCAT(mpm_implicit_registered_, __LINE__) = \
      ::mpm::register_implicit(info)
