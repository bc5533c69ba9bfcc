// Free rigid bodies (mpm/physics/rigid.hpp): set-up from the scene and the step after each
// grid update, in double, in baseline code.
#include "mpm/physics/rigid.hpp"

#include "mpm/physics/colliders.hpp"  // rotation_at (this file is baseline code: its baseline copy)

#include <cmath>

namespace mpm {

void RigidBodies::reset(const std::vector<Collider>& colliders) {
  of_collider.assign(colliders.size(), -1);
  body.clear();
  for (std::size_t i = 0; i < colliders.size(); ++i) {
    const Collider& col = colliders[i];
    if (!(col.mass > 0.0)) continue;
    RigidBodyState b;
    b.c = col.center;
    b.v = col.velocity;
    b.w = col.angular_velocity;
    b.R = rotation_at({0.0, 0.0, 0.0}, 0.0);
    b.mass = col.mass;
    if (col.shape == Shape::sphere) {
      b.inertia.fill(0.4 * col.mass * col.radius * col.radius);
    } else {
      const auto& h = col.half;
      b.inertia = {col.mass / 3.0 * (h[1] * h[1] + h[2] * h[2]), col.mass / 3.0 * (h[0] * h[0] + h[2] * h[2]),
                   col.mass / 3.0 * (h[0] * h[0] + h[1] * h[1])};
    }
    of_collider[i] = int(body.size());
    body.push_back(b);
  }
  fresh = true;
}

namespace {
// v <- v + J / M + dv, L = R I_b R^T w + H, w <- R I_b^-1 R^T L: the velocity part of a step
// (dv: gravity's) or of a kick (dv = 0).
void take_impulse(RigidBodyState& b, const std::array<double, 3>& J, const std::array<double, 3>& H,
                  const std::array<double, 3>& dv) {
  std::array<double, 3> L = RigidBodies::spin(b, b.w);
  for (int a = 0; a < 3; ++a) {
    b.v[a] += J[a] / b.mass + dv[a];
    L[a] += H[a];
  }
  b.w = RigidBodies::spin(b, L, true);
}
}  // namespace

void RigidBodies::kick(std::size_t i, const std::array<double, 3>& J, const std::array<double, 3>& H) {
  take_impulse(body[i], J, H, {0.0, 0.0, 0.0});
}

void RigidBodies::ensure(const std::vector<Collider>& colliders, double t) {
  if ((t == 0.0 && !fresh) || of_collider.size() != colliders.size()) reset(colliders);
}

void RigidBodies::begin(const std::vector<Collider>& colliders, double t) {
  ensure(colliders, t);
  for (RigidBodyState& b : body) b.impulse = b.angular_impulse = {0.0, 0.0, 0.0};
}

std::array<double, 3> RigidBodies::spin(const RigidBodyState& b, const std::array<double, 3>& u, bool inverse) {
  double d[3];  // R^T u, scaled by the moments
  for (int k = 0; k < 3; ++k) {
    d[k] = b.R[0][k] * u[0] + b.R[1][k] * u[1] + b.R[2][k] * u[2];
    d[k] = inverse ? d[k] / b.inertia[k] : d[k] * b.inertia[k];
  }
  std::array<double, 3> out{};
  for (int r = 0; r < 3; ++r) out[r] = b.R[r][0] * d[0] + b.R[r][1] * d[1] + b.R[r][2] * d[2];
  return out;
}

void RigidBodies::advance(const SimParams& p) {
  for (RigidBodyState& b : body) {
    std::array<double, 3> g_dt{};
    if (p.effects.gravity)
      for (int a = 0; a < 3; ++a) g_dt[a] = p.dt * p.gravity[a];
    take_impulse(b, b.impulse, b.angular_impulse, g_dt);
    for (int a = 0; a < 3; ++a) b.c[a] += p.dt * b.v[a];
    const Mat3d dR = rotation_at(b.w, p.dt);
    Mat3d R{};
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) R[r][c] = dR[r][0] * b.R[0][c] + dR[r][1] * b.R[1][c] + dR[r][2] * b.R[2][c];
    // Gram-Schmidt on the columns: R stays a rotation over any number of steps.
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < c; ++k) {
        const double d = R[0][c] * R[0][k] + R[1][c] * R[1][k] + R[2][c] * R[2][k];
        for (int r = 0; r < 3; ++r) R[r][c] -= d * R[r][k];
      }
      const double n = std::sqrt(R[0][c] * R[0][c] + R[1][c] * R[1][c] + R[2][c] * R[2][c]);
      for (int r = 0; r < 3; ++r) R[r][c] /= n;
    }
    b.R = R;
    b.t += p.dt;
  }
  fresh = false;
}

}  // namespace mpm
