// Free rigid bodies two-way coupled with the material (docs/design.md §13): a collider with a
// mass (Collider::mass > 0; a sphere or a box) is no longer moved by the scene's prescribed
// motion but by gravity and by the impulses it exchanges with the grid.
//
// The exchange: in the grid update, a node with mass m_i inside or on the body takes the
// collider rule (colliders.hpp) against the body's velocity at the step's start; the change
// m_i (v_after - v_before) is the impulse the body gave the material at x_i, so the body
// receives its opposite, and the angular impulse (x_i - c) x (-m_i (v_after - v_before)) about
// its centre c. The grid update visits tiles and nodes in one fixed order on one thread, and
// sums in double, so the body's motion is the same at any thread count.
//
// After the grid update (advance), with J the summed impulse and H the summed angular
// impulse, symplectic Euler in double:
//   v <- v + J / M + dt g,   L = R I_b R^T w + H,   w <- R I_b^-1 R^T L,
//   c <- c + dt v,           R <- rot(dt w) R   (Rodrigues, re-orthonormalized),
// I_b the principal moments about c in the body's axes (sphere 2/5 M r^2; box
// M / 3 (h_j^2 + h_k^2) for half extents h). Momentum: the material's change through the
// rule is -J, the body's +J, so the total changes by the external impulses only (gravity on
// both, the domain boundary and the kinematic colliders on the material): tested to rounding
// in tests/test_rigid.cpp.
//
// The bodies' state lives with the variant (Transfer::bodies()); the grid update of a step
// at t = 0 (the first after set_up) resets it from the scene. The member functions are
// defined once, in baseline code (kernels/src/core/rigid.cpp), and called once per step: the
// per-node sums are the grid update's own (grid_update.hpp).
#pragma once

#include <array>
#include <cmath>
#include <vector>

#include "mpm/types.hpp"

namespace mpm {

struct RigidBodyState {
  std::array<double, 3> c{}, v{}, w{};  // centre, velocity, angular velocity (world frame)
  std::array<std::array<double, 3>, 3> R{};  // orientation: its columns are the body's axes
  double mass = 0.0;
  std::array<double, 3> inertia{};  // principal moments about c, along the body's axes
  // What the last grid update gave the body: impulse and angular impulse about c.
  std::array<double, 3> impulse{}, angular_impulse{};
  double t = 0.0;  // the time of the state
};

struct RigidBodies {
  std::vector<int> of_collider;  // per collider in scene order: its body, or -1 (prescribed motion)
  std::vector<RigidBodyState> body;
  bool fresh = false;  // reset, and not advanced since

  // The bodies of the scene's colliders at t = 0.
  void reset(const std::vector<Collider>& colliders);
  // Makes the state that of the scene at time t: resets at t = 0 unless the state is the
  // scene's at t = 0 already (a reset since the last advance), or for another scene.
  void ensure(const std::vector<Collider>& colliders, double t);
  // Starts a grid update at time t: ensure, then clears the sums.
  void begin(const std::vector<Collider>& colliders, double t);
  // Ends a grid update: every body moves by its impulses and gravity over dt.
  void advance(const SimParams& p);

  // Applies impulse J and angular impulse H (about the body's centre) at once: the CPIC
  // transfers' exchanges (cpic.hpp), at the end of P2G and of G2P.
  void kick(std::size_t b, const std::array<double, 3>& J, const std::array<double, 3>& H);

  // R I_b R^T u, or with inverse = true R I_b^-1 R^T u.
  static std::array<double, 3> spin(const RigidBodyState& b, const std::array<double, 3>& u, bool inverse = false);
};

}  // namespace mpm
