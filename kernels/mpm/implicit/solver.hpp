// Backward Euler for MLS-MPM on the grid (docs/design.md §10-11), written once for every variant
// that supplies ImplicitOps (ops.hpp).
//
// Unknowns: the node velocities v. Newton minimizes the incremental potential
//   Phi(v) = 1/2 sum_i m_i |v_i - v*_i|^2 + E(x^n + dt v)
// whose gradient g = M (v - v*) - dt f(v) is the backward-Euler residual and whose Hessian
// is M + dt^2 H (H = -df/dx, the ops' hessian_action). Each Newton step solves
// (M + dt^2 H) d = -g with conjugate gradients preconditioned by the inverse of the diagonal
// M + dt^2 diag(H) (ops.diagonal), then a backtracking line search on Phi (Armijo, c = 1e-4,
// halving; a step that lowers |g| is also taken, since near the solution Phi's change is
// below its rounding). Initial guess v = v*.
//
// Stopping rules (docs/design.md §11):
//   Newton converged:  |g| <= newton_tol max(|g_0|, |M v*|) (the relative residual: against
//                      the initial residual, or the step's momentum where that is larger, as
//                      for a body at rest, whose g_0 is 0 to rounding), or |g| at the rounding
//                      level of its terms: |g| <= 4096 eps (|M (v - v*)| + |M v*| + dt |f|)
//                      + 32 dt^2 |H dv|, eps of the ops' precision. The first part: a float
//                      force's node sums cancel, and its residual stalls at 1e-5 to 2e-4 of the
//                      scale (float newton_tol is in effect at least 4.9e-4; in double the floor
//                      is 9e-13). The second: how much the force moves when the velocities move
//                      at their rounding level, dv_i = +-eps |v*_i| (one extra Hessian action per
//                      step): a stiff material's float force is no more precise than that (the
//                      27-node gathers of a drifting body round v), and its Newton stalls there
//                      (tests/test_implicit.cpp, the stiff state at 30x). newton_tol itself is
//                      floored at 4096 eps the same way
//   CG converged:      |r| <= cg_tol |g| (relative to its right-hand side); cg_tol floored at
//                      1024 eps of the ops' precision (a float Hessian action's node sums
//                      cancel to about 1e-5: 1.2e-4 in float, no effect in double)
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
#include "mpm/types.hpp"

namespace mpm {

struct ImplicitSettings {
  double newton_tol = 1e-6;
  double cg_tol = 1e-8;
  int max_newton = 20;
  int max_cg = 500;
};

struct ImplicitStats {
  int newton = 0;        // Newton iterations (linear solves) of the step
  int cg = 0;            // CG iterations, summed over them
  int line_cuts = 0;     // line-search halvings
  double residual = 0;   // the final relative residual (above; 0 when its scale is 0)
  std::size_t nodes = 0; // active nodes
};

// The solver's vectors (3 values per active node each), kept between steps by a caller that
// passes the same workspace to every step: a step with as many active nodes as the last one
// then allocates and zeroes nothing (at 8M particles these are 17 vectors of 25 MB).
struct ImplicitWorkspace {
  std::vector<double> v, f, g, inert, diag, precond, x, r, z, p, Ap, Hp, vt, ft, gt, inert_t;
  std::vector<double> mask;  // boundary_mask's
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
