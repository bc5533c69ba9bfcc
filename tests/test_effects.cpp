// The grid effects of docs/design.md §9 (kernels/mpm/physics/grid_update.hpp, colliders.hpp):
// - the node rule on a small DenseGrid<double>, case by case against the contract's formulas
//   (plane slip, Coulomb friction, sticky, moving and rotating colliders, the box's nearest
//   face, the rotated plane normal);
// - the compiled path (effects as types, tiles) against the lazy one (runtime flags per
//   node), bit for bit, with every effect on;
// - the tiles' path counts;
// - every registered variant: a body held by a plane's friction stays at rest, a spinning
//   sphere drags a body along, and a scene with every effect agrees with the reference of
//   the variant's scheme.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <numbers>
#include <random>

#include "mpm/harness/compare.hpp"
#include "mpm/harness/verify.hpp"
#include "mpm/physics/grid_update.hpp"
#include "test_util.hpp"

namespace {

using Vec = std::array<double, 3>;

double dot(const Vec& a, const Vec& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec cross(const Vec& a, const Vec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec unit(const Vec& a) {
  const double l = std::sqrt(dot(a, a));
  return {a[0] / l, a[1] / l, a[2] / l};
}

// ---------------------------------------------------------------------------------------
// The node rule, on a 16^3-node grid at dx = 1/16 (node positions exact in binary), no
// gravity, no boundary, every node with m = 1 and v = 0 unless a test sets it.

constexpr double kDx = 1.0 / 16.0;

struct NodeCase {
  mpm::SimParams p;
  mpm::DenseGrid<double> grid;
  NodeCase() {
    p.dx = kDx;
    p.dt = 1e-3;
    p.gravity = {0, 0, 0};
    p.effects = {};
    p.effects.gravity = false;
    grid.allocate({0, 0, 0}, {16, 16, 16});
    for (std::size_t id = 0; id < grid.nodes(); ++id) grid.node(id)[3] = 1.0;
  }
  void set(int i, int j, int k, const Vec& v) {
    double* n = grid.node(grid.id(i, j, k));
    for (int a = 0; a < 3; ++a) n[a] = v[a];  // m = 1: momentum = velocity
  }
  Vec get(int i, int j, int k) const {
    const double* n = grid.node(grid.id(i, j, k));
    return {n[0], n[1], n[2]};
  }
  void update(double t = 0.0) { mpm::update_grid(grid, p, t); }
};

mpm::Collider plane(const Vec& point, const Vec& normal, mpm::Surface s = mpm::Surface::slip, double mu = 0.0) {
  mpm::Collider c;
  c.shape = mpm::Shape::plane;
  c.center = point;
  c.normal = unit(normal);
  c.surface = s;
  c.friction = mu;
  return c;
}
mpm::Collider sphere(const Vec& centre, double r, mpm::Surface s = mpm::Surface::slip, double mu = 0.0) {
  mpm::Collider c;
  c.shape = mpm::Shape::sphere;
  c.center = centre;
  c.radius = r;
  c.surface = s;
  c.friction = mu;
  return c;
}
mpm::Collider box(const Vec& centre, const Vec& half, mpm::Surface s = mpm::Surface::slip, double mu = 0.0) {
  mpm::Collider c;
  c.shape = mpm::Shape::box;
  c.center = centre;
  c.half = half;
  c.surface = s;
  c.friction = mu;
  return c;
}

void expect_vec_near(const Vec& got, const Vec& want, double tol, const char* what) {
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(got[a], want[a], tol) << what << ", component " << a;
}

// Slip removes the inward normal component only: tangential parts stay, a node moving out
// (or along) is untouched, so is a node outside; "on" the plane counts as inside.
TEST(NodeRule, PlaneSlipRemovesOnlyTheInwardNormalComponent) {
  NodeCase c;
  const Vec n = unit({1.0, 2.0, 0.5});
  c.p.effects.colliders = {plane({0.5, 0.5, 0.5}, n)};
  const Vec v_in = {0.3, -0.5, 0.2};  // v.n < 0: into the solid
  const Vec v_out = {0.3, 0.5, 0.2};  // v.n > 0: leaving it
  c.set(6, 6, 6, v_in);               // inside: (x - c).n < 0
  c.set(6, 6, 7, v_out);              // inside, separating
  c.set(8, 8, 8, v_in);               // on the plane: (x - c).n = 0
  c.set(10, 10, 10, v_in);            // outside
  c.update();
  const double vn = dot(v_in, n);
  const Vec want = {v_in[0] - vn * n[0], v_in[1] - vn * n[1], v_in[2] - vn * n[2]};
  expect_vec_near(c.get(6, 6, 6), want, 1e-15, "inside");
  EXPECT_NEAR(dot(c.get(6, 6, 6), n), 0.0, 1e-15);
  expect_vec_near(c.get(8, 8, 8), want, 1e-15, "on the plane");
  EXPECT_EQ(c.get(6, 6, 7), v_out);
  EXPECT_EQ(c.get(10, 10, 10), v_in);
  EXPECT_EQ(c.get(12, 3, 3), (Vec{0, 0, 0}));  // at rest and inside: stays at rest
}

// Coulomb friction: |v_t| shrinks by mu |vn|, and stops at 0 when |v_t| <= mu |vn|.
TEST(NodeRule, FrictionReducesTheTangentialPartByMuVnAndStopsIt) {
  NodeCase c;
  c.p.effects.colliders = {plane({0, 0.5, 0}, {0, 1, 0}, mpm::Surface::slip, 0.3)};
  c.set(4, 2, 4, {1.0, -1.0, 0.0});   // |v_t| = 1 > 0.3: slides on at 0.7
  c.set(5, 2, 5, {0.6, -2.0, 0.8});   // |v_t| = 1, mu |vn| = 0.6: 0.4 left, same direction
  c.set(6, 2, 6, {0.2, -1.0, 0.0});   // |v_t| = 0.2 <= 0.3: stops
  c.set(7, 2, 7, {0.3, -1.0, 0.0});   // |v_t| = mu |vn| exactly: stops
  c.set(8, 2, 8, {0.0, -1.0, 0.0});   // no tangential part
  c.update();
  expect_vec_near(c.get(4, 2, 4), {0.7, 0, 0}, 1e-15, "slides");
  expect_vec_near(c.get(5, 2, 5), {0.24, 0, 0.32}, 1e-15, "slides, 2D tangent");
  EXPECT_EQ(c.get(6, 2, 6), (Vec{0, 0, 0}));
  expect_vec_near(c.get(7, 2, 7), {0, 0, 0}, 1e-16, "at the limit");
  EXPECT_EQ(c.get(8, 2, 8), (Vec{0, 0, 0}));
}

// Sticky: the node takes the collider's velocity, whatever it had, inside or on only.
TEST(NodeRule, StickySetsTheColliderVelocity) {
  NodeCase c;
  mpm::Collider s = sphere({0.5, 0.5, 0.5}, 0.2, mpm::Surface::sticky);
  s.velocity = {0.1, -0.2, 0.3};
  c.p.effects.colliders = {s};
  c.set(8, 8, 8, {5, 6, 7});    // the centre
  c.set(10, 8, 8, {1, 1, 1});   // inside: |x - c| = 0.125
  c.set(12, 8, 8, {1, 1, 1});   // outside: 0.25 > 0.2
  c.update();
  EXPECT_EQ(c.get(8, 8, 8), s.velocity);
  EXPECT_EQ(c.get(10, 8, 8), s.velocity);
  EXPECT_EQ(c.get(12, 8, 8), (Vec{1, 1, 1}));
}

// A moving collider: the centre is c0 + velocity t, and slip works on the relative velocity.
TEST(NodeRule, MovingColliderUsesItsPositionAtTAndTheRelativeVelocity) {
  NodeCase c;
  mpm::Collider pl = plane({0, 0.25, 0}, {0, 1, 0});
  pl.velocity = {0.5, 1.0, 0.0};  // rising: at t = 0.25 its surface is at y = 0.5
  c.p.effects.colliders = {pl};
  c.set(4, 6, 4, {0, 0, 0});      // y = 0.375: outside at t = 0, inside at t = 0.25
  c.set(5, 7, 5, {0.2, 3.0, 0});  // inside, but outrunning the plane: unchanged
  c.set(6, 10, 6, {0, -1, 0});    // y = 0.625: outside at t = 0.25
  c.update(0.25);
  expect_vec_near(c.get(4, 6, 4), {0, 1.0, 0}, 1e-15, "pushed along: v_n = the plane's");
  EXPECT_EQ(c.get(5, 7, 5), (Vec{0.2, 3.0, 0}));
  EXPECT_EQ(c.get(6, 10, 6), (Vec{0, -1, 0}));

  NodeCase c0;  // the same plane at t = 0 leaves y = 0.375 alone
  c0.p.effects.colliders = {pl};
  c0.set(4, 6, 4, {0, -1, 0});
  c0.update(0.0);
  EXPECT_EQ(c0.get(4, 6, 4), (Vec{0, -1, 0}));
}

// A rotating collider: v_c = w x (x - c). Sticky nodes take it; a slipping node pressed in
// with friction is dragged along the surface.
TEST(NodeRule, RotatingColliderVelocityIsWCrossR) {
  const Vec centre = {0.5, 0.5, 0.5}, w = {0.0, 0.0, 2.0};
  {
    NodeCase c;
    mpm::Collider s = sphere(centre, 0.2, mpm::Surface::sticky);
    s.angular_velocity = w;
    c.p.effects.colliders = {s};
    c.set(10, 8, 8, {1, 1, 1});  // r = (0.125, 0, 0): w x r = (0, 0.25, 0)
    c.set(8, 9, 7, {1, 1, 1});   // r = (0, 0.0625, -0.0625): w x r = (-0.125, 0, 0)
    c.update(0.3);               // a sphere's shape does not change with its rotation
    expect_vec_near(c.get(10, 8, 8), {0, 0.25, 0}, 1e-15, "sticky, +x");
    expect_vec_near(c.get(8, 9, 7), {-0.125, 0, 0}, 1e-15, "sticky, +y -z");
  }
  {
    NodeCase c;
    mpm::Collider s = sphere(centre, 0.2, mpm::Surface::slip, 0.1);
    s.angular_velocity = w;
    c.p.effects.colliders = {s};
    // n = (1, 0, 0), v_c = (0, 0.25, 0); v_rel = (-1, -0.25, 0), vn = -1, v_t = (0, -0.25, 0),
    // |v_t| - mu |vn| = 0.15: v = v_c + (0, -0.15, 0) = (0, 0.1, 0).
    c.set(10, 8, 8, {-1, 0, 0});
    c.update();
    expect_vec_near(c.get(10, 8, 8), {0, 0.1, 0}, 1e-15, "slip with friction");
  }
}

// Nodes outside every collider keep (mv)/m exactly; so does a node inside with v.n > 0.
TEST(NodeRule, NodesOutsideAreUntouched) {
  NodeCase c;
  c.p.effects.colliders = {plane({0, 0.1, 0}, {0, 1, 0}, mpm::Surface::sticky), sphere({0.5, 0.5, 0.5}, 0.15),
                           box({0.75, 0.75, 0.25}, {0.1, 0.05, 0.12}, mpm::Surface::sticky)};
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (std::size_t id = 0; id < c.grid.nodes(); ++id)
    for (int a = 0; a < 3; ++a) c.grid.node(id)[a] = u(rng);
  const mpm::DenseGrid<double> before = c.grid;
  c.update();
  int outside = 0, changed_inside = 0;
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j)
      for (int k = 0; k < 16; ++k) {
        const Vec x = {i * kDx, j * kDx, k * kDx};
        const bool in_plane = x[1] <= 0.1;
        const Vec d = {x[0] - 0.5, x[1] - 0.5, x[2] - 0.5};
        const bool in_sphere = dot(d, d) <= 0.15 * 0.15;
        const bool in_box = std::abs(x[0] - 0.75) <= 0.1 && std::abs(x[1] - 0.75) <= 0.05 && std::abs(x[2] - 0.25) <= 0.12;
        const double* a = c.grid.node(c.grid.id(i, j, k));
        const double* b = before.node(before.id(i, j, k));
        const bool same = a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
        if (!in_plane && !in_sphere && !in_box) {
          ++outside;
          EXPECT_TRUE(same) << "node " << i << "," << j << "," << k << " outside every collider changed";
        } else if (!same) {
          ++changed_inside;
        }
      }
  EXPECT_GT(outside, 3000);
  EXPECT_GT(changed_inside, 300);  // the test would notice colliders that do nothing
}

// The box's normal is that of its nearest face (lowest axis on ties, + at the centre), and
// the box's axes turn with its angular velocity.
TEST(NodeRule, BoxNormalPicksTheNearestFace) {
  const Vec centre = {0.5, 0.5, 0.5};
  NodeCase c;
  c.p.effects.colliders = {box(centre, {0.1875, 0.125, 0.3})};
  c.set(10, 9, 8, {-1, -1, -1});  // d = (0.125, 0.0625, 0): gaps 0.0625, 0.0625, 0.3: a tie, +x
  c.set(9, 9, 8, {-1, -1, -1});   // d = (0.0625, 0.0625, 0): gaps 0.125, 0.0625: +y
  c.set(6, 8, 8, {1, 0.5, 0});    // d = (-0.125, 0, 0): gaps 0.0625, 0.125: -x
  c.set(8, 8, 3, {0, 0, 1});      // d = (0, 0, -0.3125): outside (|d_z| > 0.3)
  c.set(8, 8, 13, {0, 0, -1});    // d = (0, 0, 0.3125): outside
  c.set(8, 8, 4, {0, 1, 1});      // d = (0, 0, -0.25): gaps 0.1875, 0.125, 0.05: -z, v.n = -1
  c.update();
  EXPECT_EQ(c.get(10, 9, 8), (Vec{0, -1, -1}));
  EXPECT_EQ(c.get(9, 9, 8), (Vec{-1, 0, -1}));
  EXPECT_EQ(c.get(6, 8, 8), (Vec{0, 0.5, 0}));
  EXPECT_EQ(c.get(8, 8, 3), (Vec{0, 0, 1}));
  EXPECT_EQ(c.get(8, 8, 13), (Vec{0, 0, -1}));
  EXPECT_EQ(c.get(8, 8, 4), (Vec{0, 1, 0}));

  NodeCase z;  // at the centre every gap is its half extent: the smallest is x's, sign(0) = +
  z.p.effects.colliders = {box(centre, {0.1, 0.2, 0.3})};
  z.set(8, 8, 8, {-1, 0.5, 0.25});
  z.set(8, 8, 9, {2, 0.5, 0.25});  // d_z = 0.0625: gaps 0.1, 0.2, 0.2375: +x, leaving
  z.update();
  EXPECT_EQ(z.get(8, 8, 8), (Vec{0, 0.5, 0.25}));
  EXPECT_EQ(z.get(8, 8, 9), (Vec{2, 0.5, 0.25}));

  // Turned a quarter about z (w t = pi / 2): the box's x axis points along world +y, so
  // the long half extent (0.3, box x) now spans world y. Node (8, 12, 8): r = (0, 0.25, 0),
  // d = R^T r = (0.25, 0, 0): inside (0.25 <= 0.3), nearest face box +x = world +y. The
  // rotation moves the node: v_c = w x r = (-w 0.25, 0, 0).
  NodeCase r;
  mpm::Collider b = box(centre, {0.3, 0.1, 0.2});
  const double w = 0.5, t = std::numbers::pi / 2 / w;
  b.angular_velocity = {0, 0, w};
  r.p.effects.colliders = {b};
  r.set(8, 12, 8, {0.4, -1.0, 0.0});
  r.set(12, 8, 8, {-1.0, 0.0, 0.0});  // world x = box -y: |d_y| = 0.25 > 0.1: outside
  r.update(t);
  // v_rel = (0.4 + 0.125, -1, 0), vn = -1: v = v_c + (0.525, 0, 0) = (0.4, 0, 0).
  expect_vec_near(r.get(8, 12, 8), {0.4, 0.0, 0.0}, 1e-12, "rotated box");
  EXPECT_EQ(r.get(12, 8, 8), (Vec{-1.0, 0.0, 0.0}));
}

// The plane's normal turns with its angular velocity: R(t) n0, Rodrigues about w / |w|.
TEST(NodeRule, RotatedPlaneNormalAtLaterTime) {
  const Vec c0 = {0.5, 0.5, 0.5};
  const double w = 0.5, t = std::numbers::pi / 2 / w;  // a quarter turn about +z
  mpm::Collider pl = plane(c0, {0, 1, 0});
  pl.angular_velocity = {0, 0, w};
  // At t: n = (-1, 0, 0), the solid is x >= 0.5. Node (10, 10, 8): x - c = (0.125, 0.125, 0),
  // outside at t = 0 ((x - c).n0 > 0), inside at t. v_c = w x r = (-0.0625, 0.0625, 0); the
  // node at rest: v_rel = -v_c, vn = -0.0625: v = v_c + (v_rel - vn n) = (-0.0625, 0, 0).
  NodeCase c;
  c.p.effects.colliders = {pl};
  c.set(10, 10, 8, {0, 0, 0});
  c.set(6, 10, 8, {0.5, 0, 0});  // x = 0.375: outside at t
  c.update(t);
  expect_vec_near(c.get(10, 10, 8), {-0.0625, 0.0, 0.0}, 1e-12, "quarter turn");
  EXPECT_EQ(c.get(6, 10, 8), (Vec{0.5, 0, 0}));

  NodeCase c_start;  // the same node at t = 0 is outside
  c_start.p.effects.colliders = {pl};
  c_start.set(10, 10, 8, {0.5, 0.25, 0});
  c_start.update(0.0);
  EXPECT_EQ(c_start.get(10, 10, 8), (Vec{0.5, 0.25, 0}));

  // An arbitrary axis and angle against Rodrigues written out here: a node just inside the
  // turned plane, moving into it, loses its normal component relative to v_c.
  const Vec axis = unit({1.0, -2.0, 0.5});
  const double speed = 0.7, t2 = 1.3, ang = speed * t2;
  mpm::Collider p2 = plane(c0, unit({0.3, 1.0, -0.2}));
  p2.angular_velocity = {axis[0] * speed, axis[1] * speed, axis[2] * speed};
  const Vec n0 = p2.normal;
  const Vec kxn = cross(axis, n0);
  const double kn = dot(axis, n0);
  Vec n;
  for (int a = 0; a < 3; ++a)
    n[a] = n0[a] * std::cos(ang) + kxn[a] * std::sin(ang) + axis[a] * kn * (1 - std::cos(ang));
  NodeCase c2;
  c2.p.effects.colliders = {p2};
  for (int i = 0; i < 16; ++i)  // every node: inside by the turned normal or untouched
    for (int j = 0; j < 16; ++j)
      for (int k = 0; k < 16; ++k) c2.set(i, j, k, {0.1, -0.2, 0.3});
  c2.update(t2);
  int inside = 0;
  for (int i = 0; i < 16; ++i)
    for (int j = 0; j < 16; ++j)
      for (int k = 0; k < 16; ++k) {
        const Vec x = {i * kDx, j * kDx, k * kDx}, r = {x[0] - c0[0], x[1] - c0[1], x[2] - c0[2]};
        const double s = dot(r, n);
        if (std::abs(s) < 1e-9) continue;  // on the plane to rounding: either way
        const Vec v = {0.1, -0.2, 0.3};
        Vec want = v;
        if (s < 0) {
          const Vec vc = cross(p2.angular_velocity, r);
          const Vec rel = {v[0] - vc[0], v[1] - vc[1], v[2] - vc[2]};
          const double vn = dot(rel, n);
          if (vn < 0) {
            ++inside;
            for (int a = 0; a < 3; ++a) want[a] = v[a] - vn * n[a];
          }
        }
        expect_vec_near(c2.get(i, j, k), want, 1e-12, "arbitrary rotation");
      }
  EXPECT_GT(inside, 100);
}

// exp(-damping dt) once per step, after gravity.
TEST(NodeRule, DampingScalesByExpMinusDampingDt) {
  NodeCase c;
  c.p.effects.damping = 3.0;
  c.p.effects.gravity = true;
  c.p.gravity = {0, -10, 0};
  c.set(3, 3, 3, {1.0, 2.0, -4.0});
  c.update();
  const double f = std::exp(-3.0 * 1e-3);
  expect_vec_near(c.get(3, 3, 3), {1.0 * f, (2.0 - 1e-2) * f, -4.0 * f}, 1e-15, "damped");
}

// ---------------------------------------------------------------------------------------
// The compiled path against the lazy one.

// A grid with random momenta and masses (some empty, some subnormal) over a domain whose
// face bands cut through it, and a scene with every effect.
template <class T>
mpm::DenseGrid<T> random_grid(std::uint64_t seed) {
  mpm::DenseGrid<T> g;
  g.allocate({-2, -2, -2}, {38, 37, 43});  // not multiples of the 4 x 4 x 8 tile
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (std::size_t id = 0; id < g.nodes(); ++id) {
    T* n = g.node(id);
    const double r = u(rng);
    for (int a = 0; a < 3; ++a) n[a] = T(u(rng));
    n[3] = r < -0.8 ? T(0) : r < -0.75 ? T(1e-40) : T(0.5 + 0.5 * r);
  }
  return g;
}

mpm::SimParams every_effect(mpm::Boundary b) {
  mpm::SimParams p;
  p.dx = 1.0 / 16.0;
  p.dt = 1e-3;
  p.gravity = {0.3, -9.8, 0.5};
  p.effects.gravity = true;
  p.effects.boundary = b;
  p.effects.damping = 1.5;
  p.domain.origin = {0, 0, 0};
  p.domain.size = {2.0, 2.0, 2.375};  // the colliders sit near the lower faces
  mpm::Collider pl = plane({0.4, 0.3, 0.5}, {0.2, 1.0, -0.1}, mpm::Surface::slip, 0.3);
  pl.angular_velocity = {0.2, 0.1, 0.4};
  mpm::Collider sp = sphere({0.55, 0.6, 0.7}, 0.23, mpm::Surface::slip, 0.5);
  sp.velocity = {0.3, -0.2, 0.1};
  sp.angular_velocity = {1.0, -2.0, 3.0};
  mpm::Collider bx = box({0.3, 0.7, 0.4}, {0.2, 0.1, 0.15}, mpm::Surface::sticky);
  bx.velocity = {-0.1, 0.0, 0.2};
  bx.angular_velocity = {0.5, 0.5, -1.0};
  mpm::Collider bx2 = box({0.7, 0.35, 0.9}, {0.12, 0.2, 0.1}, mpm::Surface::slip, 0.0);
  bx2.angular_velocity = {0.0, 2.0, 0.0};
  mpm::Collider sp2 = sphere({0.45, 0.62, 0.65}, 0.1, mpm::Surface::sticky);  // overlaps the first
  p.effects.colliders = {pl, sp, bx, bx2, sp2};
  return p;
}

template <class T>
void expect_lazy_equals_compiled(mpm::Boundary b) {
  const mpm::SimParams p = every_effect(b);
  mpm::SimParams lazy = p;
  lazy.effects.lazy = true;
  for (double t : {0.0, 0.37}) {
    mpm::DenseGrid<T> a = random_grid<T>(11), l = a;
    mpm::GridPathCounts counts;
    mpm::update_grid(a, p, t, &counts);
    mpm::update_grid(l, lazy, t);
    EXPECT_EQ(std::memcmp(a.data(), l.data(), a.bytes()), 0) << "boundary " << mpm::to_string(b) << ", t " << t;
    EXPECT_GT(counts.edge, 0u);
    EXPECT_GT(counts.plain, 0u);  // the scene leaves some tiles plain: the tiles are tested

    // Not vacuous: the colliders change the grid.
    mpm::SimParams none = p;
    none.effects.colliders.clear();
    mpm::DenseGrid<T> n = random_grid<T>(11);
    mpm::update_grid(n, none, t);
    std::size_t differ = 0;
    for (std::size_t i = 0; i < 4 * n.nodes(); ++i) differ += n.data()[i] != a.data()[i];
    EXPECT_GT(differ, 500u);
  }
}

TEST(CompiledVsLazy, IdenticalGridsWithEveryEffect) {
  for (mpm::Boundary b : {mpm::Boundary::slip, mpm::Boundary::sticky, mpm::Boundary::none}) {
    expect_lazy_equals_compiled<double>(b);
    expect_lazy_equals_compiled<float>(b);
  }
}

// Each effect alone, so that every instantiation the lazy path stands for is compared.
TEST(CompiledVsLazy, IdenticalGridsForEachEffectAlone) {
  const mpm::SimParams all = every_effect(mpm::Boundary::slip);
  for (int mask = 0; mask < 16; ++mask) {
    mpm::SimParams p = all;
    if (!(mask & 1)) p.effects.gravity = false;
    if (!(mask & 2)) p.effects.damping = 0.0;
    if (!(mask & 4)) p.effects.colliders.clear();
    if (!(mask & 8)) p.effects.boundary = mpm::Boundary::none;
    mpm::SimParams lazy = p;
    lazy.effects.lazy = true;
    mpm::DenseGrid<float> a = random_grid<float>(12), l = a;
    mpm::update_grid(a, p, 0.2);
    mpm::update_grid(l, lazy, 0.2);
    EXPECT_EQ(std::memcmp(a.data(), l.data(), a.bytes()), 0) << "effects mask " << mask;
  }
}

// ---------------------------------------------------------------------------------------
// The tiles' paths.

// Tiles of 4 x 4 x 8 nodes from the grid's first node: whether tile (a, b, c) has a node
// within kBoundaryCells of a face of `dom`.
bool tile_near_face(const mpm::DenseGrid<double>& g, const mpm::NodeRange& dom, int ti, int tj, int tk) {
  const int t[3] = {ti, tj, tk};
  for (int a = 0; a < 3; ++a) {
    const int first = g.lo()[a] + t[a] * mpm::kBlock[a];
    const int last = std::min(first + mpm::kBlock[a], g.lo()[a] + g.n()[a]) - 1;
    for (int idx = first; idx <= last; ++idx)
      if (idx - dom.lo[a] < mpm::kBoundaryCells || dom.hi[a] - idx < mpm::kBoundaryCells) return true;
  }
  return false;
}

TEST(TilePaths, CountsOfPlainAndEdgeTiles) {
  mpm::SimParams p;
  p.dx = 1.0 / 32.0;
  p.dt = 1e-3;
  p.domain.size = {1.0, 0.75, 1.5};
  p.effects.gravity = true;
  mpm::DenseGrid<double> g;
  g.allocate(p.domain, p.dx);
  const int nt[3] = {(g.n()[0] + 3) / 4, (g.n()[1] + 3) / 4, (g.n()[2] + 7) / 8};
  const std::uint64_t tiles = std::uint64_t(nt[0]) * nt[1] * nt[2];
  auto fill = [&](double m) {
    for (std::size_t id = 0; id < g.nodes(); ++id) g.node(id)[3] = m;
  };
  mpm::GridPathCounts c;

  // No boundary, no collider: every tile with mass is plain.
  fill(1.0);
  mpm::update_grid(g, p, 0.0, &c);
  EXPECT_EQ(c.plain, tiles);
  EXPECT_EQ(c.edge, 0u);
  p.effects.damping = 2.0;  // damping runs on the plain path too
  fill(1.0);
  mpm::update_grid(g, p, 0.0, &c);
  EXPECT_EQ(c.plain, tiles);
  EXPECT_EQ(c.edge, 0u);

  // Tiles without mass are not counted.
  fill(0.0);
  g.node(g.id(10, 10, 10))[3] = 1.0;
  mpm::update_grid(g, p, 0.0, &c);
  EXPECT_EQ(c.plain, 1u);
  EXPECT_EQ(c.edge, 0u);

  // With a boundary: the edge tiles are exactly those that reach into a face band.
  const mpm::NodeRange dom = mpm::domain_nodes(p.domain, p.dx);
  std::uint64_t near = 0;
  for (int a = 0; a < nt[0]; ++a)
    for (int b = 0; b < nt[1]; ++b)
      for (int cc = 0; cc < nt[2]; ++cc) near += tile_near_face(g, dom, a, b, cc);
  ASSERT_GT(near, 0u);
  ASSERT_LT(near, tiles);
  for (mpm::Boundary b : {mpm::Boundary::slip, mpm::Boundary::sticky}) {
    p.effects.boundary = b;
    fill(1.0);
    mpm::update_grid(g, p, 0.0, &c);
    EXPECT_EQ(c.edge, near) << mpm::to_string(b);
    EXPECT_EQ(c.plain, tiles - near) << mpm::to_string(b);
  }

  // A sphere and no boundary: the edge tiles hold at least every tile with a node inside
  // it (the test is conservative) and no tile whose nodes are all farther than r + dx.
  p.effects.boundary = mpm::Boundary::none;
  const Vec centre = {0.5, 0.375, 0.75};
  const double r = 0.15;
  p.effects.colliders = {sphere(centre, r)};
  std::uint64_t touched = 0, close = 0;
  for (int a = 0; a < nt[0]; ++a)
    for (int b = 0; b < nt[1]; ++b)
      for (int cc = 0; cc < nt[2]; ++cc) {
        const int t[3] = {a, b, cc};
        double lo[3], hi[3];
        for (int d = 0; d < 3; ++d) {
          lo[d] = (g.lo()[d] + t[d] * mpm::kBlock[d]) * p.dx;
          hi[d] = (std::min(g.lo()[d] + (t[d] + 1) * mpm::kBlock[d], g.lo()[d] + g.n()[d]) - 1) * p.dx;
        }
        bool in = false;
        for (double x = lo[0]; x <= hi[0] + 1e-12; x += p.dx)
          for (double y = lo[1]; y <= hi[1] + 1e-12; y += p.dx)
            for (double z = lo[2]; z <= hi[2] + 1e-12; z += p.dx) {
              const Vec dd = {x - centre[0], y - centre[1], z - centre[2]};
              in = in || dot(dd, dd) <= r * r;
            }
        double d2 = 0.0;
        for (int d = 0; d < 3; ++d) {
          const double e = std::max({lo[d] - centre[d], 0.0, centre[d] - hi[d]});
          d2 += e * e;
        }
        touched += in;
        close += d2 <= (r + p.dx) * (r + p.dx);
      }
  fill(1.0);
  mpm::update_grid(g, p, 0.0, &c);
  EXPECT_GE(c.edge, touched);
  EXPECT_LE(c.edge, close);
  EXPECT_GT(touched, 8u);
  EXPECT_EQ(c.plain + c.edge, tiles);
}

// ---------------------------------------------------------------------------------------
// Through every variant.

class Effects : public testing::TestWithParam<std::string> {};

mpm::Particles<double> run_variant(const mpm::VariantInfo& v, const mpm::SimParams& p, const mpm::Particles<double>& ps,
                                   int steps, mpm::GridPathCounts* paths = nullptr) {
  auto t = mpm::make_variant(v);
  t->set_up(p, ps);
  for (int s = 0; s < steps; ++s) t->step();
  if (paths) *paths = t->grid_paths();
  mpm::Particles<double> out;
  t->read_particles(out);
  return out;
}

Vec mean_velocity(const mpm::Particles<double>& ps) {
  Vec m = {0, 0, 0};
  for (std::size_t i = 0; i < ps.size(); ++i)
    for (int a = 0; a < 3; ++a) m[a] += ps.v(a)[i] / double(ps.size());
  return m;
}

// A block held by friction on a tilted plane (10 degrees, mu = 0.3 > tan 10 = 0.18) under
// gravity stays at rest. The plane's surface is above every node that carries the block's
// mass, so every such node is in contact: slip removes the inward part of dt g and
// friction the tangential rest, and nothing moves. (A body merely touching the plane at its
// bottom would sag under its own weight, elastically, by far more than 1e-6 dx in 50 steps;
// that is physics, not the collider.) The same block slides downhill with mu = 0.1 and falls
// without the plane: the test can fail.
TEST_P(Effects, BlockHeldByAFrictionalPlaneStaysAtRest) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = mpm_test::small_params();
  p.effects.gravity = true;
  p.gravity = {0.0, -9.8, 0.0};
  const double th = 10.0 * std::numbers::pi / 180.0;
  const Vec n = {std::sin(th), std::cos(th), 0.0};
  // Particles in cells 4..7 (x, z) and 4..5 (y): their nodes reach y = 7 dx = 0.4375 and
  // x = 9 dx; the plane through (0.5, 0.6, 0.5) is above all of them.
  mpm::LatticeSpec spec = mpm_test::small_lattice(mpm::Arrangement::shuffled, 4);
  spec.cell_hi[1] = 6;
  const mpm::Particles<double> ps = mpm::make_lattice(spec, p.dx);
  auto with_mu = [&](double mu) {
    mpm::SimParams q = p;
    q.effects.colliders = {plane({0.5, 0.6, 0.5}, n, mpm::Surface::slip, mu)};
    return q;
  };
  const mpm::Particles<double> held = run_variant(*t_info, with_mu(0.3), ps, 50);
  double dx_max = 0.0, v_max = 0.0;
  for (std::size_t i = 0; i < ps.size(); ++i)
    for (int a = 0; a < 3; ++a) {
      dx_max = std::max(dx_max, std::abs(held.x(a)[i] - ps.x(a)[i]));
      v_max = std::max(v_max, std::abs(held.v(a)[i]));
    }
  EXPECT_LT(dx_max, 1e-6 * p.dx);
  EXPECT_LT(v_max, 1e-9);

  // The controls: downhill is g's tangential part, -(g - (g.n) n) / |..| ~ (+cos, -sin, 0).
  const Vec down = unit({n[0] * n[1], n[1] * n[1] - 1.0, 0.0});
  const Vec slide = mean_velocity(run_variant(*t_info, with_mu(0.1), ps, 50));
  // dv per step on contact nodes: dt g (sin - mu cos) = 7.4e-4; after 50 steps ~ 0.037.
  EXPECT_GT(dot(slide, down), 0.02) << "mu = 0.1 < tan 10 degrees: the block slides";
  const Vec fall = mean_velocity(run_variant(*t_info, p, ps, 50));
  EXPECT_LT(fall[1], -0.3) << "no plane: the block falls";
}

// A spinning sphere under a body pressed onto it by gravity drags the body along w x n
// through friction: the body's mean velocity along w x n grows, with that sign; without
// the spin it stays ~0 by symmetry.
TEST_P(Effects, SpinningSphereDragsABodyAlong) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = mpm_test::small_params();
  p.effects.gravity = true;
  p.gravity = {0.0, -9.8, 0.0};
  // The body: cells 6..9 in x and z, 6..7 in y (y from 0.375); its lowest nodes with mass
  // are at y = 5 dx = 0.3125. The sphere's top is at 0.25 + 0.09 = 0.34.
  // The compact kernel reaches half a cell less far down (its lowest nodes, on grid B, are at
  // 5.5 dx = 0.344, above the sphere): its body starts a cell lower, from y = 0.3125.
  mpm::LatticeSpec spec = mpm_test::small_lattice(mpm::Arrangement::lattice);
  const int lowest = t_info->order == mpm::kCompactOrder ? 5 : 6;
  spec.cell_lo = {6, lowest, 6};
  spec.cell_hi = {10, lowest + 2, 10};
  const mpm::Particles<double> ps = mpm::make_lattice(spec, p.dx);
  const Vec w = {0.0, 0.0, 20.0}, top = {0.0, 1.0, 0.0};
  const Vec drag = unit(cross(w, top));  // (-1, 0, 0)
  auto scene = [&](const Vec& spin) {
    mpm::SimParams q = p;
    mpm::Collider s = sphere({0.5, 0.25, 0.5}, 0.09, mpm::Surface::slip, 0.5);
    s.angular_velocity = spin;
    q.effects.colliders = {s};
    return q;
  };
  const double early = dot(mean_velocity(run_variant(*t_info, scene(w), ps, 5)), drag);
  const double late = dot(mean_velocity(run_variant(*t_info, scene(w), ps, 20)), drag);
  const double still = dot(mean_velocity(run_variant(*t_info, scene({0, 0, 0}), ps, 20)), drag);
  EXPECT_GT(early, 0.0);
  EXPECT_GT(late, 2.0 * early) << "early " << early;
  EXPECT_LT(std::abs(still), 1e-3 * late) << "no spin: no drag";
}

