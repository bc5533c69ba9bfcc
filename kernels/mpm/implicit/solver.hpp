// Backward Euler for MLS-MPM on the grid (docs/design.md §10-11), written once for every variant
// that supplies ImplicitOps (ops.hpp).
//
// Unknowns: the node velocities v. Newton minimizes the incremental potential
//   Phi(v) = 1/2 sum_i m_i |v_i - v*_i|^2 + E(x^n + dt v)
// whose gradient g = M (v - v*) - dt f(v) is the backward-Euler residual and whose Hessian
// is M + dt^2 H (H = -df/dx, the ops' hessian_action). Each Newton step solves
// (M + dt^2 H) d = -g with conjugate gradients, preconditioned by [time] preconditioner:
// "jacobi" (the default), the inverse of the diagonal M + dt^2 diag(H) (ops.diagonal), or
// "block-jacobi", the inverse of each node's 3x3 block M_i I + dt^2 H_ii (ops.diagonal and
// ops.off_diagonal; H_ii with the linear model's stiffness at the material's mu, lambda).
// or "two-level", Jacobi plus an exact solve on a coarse space of node aggregates
// (two_level.hpp). Block-Jacobi does not cut the iterations on the stiff scenes
// (results/IMPLICIT.md): what sets their count is the body's low-frequency modes, which no
// node-local inverse reaches; the two-level one's coarse space holds them.
// Then a backtracking line search on Phi (Armijo, c = 1e-4, halving; a step that lowers |g|
// is also taken, since near the solution Phi's change is below its rounding). Initial guess
// v = v*.
//
// The force is evaluated at v - v_ref, v_ref the mass-weighted mean of v*: it depends on the
// velocities' differences only (sum_i N_i d_i = 0), and a float variant's gathers then round
// the motion relative to the body's drift, not the drift (results/IMPLICIT.md, "Float").
//
// Stopping rules (docs/design.md §11), all independent of a rigid drift of the body:
//   tolerance:       |g| <= newton_tol |g_0|, g_0 = g(v*) = -dt f(v*), the elastic force the
//                    step has to balance (the drift does not enter it). newton_tol is used as
//                    given, in float too.
//   rounding floor:  |g| <= 64 eps (|M (v - v*)| + dt |f|) + 32 dt^2 |H dv|: g at the
//                    precision of its own terms, eps the ops' unit roundoff. The first part:
//                    the rounding of the force's node sums (measured: 1-3 eps of |g_0|). The
//                    second: how much the force moves when the velocities move at their
//                    rounding level, dv_i = +-(eps |v*_i - v_ref| + eps_double |v*_i|): the
//                    ops round v - v_ref, the solver keeps v in double (one extra Hessian
//                    action per step). Float reaches it before a newton_tol under about 1e-5; the step
//                    then stops there, says so in ImplicitStats (stop = rounding_floor, with
//                    the floor as a relative residual), and simulate warns. At v = v* the
//                    floor is 64 eps |g_0| plus the velocity part, so it cannot accept an
//                    unsolved step whose force is above rounding (force_below_floor: the
//                    force is at rounding level, v = v* is the answer).
//   CG converged:    |r| <= cg_tol_used |g|, cg_tol_used = max(cg_tol, 1024 eps): a float
//                    Hessian action's node sums cancel to about 1e-5, so float uses at least
//                    1.2e-4 (ImplicitStats::cg_tol, and simulate's warning, say so; no effect
//                    in double).
//   failures (SimulationError: the run stops, exit 1): Newton not converged in max_newton
//   iterations, CG not converged in max_cg, or a line search that finds no decrease in 30
//   halvings; the message names the iteration and the residual.
//   CG meeting a direction of non-positive curvature (p^T A p <= 0, possible for corotated
//   and neohookean far from rest) stops there and uses its iterate so far (the
//   preconditioned gradient if it is the first), the usual truncated-Newton rule.
// Boundary (docs/design.md §2's nodes within kBoundaryCells of a face): sticky fixes all three
// components of such a node at 0; slip fixes the component that v* points out of the domain
// at 0 (the explicit rule, decided once per step from v*), the others stay free. Fixed
// components are projected out of g and of every CG vector. Colliders and damping are not
// part of the implicit step (the scene reader refuses them with integrator = "implicit").
#pragma once

#include <span>
#include <vector>

#include "mpm/implicit/ops.hpp"
#include "mpm/implicit/two_level.hpp"
#include "mpm/types.hpp"

namespace mpm {

enum class Preconditioner { jacobi, block_jacobi, two_level };
inline constexpr const char* kPreconditioners = "jacobi, block-jacobi, two-level";
const char* to_string(Preconditioner p);

struct ImplicitSettings {
  double newton_tol = 1e-6;
  double cg_tol = 1e-8;
  int max_newton = 20;
  int max_cg = 500;
  Preconditioner preconditioner = Preconditioner::jacobi;
  // A control for the tests only (tests/test_implicit.py): skip Newton and return v = v*,
  // the answer of a solver that does nothing (with_test_control).
  bool return_vstar = false;
};

// s with return_vstar set where the environment has MPM_TEST_IMPLICIT_RETURN_VSTAR=1 (simulate
// and bench --hvp apply it to the variant's steps, never to the reference's).
ImplicitSettings with_test_control(ImplicitSettings s);

// Which rule ended a step's Newton iterations (above): force_below_floor is the rounding
// floor met at v = v* (the step's elastic force is below what the arithmetic resolves, as
// for an unstressed body in free fall; nothing to solve), rounding_floor the floor met
// after iterating, before newton_tol.
enum class NewtonStop { tolerance, rounding_floor, force_below_floor };
const char* to_string(NewtonStop s);

struct ImplicitStats {
  int newton = 0;        // Newton iterations (linear solves) of the step
  int cg = 0;            // CG iterations, summed over them
  int line_cuts = 0;     // line-search halvings
  double residual = 0;   // the final |g| / |g_0| (0 when g_0 = 0)
  double floor = 0;      // the rounding floor at the end, relative to |g_0| like residual
  NewtonStop stop = NewtonStop::tolerance;
  double newton_tol = 0; // the tolerances used (newton_tol as given; cg_tol floored, above)
  double cg_tol = 0;
  std::size_t nodes = 0; // active nodes
};

// The solver's vectors (3 values per active node each), kept between steps by a caller that
// passes the same workspace to every step: a step with as many active nodes as the last one
// then allocates and zeroes nothing (at 8M particles these are 20 vectors of 25 MB).
struct ImplicitWorkspace {
  std::vector<double> v, f, g, inert, diag, precond, x, r, z, p, Ap, Hp, vt, ft, gt, inert_t, vrel;
  std::vector<double> off, block;  // block-Jacobi: H's off-diagonal entries, each node's inverse block (6)
  std::vector<double> mask;  // boundary_mask's
  TwoLevel two_level;        // [time] preconditioner = "two-level"'s coarse space
};

// One backward-Euler step: begin_step, the Newton solve, finish_step (G2P). Throws
// SimulationError on a failure above, with the step's state left unchanged.
ImplicitStats implicit_step(ImplicitOps& ops, const SimParams& params, const ImplicitSettings& s, ImplicitWorkspace& ws);
// The same with a workspace of its own.
ImplicitStats implicit_step(ImplicitOps& ops, const SimParams& params, const ImplicitSettings& s);

// The constraint mask (1 free, 0 fixed) of the active nodes for the scene's boundary.
std::vector<double> boundary_mask(const ImplicitOps& ops, const SimParams& params);
void boundary_mask(const ImplicitOps& ops, const SimParams& params, std::vector<double>& mask);  // into mask

}  // namespace mpm
