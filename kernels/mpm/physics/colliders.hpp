// Colliders (docs/design.md §9, 11): analytic shapes moving rigidly, acting on the grid nodes inside
// or on them. This header holds their geometry at a time t and the node rule; the grid
// update (grid_update.hpp) decides which nodes see them. Everything acting on a node is
// generic on the number type T, so the float and the double variants run the same code.
//
// The contract (pinned with the scene keys):
// - Pose at t: centre (plane: its point) c(t) = c0 + velocity t; orientation R(t) = the
//   rotation by |w| t about w / |w| (w = angular_velocity, Rodrigues), applied to the
//   plane's normal and the box's axes (a sphere's shape does not change).
// - Inside or on: plane (x - c).n <= 0 (n points out of the solid); sphere |x - c| <= r;
//   box |(R^T (x - c))_k| <= half_k for every k; arc, with d = R^T (x - c), rho = |(d_0, d_1)|
//   and phi = atan2(d_1, d_0) taken into [arc_0, arc_0 + 2 pi): |rho - radius| <=
//   thickness / 2, |d_2| <= width / 2 and phi <= arc_1.
// - Outward normal at x: plane n; sphere (x - c) / |x - c| ((0, 1, 0) at x = c); box: with
//   d = R^T (x - c), the axis k* of the smallest half_k - |d_k| (lowest index on ties),
//   n = R e_k* sign(d_k*), sign(0) = +1. Arc: the nearest of its six faces by the gaps
//   thickness / 2 - |rho - radius| (n = R (cos phi, sin phi, 0) sign(rho - radius)),
//   width / 2 - |d_2| (n = R e_2 sign(d_2)), rho (phi - arc_0) and rho (arc_1 - phi) (the end
//   faces, n = R (sin arc_0, -cos arc_0, 0) and R (-sin arc_1, cos arc_1, 0)), lowest on ties
//   in that order.
// - Collider velocity at x: v_c = velocity + w x (x - c(t)).
// - sticky: v = v_c. slip: v_rel = v - v_c, vn = v_rel.n; only if vn < 0:
//   v_t = v_rel - vn n, with friction mu > 0 v_t *= max(0, 1 + mu vn / |v_t|) (0 when
//   |v_t| = 0), v = v_c + v_t.
//
// The pose is computed once per step in double and converted to T (poses_at); nodes then
// only do the T arithmetic below. A free body (Collider::mass > 0, rigid.hpp) takes its pose
// and velocities from its state instead of the prescribed motion; a kinematic child
// (Collider::parent) its parent's, composed with its hip's turn: R = R_p rot(hip_axis,
// phase + motor_speed t), hip h = c_p + R_p center, c = h + R offset,
// w = w_p + R_p hip_axis motor_speed, v(c) = v_p + w_p x (c - c_p) + (w - w_p) x (c - h).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "mpm/physics/rigid.hpp"
#include "mpm/target.hpp"
#include "mpm/types.hpp"

// Compiled without FMA contraction, like the grid update that uses it (grid_update.hpp).
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")

namespace mpm {
MPM_TARGET_BEGIN

using Mat3d = std::array<std::array<double, 3>, 3>;

// The rotation by angle |w| t about w / |w| (Rodrigues: R = I + sin(a) K + (1 - cos(a)) K^2
// with K the cross-product matrix of the unit axis); the identity when w = 0.
inline Mat3d rotation_at(const std::array<double, 3>& w, double t) {
  Mat3d R{};
  for (int a = 0; a < 3; ++a) R[a][a] = 1.0;
  const double len = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  if (!(len > 0.0)) return R;
  const double k[3] = {w[0] / len, w[1] / len, w[2] / len};
  const double angle = len * t, s = std::sin(angle), c1 = 1.0 - std::cos(angle);
  const double K[3][3] = {{0.0, -k[2], k[1]}, {k[2], 0.0, -k[0]}, {-k[1], k[0], 0.0}};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      double kk = 0.0;  // (K^2)_rc
      for (int m = 0; m < 3; ++m) kk += K[r][m] * K[m][c];
      R[r][c] += s * K[r][c] + c1 * kk;
    }
  return R;
}