// Damping, a moving sphere, a rotating box, a plane and the slip boundary, all acting on a
// body with a random state: every variant agrees with the reference of its scheme.
TEST_P(Effects, EveryEffectMatchesTheReference) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = mpm_test::small_params();
  p.effects.gravity = true;
  p.gravity = {0.0, -9.8, 0.0};
  p.effects.boundary = mpm::Boundary::slip;
  p.effects.damping = 2.0;
  p.domain.origin = {0.125, 0.125, 0.125};  // nodes 2 .. 10: the bands reach the body
  p.domain.size = {0.5, 0.5, 0.5};
  mpm::Collider pl = plane({0.3, 0.29, 0.3}, {0.2, 1.0, 0.1}, mpm::Surface::slip, 0.2);
  mpm::Collider sp = sphere({0.31, 0.42, 0.45}, 0.071, mpm::Surface::slip, 0.4);
  sp.velocity = {0.5, -0.2, 0.1};
  mpm::Collider bx = box({0.44, 0.46, 0.33}, {0.052, 0.041, 0.063}, mpm::Surface::sticky);
  bx.velocity = {0.1, 0.0, -0.05};
  bx.angular_velocity = {1.0, 2.0, 3.0};
  p.effects.colliders = {pl, sp, bx};
  mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::shuffled, 6), p.dx);
  mpm::randomize_state(ps, 7, 0.5, 2.0, 0.05);

  mpm::GridPathCounts paths;
  const mpm::Particles<double> mine = run_variant(*t_info, p, ps, 5, &paths);
  const mpm::Particles<double> ref = run_variant(mpm::reference_for(*t_info), p, ps, 5);
  const mpm::Deviation d = mpm::compare_particles(mine, ref);
  EXPECT_LE(d.max(), mpm::tolerance_for(*t_info)) << "x " << d.x << ", v " << d.v << ", C " << d.C << ", F " << d.F;
  EXPECT_GT(paths.edge, 0u);

  // Not vacuous: the same run without the colliders and damping ends elsewhere.
  mpm::SimParams bare = p;
  bare.effects.colliders.clear();
  bare.effects.damping = 0.0;
  EXPECT_GT(mpm::compare_particles(run_variant(mpm::reference_for(*t_info), bare, ps, 5), ref).max(), 1e-3);
}

