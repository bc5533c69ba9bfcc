// CPIC, the compatibility rule near thin rigid surfaces (docs/design.md §13; MLS-MPM paper,
// section 5): a particle and a grid node on opposite sides of a rigid surface do not
// exchange momentum, so that a leg thinner than a cell neither lets the material through nor
// drags the material behind it along.
//
// Colours. Each collider with cpic = true (a sphere, box or arc, free, a child or moving as
// prescribed; at most kMaxCpic of them) gives every point x two bits, from its pose at the
// step's start:
//   near  x is within the band (W dx, W the kernel's width: every particle-node pair of a
//         stencil is at most sqrt(3) W dx / 2 apart, so a surface between them is within the
//         band of both) of the surface, over the surface's extent;
//   side  which side: outside the sphere or box (a point inside counts as near), on the
//         outer side of the arc (rho > radius), for an arc only where its angle lies in
//         [arc_0, arc_1] and |z| <= width / 2 (past its edges a point is near nothing: the
//         material flows round an edge; the simplification of the analytic field).
// A particle p and a node i are incompatible when some surface has both near and their
// sides differ: near_p & near_i & (side_p ^ side_i) != 0.
//
// The transfers, for an incompatible pair (node i, particle p, N = N_i(x_p)):
//   P2G  p does not scatter to i: neither N m_p nor N (m_p v_p + A_p (x_i - x_p)) reach it.
//   G2P  i contributes a ghost velocity instead of its own: v^ = v_p in free flight over the
//        step (+ dt g, then the damping, as a node in the grid update), with the collider rule
//        (colliders.hpp, collide) applied at x_i, with the surface's normal at x_p turned
//        toward p's side (the first incompatible surface by scene order), and the body's
//        velocity field after the grid update (the body has moved by then; the colours stay
//        those of the step's start, as in P2G, so that the two phases agree on the pairs).
//        (On a slip surface the ghosts' rule is frictionless: the friction comes once, below.)
//   and then the particle's own contact: where the step's advection would carry it through
//        the face of a surface it is near, its velocity relative to the body loses the normal
//        part that would cross (it stops dx / 100 short of the face; on a sticky surface the
//        tangential part too). Our addition: with ghosts alone an advancing plate would
//        overtake the particles ahead of it, whose other nodes are slower (an argument, not
//        measured).
//   and last Coulomb friction, one cap per surface: the particle's sliding relative to the
//        body loses up to mu J_n / m_p of speed, J_n the normal impulse it exchanged with the
//        surface in the step (its P2G's press through the dropped pairs, the ghosts' and the
//        contact's normal parts). Without the press the support that the material's stress
//        gives goes without friction, and a box on a slope above the limit creeps.
// The body's momentum. The material's momentum changes through these pairs by exactly
//   P2G  -N A_p (x_i - x_p) per dropped pair (what it did not put on the grid beyond N m_p v_p,
//        which p keeps: its ghost nodes give it back v_p up to the rule),
//   G2P  m_p N (v^ - v_f) per ghost pair (v_f the free flight's velocity: the rest, m_p N
//        (v_f - v_p), is gravity's and the damping's, as on the grid), and m_p (v' - v) by the contact,
// so the body (a free one, or a child's parent) receives the opposite of each, with its
// moment about the body's centre taken at x_i, and is kicked with them at the end of the
// phase (RigidBodies::kick): the total momentum changes by the external impulses only, as
// without CPIC (tests/test_cpic.cpp). A collider that moves as prescribed takes the
// impulses as the domain's walls do.
//
// Only particles near a cpic surface take this path: the dense variants test each
// particle's neighbourhood, the blocked ones whole blocks (a block whose arena may touch a
// band; the per-block choice of the paper's section 3.2). Every other particle runs the
// variant's own transfer. A particle on the path whose pairs are all compatible gets the
// plain kernels' arithmetic, in the order of transfer_kernels.hpp.
#pragma once

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <vector>