// What every shape shares: the rigid motion at t and the surface.
template <class T>
struct RigidPose {
  T c[3];  // centre (plane: its point) at t
  T v[3];  // linear velocity
  T w[3];  // angular velocity, about c
  Surface surface = Surface::slip;
  T mu = T(0);  // Coulomb friction (slip only)
};
template <class T>
struct PlanePose {
  RigidPose<T> body;
  T n[3];  // unit outward normal at t
};
template <class T>
struct SpherePose {
  RigidPose<T> body;
  T r2;  // radius squared
};
template <class T>
struct BoxPose {
  RigidPose<T> body;
  T R[3][3];  // columns: the box's axes at t
  T half[3];
};
template <class T>
struct ArcPose {
  RigidPose<T> body;
  T R[3][3];  // columns: the arc's local axes at t (the cylinder's axis is the third)
  T radius, half_thickness, half_width;
  T a0, a1;                 // the angles of its ends, a0 < a1 <= a0 + 2 pi
  T end0[2], end1[2];       // the end faces' outward normals in the local x-y plane
};

// One collider's world-space bound at t, in double, for the grid update's conservative
// per-tile test (may_touch).
struct ColliderBound {
  Shape shape;
  std::array<double, 3> c;  // centre / point at t
  std::array<double, 3> n;  // plane: normal at t
  std::array<double, 3> e;  // box: half extents of its axis-aligned bounding box
  double r = 0.0;           // sphere: radius; arc: of a sphere about c that holds it
};

// The colliders of a scene at time t, converted to T once per step and grouped by shape:
// each shape's list is looped with its own code, so no node switches on a shape. `order`
// keeps the scene order ({shape, index into that shape's list}): a node inside two
// colliders meets them in scene order, as the contract says.
template <class T>
struct ColliderSet {
  struct Ref {
    Shape shape;
    Surface surface;
    std::uint32_t index;
    int body = -1;  // a free body's index in RigidBodies::body, or -1
  };
  std::vector<PlanePose<T>> planes;
  std::vector<SpherePose<T>> spheres;
  std::vector<BoxPose<T>> boxes;
  std::vector<ArcPose<T>> arcs;
  std::vector<Ref> order;           // scene order
  std::vector<ColliderBound> bound;  // scene order, in double
  bool empty() const { return order.empty(); }
};