// The lazy grid update in every variant's own build (its instruction set, its contraction
// of a * b + c into FMAs) gives the compiled path's particles bit for bit.
TEST_P(Effects, LazyWayGivesTheSameParticles) {
  MPM_MAKE_OR_SKIP(t, GetParam());
  mpm::SimParams p = mpm_test::small_params();
  p.effects.gravity = true;
  p.gravity = {0.3, -9.8, 0.2};
  p.effects.boundary = mpm::Boundary::slip;
  p.effects.damping = 2.0;
  p.domain.origin = {0.125, 0.125, 0.125};
  p.domain.size = {0.5, 0.5, 0.5};
  mpm::Collider sp = sphere({0.31, 0.42, 0.45}, 0.071, mpm::Surface::slip, 0.4);
  sp.velocity = {0.5, -0.2, 0.1};
  sp.angular_velocity = {-3.0, 1.0, 2.0};
  mpm::Collider bx = box({0.44, 0.46, 0.33}, {0.052, 0.041, 0.063}, mpm::Surface::slip, 0.3);
  bx.angular_velocity = {1.0, 2.0, 3.0};
  p.effects.colliders = {plane({0.3, 0.29, 0.3}, {0.2, 1.0, 0.1}, mpm::Surface::slip, 0.2), sp, bx,
                         sphere({0.45, 0.3, 0.4}, 0.05, mpm::Surface::sticky)};
  mpm::Particles<double> ps = mpm::make_lattice(mpm_test::small_lattice(mpm::Arrangement::shuffled, 6), p.dx);
  mpm::randomize_state(ps, 8, 0.5, 2.0, 0.05);
  mpm::SimParams lazy = p;
  lazy.effects.lazy = true;
  const mpm::Particles<double> a = run_variant(*t_info, p, ps, 5), b = run_variant(*t_info, lazy, ps, 5);
  EXPECT_EQ(mpm::compare_particles(a, b).max(), 0.0);
}

INSTANTIATE_TEST_SUITE_P(AllVariants, Effects, testing::ValuesIn(mpm_test::all_variant_names()), mpm_test::param_name);

}  // namespace