#include "mpm/physics/colliders.hpp"
#include "mpm/physics/grid_update.hpp"
#include "mpm/physics/rigid.hpp"
#include "mpm/physics/transfer_kernels.hpp"
#include "mpm/target.hpp"
#include "mpm/types.hpp"

namespace mpm {
MPM_TARGET_BEGIN

inline constexpr int kMaxCpic = kMaxCpicColliders;

// A point's colour: bit r of near for cpic surface r, bit r of side.
struct CpicColour {
  std::uint32_t near = 0, side = 0;
};
inline bool incompatible(CpicColour a, CpicColour b) { return (a.near & b.near & (a.side ^ b.side)) != 0; }
inline int first_incompatible(CpicColour a, CpicColour b) { return std::countr_zero(a.near & b.near & (a.side ^ b.side)); }
// f(r) for every set bit r of m, lowest first (the surfaces in scene order).
template <class F>
inline void for_each_surface(std::uint32_t m, F&& f) {
  for (; m != 0; m &= m - 1) f(std::countr_zero(m));
}

// The cpic colliders of a step: their poses at the step's start (colours, normals) and after
// the grid update (the ghosts' body velocities), in T, and their bounds in double.
template <class T>
struct CpicSet {
  struct Surface {
    Shape shape;
    std::uint32_t index;  // into start's (and now's) list of its shape
    std::uint32_t ref;    // into start.order / start.bound
    int body;             // the free body that takes its impulses, or -1
  };
  ColliderSet<T> start, now;
  std::vector<Surface> surfaces;
  // A ghost starts from the particle's velocity in free flight over the step, as a grid node
  // moves in the grid update: v_p + dt g (with gravity), times exp(-damping dt) (with damping).
  T g_dt[3] = {T(0), T(0), T(0)};
  T damp = T(1);
  T band = T(0);
  // The contact's skin: a particle stops this far from a face, never on it, so that the
  // rounding of its position cannot put it on the other side next step (dx / 100).
  T skin = T(0);
  double band_d = 0.0;
  bool empty() const { return surfaces.empty(); }
};

// Order: the kernel's order (its width W = Order + 1 sets the band).
template <class T, int Order = 2>
CpicSet<T> cpic_at(const SimParams& p, double t, const RigidBodies* bodies) {
  CpicSet<T> s;
  if (!scene_has_cpic(p)) return s;
  s.start = poses_at<T>(p.effects.colliders, t, bodies);
  s.now = s.start;
  if (p.effects.gravity)
    for (int a = 0; a < 3; ++a) s.g_dt[a] = T(p.dt * p.gravity[a]);
  if (p.effects.damping > 0.0) s.damp = damping_factor<T>(p);
  s.band_d = double(Order + 1) * p.dx;
  s.band = T(s.band_d);
  s.skin = T(0.01 * p.dx);
  for (std::size_t c = 0; c < p.effects.colliders.size(); ++c)
    if (p.effects.colliders[c].cpic) {
      const auto& ref = s.start.order[c];
      s.surfaces.push_back({ref.shape, ref.index, std::uint32_t(c), ref.body});
    }
  return s;
}

// After the grid update: the ghosts take the bodies' velocities from their new state.
template <class T>
void cpic_refresh_velocities(CpicSet<T>& s, const SimParams& p, double t, const RigidBodies* bodies) {
  if (!s.empty()) s.now = poses_at<T>(p.effects.colliders, t, bodies);
}

// Whether any point of the world box [lo, hi] may be near a cpic surface: the surfaces
// whose band may reach it, as a mask.
template <class T>
std::uint32_t cpic_mask_near_box(const CpicSet<T>& s, const double lo[3], const double hi[3]) {
  std::uint32_t m = 0;
  for (std::size_t r = 0; r < s.surfaces.size(); ++r)
    if (may_touch(s.start.bound[s.surfaces[r].ref], lo, hi, s.band_d + 1e-3 * s.band_d)) m |= 1u << r;
  return m;
}

// The colour of x for the surfaces in `mask`; with n, also each surface's unit normal at x
// turned toward x's side (n[r], for the surfaces x is near), and with gap, x's distance to
// the surface on its side (the sphere's or box's, inside or out; the arc's face, negative
// within the plate's thickness).
template <class T>
CpicColour cpic_colour(const CpicSet<T>& s, std::uint32_t mask, const T x[3], T (*n)[3] = nullptr, T* gap = nullptr) {
  using std::sqrt;
  CpicColour col;
  for_each_surface(mask, [&](int r) {
    const auto& sf = s.surfaces[std::size_t(r)];
    bool near = false, outside = false;
    T nl[3] = {T(0), T(1), T(0)};  // the outward normal (world), where near
    T g = T(0);
    switch (sf.shape) {
      case Shape::sphere: {
        const auto& sp = s.start.spheres[sf.index];
        const T d[3] = {x[0] - sp.body.c[0], x[1] - sp.body.c[1], x[2] - sp.body.c[2]};
        const T len = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        const T dist = len - sqrt(sp.r2);
        near = dist < s.band;
        outside = dist > T(0);
        g = dist < T(0) ? -dist : dist;
        if (len > T(0))
          for (int a = 0; a < 3; ++a) nl[a] = d[a] / len;
        break;
      }
      case Shape::box: {
        const auto& bx = s.start.boxes[sf.index];
        T d[3], q[3];
        to_local(bx.R, bx.body.c, x, d);
        T out2 = T(0);
        int kmax = 0;
        for (int k = 0; k < 3; ++k) {
          q[k] = (d[k] < T(0) ? -d[k] : d[k]) - bx.half[k];
          if (q[k] > T(0)) out2 = out2 + q[k] * q[k];
          if (q[k] > q[kmax]) kmax = k;
        }
        outside = out2 > T(0);
        near = !outside || out2 < s.band * s.band;
        g = outside ? sqrt(out2) : -q[kmax];
        T nb[3] = {T(0), T(0), T(0)};  // the outward normal in the box's frame
        if (outside) {
          const T inv = T(1) / sqrt(out2);
          for (int k = 0; k < 3; ++k) nb[k] = q[k] > T(0) ? (d[k] < T(0) ? -q[k] : q[k]) * inv : T(0);
        } else {
          nb[kmax] = d[kmax] < T(0) ? T(-1) : T(1);
        }
        for (int a = 0; a < 3; ++a) nl[a] = bx.R[a][0] * nb[0] + bx.R[a][1] * nb[1] + bx.R[a][2] * nb[2];
        break;
      }
      case Shape::arc: {
        const auto& ar = s.start.arcs[sf.index];
        T d[3];
        to_local(ar.R, ar.body.c, x, d);
        const T rho = sqrt(d[0] * d[0] + d[1] * d[1]);
        const T radial = rho - ar.radius;
        if ((radial < T(0) ? -radial : radial) < s.band && (d[2] < T(0) ? -d[2] : d[2]) <= ar.half_width && rho > T(0)) {
          near = arc_angle(ar, d) <= ar.a1;
        }
        outside = radial > T(0);
        g = (radial < T(0) ? -radial : radial) - ar.half_thickness;
        if (rho > T(0)) {
          const T na[2] = {d[0] / rho, d[1] / rho};  // the radial direction in the arc's frame
          for (int a = 0; a < 3; ++a) nl[a] = ar.R[a][0] * na[0] + ar.R[a][1] * na[1];
        }
        break;
      }
      case Shape::plane:
        break;  // refused by the scene parser
    }
    if (near) col.near |= 1u << r;
    if (outside) col.side |= 1u << r;
    if (n) {
      const T sgn = outside ? T(1) : T(-1);
      for (int a = 0; a < 3; ++a) n[r][a] = nl[a] * sgn;
    }
    if (gap) gap[r] = g;
  });
  return col;
}

// Surface r's rigid motion after the grid update (null for a plane, which the parser refuses).
template <class T>
inline const RigidPose<T>* cpic_body_now(const CpicSet<T>& s, int r) {
  const auto& sf = s.surfaces[std::size_t(r)];
  switch (sf.shape) {
    case Shape::sphere: return &s.now.spheres[sf.index].body;
    case Shape::box: return &s.now.boxes[sf.index].body;
    case Shape::arc: return &s.now.arcs[sf.index].body;
    case Shape::plane: break;
  }
  return nullptr;
}

// The ghost velocity of node x_i for particle velocity vp against surface r with normal n
// (toward the particle's side): vp in free flight under the surface's rule, with the body's
// velocity now.
template <class T>
inline void cpic_ghost(const CpicSet<T>& s, int r, const T n[3], const T xi[3], const T vp[3], T out[3]) {
  const RigidPose<T>* body = cpic_body_now(s, r);
  for (int a = 0; a < 3; ++a) out[a] = (vp[a] + s.g_dt[a]) * s.damp;
  if (!body) return;
  if (body->surface == mpm::Surface::sticky) {
    collide<mpm::Surface::sticky>(out, xi, n, *body);
  } else {  // frictionless here: the particle's friction is one Coulomb cap (cpic_g2p_sums)
    RigidPose<T> frictionless = *body;
    frictionless.mu = T(0);
    collide<mpm::Surface::slip>(out, xi, n, frictionless);
  }
}

// What the material gave away through the cpic pairs in one phase, per cpic surface, in
// double: the body (if any) receives it, and its moment about the body's centre.
struct CpicImpulses {
  std::array<std::array<double, 3>, kMaxCpic> dp{}, x_dp{};  // sum dp, sum x_i x dp
  std::uint64_t pairs = 0;                                    // incompatible pairs
  void add(int r, const double x[3], const double d[3]) {
    for (int a = 0; a < 3; ++a) dp[std::size_t(r)][std::size_t(a)] += d[a];
    x_dp[std::size_t(r)][0] += x[1] * d[2] - x[2] * d[1];
    x_dp[std::size_t(r)][1] += x[2] * d[0] - x[0] * d[2];
    x_dp[std::size_t(r)][2] += x[0] * d[1] - x[1] * d[0];
    ++pairs;
  }
  void add(const CpicImpulses& o) {
    for (int r = 0; r < kMaxCpic; ++r)
      for (int a = 0; a < 3; ++a) {
        dp[std::size_t(r)][std::size_t(a)] += o.dp[std::size_t(r)][std::size_t(a)];
        x_dp[std::size_t(r)][std::size_t(a)] += o.x_dp[std::size_t(r)][std::size_t(a)];
      }
    pairs += o.pairs;
  }
};

// Hands the phase's impulses to the bodies: the moment about the body's centre c is
// sum x_i x dp - c x sum dp.
template <class T>
void cpic_kick(const CpicSet<T>& s, const CpicImpulses& imp, RigidBodies* bodies) {
  if (!bodies) return;
  for (std::size_t r = 0; r < s.surfaces.size(); ++r) {
    const int b = s.surfaces[r].body;
    if (b < 0) continue;
    const RigidBodyState& st = bodies->body[std::size_t(b)];
    const auto& d = imp.dp[r];
    const auto& xd = imp.x_dp[r];
    const std::array<double, 3> H = {xd[0] - (st.c[1] * d[2] - st.c[2] * d[1]), xd[1] - (st.c[2] * d[0] - st.c[0] * d[2]),
                                     xd[2] - (st.c[0] * d[1] - st.c[1] * d[0])};
    bodies->kick(std::size_t(b), d, H);
  }
}

// The first surface that makes a particle of colour cp and stencil node n incompatible, or -1;
// xi gets the node's position when the particle is near a surface.
template <class T>
inline int incompatible_surface(const CpicSet<T>& cs, std::uint32_t mask, CpicColour cp, const StencilNode<T>& n, T dx,
                                T xi[3]) {
  if (cp.near == 0) return -1;
  node_position(n.i, n.j, n.k, dx, xi);
  const CpicColour ci = cpic_colour(cs, mask & cp.near, xi);
  return incompatible(cp, ci) ? first_incompatible(cp, ci) : -1;
}

// A velocity v at x relative to a body, split along the unit normal n: vn = (v - v_b) . n and
// the tangential part vt; vb gets the body's velocity at x.
template <class T>
inline T relative_to_body(const RigidPose<T>& body, const T x[3], const T v[3], const T n[3], T vb[3], T vt[3]) {
  body_velocity(body, x, vb);
  const T rel[3] = {v[0] - vb[0], v[1] - vb[1], v[2] - vb[2]};
  const T vn = rel[0] * n[0] + rel[1] * n[1] + rel[2] * n[2];
  for (int a = 0; a < 3; ++a) vt[a] = rel[a] - vn * n[a];
  return vn;
}

// How hard a particle pressed on a surface through its dropped P2G pairs: the normal part
// P = max(0, -n . sum d) of what the body received from it (n toward the particle), on the
// surface r it pressed hardest (-1: none). G2P's friction on the particle is bounded by mu P.
template <class T>
struct CpicPress {
  T impulse = T(0);
  int r = -1;
};

// P2G of one particle on the cpic path: p2g_particle's arithmetic, less the incompatible
// nodes, whose would-be momentum beyond N m_p v_p goes to imp (with the opposite sign: the
// body's). scatter as p2g_particle's. Returns how hard the particle pressed (CpicPress).
template <Scheme S, int Order, class T, Model Md, class Scatter>
inline CpicPress<T> cpic_p2g_particle(const ParticleState<T>& p, const P2GTerms<T>& t, const StepConstants<T, Order, Md>& k,
                                      const CpicSet<T>& cs, std::uint32_t mask, CpicImpulses& imp, Scatter&& scatter) {
  const Stencil<T, Order> s = stencil_at<Order>(p.x, k.inv_dx);
  T nrm[kMaxCpic][3];
  const CpicColour cp = cpic_colour(cs, mask, p.x, nrm);
  double pushed[kMaxCpic][3] = {};  // per surface: what the body received from this particle
  for_each_node<uses_grad_n(S), S != Scheme::pic>(s, k, [&](const StencilNode<T>& n) {
    T dmv[3];
    node_momentum<S>(t, n, dmv);
    T xi[3];
    if (const int r = incompatible_surface(cs, mask, cp, n, k.dx, xi); r >= 0) {
      double xd[3], d[3];
      for (int a = 0; a < 3; ++a) {
        xd[a] = double(xi[a]);
        d[a] = double(dmv[a]) - double(n.N) * double(t.mv[a]);  // the body's: + what the material lost
      }
      imp.add(r, xd, d);
      for (int a = 0; a < 3; ++a) pushed[r][a] += d[a];
      return;
    }
    scatter(n.i, n.j, n.k, dmv, n.N * p.mass);
  });
  CpicPress<T> press;
  for_each_surface(cp.near, [&](int r) {
    const double P = -(pushed[r][0] * double(nrm[r][0]) + pushed[r][1] * double(nrm[r][1]) + pushed[r][2] * double(nrm[r][2]));
    if (P > double(press.impulse)) {
      press.impulse = T(P);
      press.r = r;
    }
  });
  return press;
}

// G2P sums of one particle on the cpic path, as g2p_particle forms them before g2p_finish:
// v and B (and G), with ghost velocities at the incompatible nodes, then the particle's
// contact and friction on v; the body's impulses (the opposite of each change) go to imp.
// gather as g2p_particle's; press: what the particle's P2G returned.
template <Scheme S, int Order, class T, Model Md, class Gather>
inline void cpic_g2p_sums(const ParticleState<T>& p, const StepConstants<T, Order, Md>& k, const CpicSet<T>& cs,
                          std::uint32_t mask, CpicImpulses& imp, Gather&& gather, T v[3], Mat3<T>& B, Mat3<T>& G,
                          CpicPress<T> press) {
  const Stencil<T, Order> s = stencil_at<Order>(p.x, k.inv_dx);
  T nrm[kMaxCpic][3], gap[kMaxCpic];
  const CpicColour cp = cpic_colour(cs, mask, p.x, nrm, gap);
  double normal[kMaxCpic] = {};  // per surface: the normal impulse the particle received (friction's bound)
  for (int r = 0; r < 3; ++r) v[r] = T(0);
  B = Mat3<T>::zero();
  G = Mat3<T>::zero();
  for_each_node<uses_grad_n(S), S != Scheme::pic>(s, k, [&](const StencilNode<T>& n) {
    T xi[3];
    if (const int r = incompatible_surface(cs, mask, cp, n, k.dx, xi); r >= 0) {
      T vi[3];
      cpic_ghost(cs, r, nrm[r], xi, p.v, vi);
      double xd[3], d[3];
      for (int a = 0; a < 3; ++a) {  // what the rule changed of the free flight's velocity
        xd[a] = double(xi[a]);
        d[a] = -double(p.mass) * double(n.N) * (double(vi[a]) - (double(p.v[a]) + double(cs.g_dt[a])) * double(cs.damp));
      }
      normal[r] -= d[0] * double(nrm[r][0]) + d[1] * double(nrm[r][1]) + d[2] * double(nrm[r][2]);
      imp.add(r, xd, d);
      add_node_velocity<S>(n, vi, v, B, G);
      return;
    }
    add_node_velocity<S>(n, gather(n.i, n.j, n.k), v, B, G);
  });
  // The particle's own contact: where this step's advection would carry it closer than the
  // skin to the face of a surface it is near (gap + dt vn < skin, vn its normal velocity
  // relative to the body at x_p), its normal velocity becomes the one that ends the step at
  // the skin, (skin - gap) / dt (on a sticky surface its tangential one too: the friction on
  // a slip one comes below); the body receives the opposite.
  for_each_surface(cp.near, [&](int r) {
    const RigidPose<T>* body = cpic_body_now(cs, r);
    if (!body) return;
    const T* n = nrm[r];
    T vb[3], vt[3];
    const T vn = relative_to_body(*body, p.x, v, n, vb, vt);
    if (!(gap[r] + k.dt * vn < cs.skin)) return;
    const T target = (cs.skin - gap[r]) / k.dt, dvn = target - vn;  // dvn > 0
    const T keep = body->surface == mpm::Surface::sticky ? T(0) : T(1);  // slip: friction below
    normal[r] += double(p.mass) * double(dvn);
    double xd[3], d[3];
    for (int a = 0; a < 3; ++a) {
      const T after = vb[a] + target * n[a] + keep * vt[a];
      xd[a] = double(p.x[a]);
      d[a] = -double(p.mass) * (double(after) - double(v[a]));
      v[a] = after;
    }
    imp.add(r, xd, d);
  });
  // Coulomb friction, once per surface, on the normal impulse the particle exchanged with it in
  // this step: its P2G's press (the support its stress gave through the dropped pairs), the
  // ghosts' and the contact's normal parts. Its sliding relative to the body at x_p loses up to
  // mu (that impulse) / m_p of speed, never reversing; the body receives the opposite. Slip
  // surfaces only (a sticky one's ghosts and contact hold the particle already).
  if (press.r >= 0) normal[press.r] += double(press.impulse);
  for_each_surface(cp.near, [&](int r) {
    if (!(normal[r] > 0.0)) return;
    const RigidPose<T>* body = cpic_body_now(cs, r);
    if (body && body->surface != mpm::Surface::sticky && body->mu > T(0)) {
      T vb[3], vt[3];
      relative_to_body(*body, p.x, v, nrm[r], vb, vt);
      const T len = std::sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]);
      if (len > T(0)) {
        const T cut = std::min(body->mu * T(normal[r]) / p.mass, len) / len;
        double xd[3], d[3];
        for (int a = 0; a < 3; ++a) {
          xd[a] = double(p.x[a]);
          d[a] = double(p.mass) * double(cut * vt[a]);  // the particle loses m cut v_t; the body gets it
          v[a] = v[a] - cut * vt[a];
        }
        imp.add(r, xd, d);
      }
    }
  });
}

MPM_TARGET_END
}  // namespace mpm