// `bodies`: the free bodies' states (null: every collider moves as prescribed).
template <class T>
ColliderSet<T> poses_at(const std::vector<Collider>& colliders, double t, const RigidBodies* bodies = nullptr) {
  ColliderSet<T> set;
  for (std::size_t ci = 0; ci < colliders.size(); ++ci) {
    const Collider& col = colliders[ci];
    // The free body whose state gives the pose (its own, or a child's parent's), or -1.
    const std::size_t owner = col.parent >= 0 ? std::size_t(col.parent) : ci;
    const int free_body = bodies && owner < bodies->of_collider.size() ? bodies->of_collider[owner] : -1;
    const RigidBodyState* st = free_body >= 0 ? &bodies->body[std::size_t(free_body)] : nullptr;
    std::array<double, 3> c{}, vel{}, w{};
    Mat3d R{};
    if (col.parent >= 0 && st) {
      const Mat3d turn = rotation_at(col.hip_axis, col.phase + col.motor_speed * t);
      double h[3], wl[3];  // the hip in the world; the leg's own angular velocity
      for (int a = 0; a < 3; ++a) {
        h[a] = st->c[a];
        wl[a] = 0.0;
        for (int k = 0; k < 3; ++k) {
          h[a] += st->R[a][k] * col.center[k];
          wl[a] += st->R[a][k] * col.hip_axis[k] * col.motor_speed;
        }
        for (int k = 0; k < 3; ++k) {
          R[a][k] = 0.0;
          for (int m = 0; m < 3; ++m) R[a][k] += st->R[a][m] * turn[m][k];
        }
      }
      for (int a = 0; a < 3; ++a) {
        c[a] = h[a];
        for (int k = 0; k < 3; ++k) c[a] += R[a][k] * col.offset[k];
        w[a] = st->w[a] + wl[a];
      }
      const double rp[3] = {c[0] - st->c[0], c[1] - st->c[1], c[2] - st->c[2]};
      const double rh[3] = {c[0] - h[0], c[1] - h[1], c[2] - h[2]};
      for (int a = 0; a < 3; ++a) {
        const int b = (a + 1) % 3, d = (a + 2) % 3;
        vel[a] = st->v[a] + (st->w[b] * rp[d] - st->w[d] * rp[b]) + (wl[b] * rh[d] - wl[d] * rh[b]);
      }
    } else if (st) {
      c = st->c, vel = st->v, w = st->w, R = st->R;
    } else {
      for (int a = 0; a < 3; ++a) c[a] = col.center[a] + col.velocity[a] * t;
      vel = col.velocity, w = col.angular_velocity;
      R = rotation_at(col.angular_velocity, t);
    }
    RigidPose<T> body;
    for (int a = 0; a < 3; ++a) {
      body.c[a] = T(c[a]);
      body.v[a] = T(vel[a]);
      body.w[a] = T(w[a]);
    }
    body.surface = col.surface;
    body.mu = T(col.friction);
    ColliderBound b{col.shape, c, {0.0, 0.0, 0.0}, {0.0, 0.0, 0.0}, 0.0};
    switch (col.shape) {
      case Shape::plane: {
        PlanePose<T> pl{body, {}};
        double n[3], len2 = 0.0;
        for (int a = 0; a < 3; ++a) {
          n[a] = R[a][0] * col.normal[0] + R[a][1] * col.normal[1] + R[a][2] * col.normal[2];
          len2 += n[a] * n[a];
        }
        const double len = std::sqrt(len2);  // 1 up to rounding (the parser normalizes)
        for (int a = 0; a < 3; ++a) {
          b.n[a] = n[a] / len;
          pl.n[a] = T(b.n[a]);
        }
        set.order.push_back({Shape::plane, col.surface, std::uint32_t(set.planes.size()), free_body});
        set.planes.push_back(pl);
        break;
      }
      case Shape::sphere: {
        set.order.push_back({Shape::sphere, col.surface, std::uint32_t(set.spheres.size()), free_body});
        set.spheres.push_back({body, T(col.radius * col.radius)});
        b.r = col.radius;
        break;
      }
      case Shape::box: {
        BoxPose<T> bx{body, {}, {}};
        for (int r = 0; r < 3; ++r) {
          bx.half[r] = T(col.half[r]);
          b.e[r] = 0.0;
          for (int k = 0; k < 3; ++k) {
            bx.R[r][k] = T(R[r][k]);
            b.e[r] += std::fabs(R[r][k]) * col.half[k];
          }
        }
        set.order.push_back({Shape::box, col.surface, std::uint32_t(set.boxes.size()), free_body});
        set.boxes.push_back(bx);
        break;
      }
      case Shape::arc: {
        ArcPose<T> ar{body, {}, T(col.radius), T(0.5 * col.thickness), T(0.5 * col.width), T(col.arc[0]), T(col.arc[1]),
                      {T(std::sin(col.arc[0])), T(-std::cos(col.arc[0]))}, {T(-std::sin(col.arc[1])), T(std::cos(col.arc[1]))}};
        for (int r = 0; r < 3; ++r)
          for (int k = 0; k < 3; ++k) ar.R[r][k] = T(R[r][k]);
        b.r = col.radius + 0.5 * col.thickness + 0.5 * col.width;
        set.order.push_back({Shape::arc, col.surface, std::uint32_t(set.arcs.size()), free_body});
        set.arcs.push_back(ar);
        break;
      }
    }
    set.bound.push_back(b);
  }
  return set;
}

// Whether a collider may act on some node of the world box [lo, hi] (a tile's nodes): a
// conservative test, true whenever a node in the box can be inside or on the collider.
// `margin` widens the box for the rounding of T's positions and poses.
inline bool may_touch(const ColliderBound& b, const double lo_in[3], const double hi_in[3], double margin) {
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = lo_in[a] - margin;
    hi[a] = hi_in[a] + margin;
  }
  switch (b.shape) {
    case Shape::plane: {  // the box corner farthest into the solid
      double s = 0.0;
      for (int a = 0; a < 3; ++a) s += ((b.n[a] > 0.0 ? lo[a] : hi[a]) - b.c[a]) * b.n[a];
      return s <= 0.0;
    }
    case Shape::sphere:  // box-to-centre distance (an arc: to a sphere that holds it)
    case Shape::arc: {
      double d2 = 0.0;
      for (int a = 0; a < 3; ++a) {
        const double d = b.c[a] < lo[a] ? lo[a] - b.c[a] : b.c[a] > hi[a] ? b.c[a] - hi[a] : 0.0;
        d2 += d * d;
      }
      return d2 <= b.r * b.r;
    }
    case Shape::box:  // against the oriented box's axis-aligned bounding box
      for (int a = 0; a < 3; ++a)
        if (b.c[a] + b.e[a] < lo[a] || b.c[a] - b.e[a] > hi[a]) return false;
      return true;
  }
  return true;
}

// x in the frame of a pose with axes R (columns) about c: d = R^T (x - c).
template <class T>
inline void to_local(const T R[3][3], const T c[3], const T x[3], T d[3]) {
  const T r[3] = {x[0] - c[0], x[1] - c[1], x[2] - c[2]};
  for (int k = 0; k < 3; ++k) d[k] = R[0][k] * r[0] + R[1][k] * r[1] + R[2][k] * r[2];
}

// The arc's angle of a point d in its frame, atan2(d_1, d_0) taken into [a0, a0 + 2 pi).
template <class T>
inline T arc_angle(const ArcPose<T>& p, const T d[3]) {
  const T two_pi = T(6.283185307179586);
  T phi = T(std::atan2(d[1], d[0]));
  while (phi < p.a0) phi = phi + two_pi;
  while (phi >= p.a0 + two_pi) phi = phi - two_pi;
  return phi;
}

// The collider's velocity at x: v + w x (x - c).
template <class T>
inline void body_velocity(const RigidPose<T>& b, const T x[3], T vc[3]) {
  const T r[3] = {x[0] - b.c[0], x[1] - b.c[1], x[2] - b.c[2]};
  vc[0] = b.v[0] + (b.w[1] * r[2] - b.w[2] * r[1]);
  vc[1] = b.v[1] + (b.w[2] * r[0] - b.w[0] * r[2]);
  vc[2] = b.v[2] + (b.w[0] * r[1] - b.w[1] * r[0]);
}

// The surface rule on a node velocity v at x inside or on the collider, outward normal n.
template <Surface S, class T>
inline void collide(T v[3], const T x[3], const T n[3], const RigidPose<T>& b) {
  using std::sqrt;
  T vc[3];
  body_velocity(b, x, vc);
  if constexpr (S == Surface::sticky) {
    v[0] = vc[0];
    v[1] = vc[1];
    v[2] = vc[2];
  } else {
    const T rel[3] = {v[0] - vc[0], v[1] - vc[1], v[2] - vc[2]};
    const T vn = rel[0] * n[0] + rel[1] * n[1] + rel[2] * n[2];
    if (!(vn < T(0))) return;  // separating or resting: unchanged
    T vt[3] = {rel[0] - vn * n[0], rel[1] - vn * n[1], rel[2] - vn * n[2]};
    if (b.mu > T(0)) {
      const T len = sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]);
      const T keep = T(1) + b.mu * vn / len;  // |v_t| - mu |vn|, relative to |v_t|
      const T s = len > T(0) && keep > T(0) ? keep : T(0);
      for (int a = 0; a < 3; ++a) vt[a] = vt[a] * s;
    }
    for (int a = 0; a < 3; ++a) v[a] = vc[a] + vt[a];
  }
}

// The shapes' node rules: apply the collider to node velocity v at x if x is inside or on.
template <Surface S, class T>
inline void apply_plane(const PlanePose<T>& p, const T x[3], T v[3]) {
  const T s = (x[0] - p.body.c[0]) * p.n[0] + (x[1] - p.body.c[1]) * p.n[1] + (x[2] - p.body.c[2]) * p.n[2];
  if (s <= T(0)) collide<S>(v, x, p.n, p.body);
}

template <Surface S, class T>
inline void apply_sphere(const SpherePose<T>& p, const T x[3], T v[3]) {
  using std::sqrt;
  const T d[3] = {x[0] - p.body.c[0], x[1] - p.body.c[1], x[2] - p.body.c[2]};
  const T d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
  if (!(d2 <= p.r2)) return;
  T n[3] = {T(0), T(1), T(0)};
  if (d2 > T(0)) {
    const T inv = T(1) / sqrt(d2);
    for (int a = 0; a < 3; ++a) n[a] = d[a] * inv;
  }
  collide<S>(v, x, n, p.body);
}

template <Surface S, class T>
inline void apply_box(const BoxPose<T>& p, const T x[3], T v[3]) {
  T d[3], gap[3];  // d = R^T (x - c); gap_k = half_k - |d_k| (>= 0 inside)
  to_local(p.R, p.body.c, x, d);
  for (int k = 0; k < 3; ++k) {
    gap[k] = p.half[k] - (d[k] < T(0) ? -d[k] : d[k]);
    if (gap[k] < T(0)) return;
  }
  int kk = 0;  // the nearest face's axis, lowest index on ties
  if (gap[1] < gap[kk]) kk = 1;
  if (gap[2] < gap[kk]) kk = 2;
  const T sign = d[kk] >= T(0) ? T(1) : T(-1);
  const T n[3] = {p.R[0][kk] * sign, p.R[1][kk] * sign, p.R[2][kk] * sign};
  collide<S>(v, x, n, p.body);
}

// The impulse a free body gave the node of mass m at x, whose velocity went from v0 to v:
// the body receives -m (v - v0) and its moment about the body's centre (rigid.hpp), in double.
template <class T>
inline void add_reaction(RigidBodyState& b, T m, const double x[3], const T v0[3], const T v[3]) {
  double dp[3], r[3];
  for (int a = 0; a < 3; ++a) {
    dp[a] = -double(m) * (double(v[a]) - double(v0[a]));
    r[a] = x[a] - b.c[a];
    b.impulse[a] += dp[a];
  }
  b.angular_impulse[0] += r[1] * dp[2] - r[2] * dp[1];
  b.angular_impulse[1] += r[2] * dp[0] - r[0] * dp[2];
  b.angular_impulse[2] += r[0] * dp[1] - r[1] * dp[0];
}

template <Surface S, class T>
inline void apply_arc(const ArcPose<T>& p, const T x[3], T v[3]) {
  using std::sqrt;
  T d[3];
  to_local(p.R, p.body.c, x, d);
  const T rho = sqrt(d[0] * d[0] + d[1] * d[1]);
  const T radial = rho - p.radius;
  const T g_radial = p.half_thickness - (radial < T(0) ? -radial : radial);
  const T g_axial = p.half_width - (d[2] < T(0) ? -d[2] : d[2]);
  if (g_radial < T(0) || g_axial < T(0)) return;
  const T phi = arc_angle(p, d);
  if (phi > p.a1) return;
  const T g0 = rho * (phi - p.a0), g1 = rho * (p.a1 - phi);
  T nl[3];  // the normal in the arc's frame
  const T gaps[4] = {g_radial, g_axial, g0, g1};
  int kk = 0;
  for (int k = 1; k < 4; ++k)
    if (gaps[k] < gaps[kk]) kk = k;
  if (kk == 0) {
    const T sign = radial >= T(0) ? T(1) : T(-1);
    const T inv = rho > T(0) ? T(1) / rho : T(0);
    nl[0] = rho > T(0) ? d[0] * inv * sign : sign;
    nl[1] = d[1] * inv * sign;
    nl[2] = T(0);
  } else if (kk == 1) {
    nl[0] = nl[1] = T(0);
    nl[2] = d[2] >= T(0) ? T(1) : T(-1);
  } else {
    const T* e = kk == 2 ? p.end0 : p.end1;
    nl[0] = e[0], nl[1] = e[1], nl[2] = T(0);
  }
  T n[3];
  for (int a = 0; a < 3; ++a) n[a] = p.R[a][0] * nl[0] + p.R[a][1] * nl[1] + p.R[a][2] * nl[2];
  collide<S>(v, x, n, p.body);
}

// One collider of the set on one node, by a runtime switch on its shape and surface: the
// lazy grid update's way (the tiled one switches once per tile and collider instead).
template <class T>
inline void apply_collider(const ColliderSet<T>& set, const typename ColliderSet<T>::Ref& ref, const T x[3], T v[3]) {
  const bool sticky = ref.surface == Surface::sticky;
  switch (ref.shape) {
    case Shape::plane:
      if (sticky) apply_plane<Surface::sticky>(set.planes[ref.index], x, v);
      else apply_plane<Surface::slip>(set.planes[ref.index], x, v);
      break;
    case Shape::sphere:
      if (sticky) apply_sphere<Surface::sticky>(set.spheres[ref.index], x, v);
      else apply_sphere<Surface::slip>(set.spheres[ref.index], x, v);
      break;
    case Shape::box:
      if (sticky) apply_box<Surface::sticky>(set.boxes[ref.index], x, v);
      else apply_box<Surface::slip>(set.boxes[ref.index], x, v);
      break;
    case Shape::arc:
      if (sticky) apply_arc<Surface::sticky>(set.arcs[ref.index], x, v);
      else apply_arc<Surface::slip>(set.arcs[ref.index], x, v);
      break;
  }
}

MPM_TARGET_END
}  // namespace mpm

#pragma GCC pop_options
