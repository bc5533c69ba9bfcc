// The grid update (docs/design.md §2, 9): for a node with m_i > 0,
//   v_i = (mv)_i / m_i + dt g,   then damping v_i *= exp(-damping dt),
//   then each collider in scene order (colliders.hpp), then the domain boundary;
// nodes with m_i = 0 get v_i = 0. "m_i > 0" is read in the node's number type as "m_i is
// at least the smallest normal number" (min_normal, math.hpp): see normalize_node. In both schemes the node's momentum channel already holds
// the impulse of the forces: MLS folds dt f_i into Q_p, APIC + gradN scatters dt f_i
// into it (dense_transfer.hpp), so (mv)_i here is (mv)_i + dt f_i of docs/design.md §2.
//
// Effects are compile-time: Effects<false, Boundary::none> compiles to the bare
// normalization, with no gravity add, no damping, no boundary test and no collider.
// On top of that the grid is walked in tiles of kBlock = 4 x 4 x 8 nodes (the blocked
// variants' block) and each tile picks its path (supplement 3.2's per-block kernel choice): a
// tile that touches no domain face band and no collider runs the plain path (normalize,
// gravity, damping); only `edge` tiles run the colliders and the boundary, node by node.
//
// The lazy way (EffectSet::lazy) is one kernel with no tiles that tests every effect's
// runtime flag at every node: what compiling effects out saves is measured against it.
// Both ways do the same operations in the same order on every node, so their grids are
// bit-identical (tests/test_effects.cpp), in every variant's build: this header (and
// colliders.hpp) is compiled without FMA contraction. With contraction on (gcc's default
// where the ISA has FMA) the compiler fuses a * b + c by context, differently in the two
// paths and even despite rounded()'s barrier once the SLP vectorizer has packed the three
// components (seen with gcc 12: dt g fused into the normalization's add in one path only).
// Off, every operation rounds on its own in every build, so the f64 variants' grid update
// is also the reference's to the bit. update_grid is kept out of line so that no caller
// compiled with contraction inlines (and contracts) it. The cost is nil: the grid update is
// memory-bound (update_grid's timing notes).
#pragma once

#include <cmath>
#include <stdexcept>
#include <utility>

#include "mpm/grid.hpp"
#include "mpm/layouts/blocked.hpp"
#include "mpm/math.hpp"
#include "mpm/physics/colliders.hpp"
#include "mpm/target.hpp"
#include "mpm/types.hpp"

#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")

namespace mpm {
MPM_TARGET_BEGIN

template <bool Gravity, Boundary B, bool Damping = false, bool Colliders = false>
struct Effects {
  static constexpr bool gravity = Gravity;
  static constexpr Boundary boundary = B;
  static constexpr bool damping = Damping;
  static constexpr bool colliders = Colliders;
  // Whether some tile can need the edge path at all.
  static constexpr bool edges = B != Boundary::none || Colliders;
};

// Calls f.template operator()<Effects<...>>() for the runtime effect set: the one place
// where a runtime choice turns into a compile-time one (gravity, boundary, damping > 0,
// any collider: 24 instantiations).
template <class Fn>
void with_effects(const EffectSet& e, Fn&& f) {
  auto pick_boundary = [&]<bool G, bool D, bool C>() {
    switch (e.boundary) {
      case Boundary::none: f.template operator()<Effects<G, Boundary::none, D, C>>(); break;
      case Boundary::slip: f.template operator()<Effects<G, Boundary::slip, D, C>>(); break;
      case Boundary::sticky: f.template operator()<Effects<G, Boundary::sticky, D, C>>(); break;
    }
  };
  auto pick_colliders = [&]<bool G, bool D>() {
    if (!e.colliders.empty())
      pick_boundary.template operator()<G, D, true>();
    else
      pick_boundary.template operator()<G, D, false>();
  };
  auto pick_damping = [&]<bool G>() {
    if (e.damping > 0.0)
      pick_colliders.template operator()<G, true>();
    else
      pick_colliders.template operator()<G, false>();
  };
  if (e.gravity)
    pick_damping.template operator()<true>();
  else
    pick_damping.template operator()<false>();
}

// The boundary condition on one node velocity. `lo_face[a]` / `hi_face[a]` say whether the
// node lies within kBoundaryCells of the lower / upper face of axis a.
template <Boundary B, class T>
inline void apply_boundary(T v[3], const bool lo_face[3], const bool hi_face[3]) {
  if constexpr (B == Boundary::sticky) {
    if (lo_face[0] || lo_face[1] || lo_face[2] || hi_face[0] || hi_face[1] || hi_face[2])
      v[0] = v[1] = v[2] = T(0);
  } else if constexpr (B == Boundary::slip) {
    for (int a = 0; a < 3; ++a) {
      if (lo_face[a] && v[a] < T(0)) v[a] = T(0);
      if (hi_face[a] && v[a] > T(0)) v[a] = T(0);
    }
  }
}

// Normalizes one node in place: (mv, m) -> (v, m), with gravity and damping (factor
// `damp` = exp(-damping dt)) where Fx has them. Returns whether the node has mass.
//
// A node whose mass is below the smallest normal number of T counts as empty. Without this
// a particle a few ulps off a cell centre on all three axes (fx = 0.5 + e, e ~ 1e-7 in
// float, so the far weight per axis is e^2 / 2 ~ 1e-14) gives its corner node N_i ~ 1e-39
// and m_i = N_i m_p ~ 1e-44, a subnormal whose reciprocal overflows: 1 / m = inf, and
// G2P's N_i v_i then makes x = inf (issue 8). Any m >= min_normal has a finite reciprocal
// (1 / FLT_MIN = 8.5e37). Dropping such a node changes no particle by more than
// N_i |v_i| <= (m_i / m_p) |v_i| < FLT_MIN / m_p |v_i|, some 30 orders of magnitude below
// float rounding for any particle mass above 1e-30: docs/design.md §2's physics to the last bit that
// float can hold. In double the floor is DBL_MIN (2.2e-308), which no realistic scene nears.
template <class Fx, class T>
inline bool normalize_node(T* node, T dt, const T g[3], T damp = T(1)) {
  const T m = node[3];
  if (m >= min_normal(m)) {
    const T inv_m = T(1) / m;
    for (int a = 0; a < 3; ++a) {
      node[a] = node[a] * inv_m;
      if constexpr (Fx::gravity) node[a] = node[a] + dt * g[a];
      if constexpr (Fx::damping) node[a] = node[a] * damp;
    }
    return true;
  }
  node[0] = node[1] = node[2] = T(0);
  return false;
}

// exp(-damping dt), once per step in double, converted to T.
template <class T>
inline T damping_factor(const SimParams& p) {
  return T(std::exp(-p.effects.damping * p.dt));
}

// World position of node (i, j, k) in T: x_i = i dx.
template <class T>
inline void node_position(int i, int j, int k, T dx, T x[3]) {
  x[0] = T(i) * dx;
  x[1] = T(j) * dx;
  x[2] = T(k) * dx;
}

// domain_nodes (types.hpp) restated in this target's namespace: types.hpp's inline copy is
// one weak symbol shared by every target, and where the compiler keeps it out of line here
// (it did, in the edge path's set-up) an AVX2 copy could be the one the linker keeps for
// baseline callers (target.hpp).
inline NodeRange domain_node_range(const Domain& d, double dx) {
  NodeRange r;
  for (int a = 0; a < 3; ++a) {
    r.lo[a] = static_cast<int>(std::floor(d.origin[a] / dx));
    r.hi[a] = static_cast<int>(std::ceil((d.origin[a] + d.size[a]) / dx));
  }
  return r;
}

// Whether node index `idx` lies within kBoundaryCells of the lower / upper domain face.
inline bool near_lo_face(int idx, const NodeRange& dom, int a) { return idx - dom.lo[a] < kBoundaryCells; }
inline bool near_hi_face(int idx, const NodeRange& dom, int a) { return dom.hi[a] - idx < kBoundaryCells; }

// A tile: the node box [lo, hi) (clipped to the grid).
struct Tile {
  int lo[3], hi[3];
};

// Runs f(node, i, j, k) on every node of a tile that has mass (after normalize_node).
template <class T, class F>
inline void for_massive_nodes(DenseGrid<T>& grid, const Tile& tl, F&& f) {
  for (int i = tl.lo[0]; i < tl.hi[0]; ++i)
    for (int j = tl.lo[1]; j < tl.hi[1]; ++j) {
      T* node = grid.node(grid.id(i, j, tl.lo[2]));
      for (int k = tl.lo[2]; k < tl.hi[2]; ++k, node += 4)
        if (node[3] >= min_normal(node[3])) f(node, i, j, k);
    }
}

// The edge path's per-step state: the colliders' poses at t and what the tile tests need.
template <class T>
struct EdgeState {
  ColliderSet<T> colliders;
  RigidBodies* bodies = nullptr;  // the free bodies, whose impulses the colliders sum
  NodeRange dom;
  double dx = 0.0;
  double margin = 0.0;  // world-space widening of a tile's box in the collider tests
  T dx_t = T(0);
};

template <class Fx, class T>
EdgeState<T> edge_state(const DenseGrid<T>& grid, const SimParams& p, double t, RigidBodies* bodies) {
  EdgeState<T> e;
  e.dom = domain_node_range(p.domain, p.dx);
  e.dx = p.dx;
  e.dx_t = T(p.dx);
  if constexpr (Fx::colliders) {
    e.colliders = poses_at<T>(p.effects.colliders, t, bodies);
    e.bodies = bodies;
    // The nodes' tests run in T on positions i dx and poses rounded to T: widen each tile
    // by far more than that rounding (1e-5 of the largest coordinate in play, float's
    // epsilon is 6e-8) and by 1e-3 dx, so that the test stays conservative.
    double scale = 0.0;
    for (int a = 0; a < 3; ++a) {
      scale = std::fmax(scale, std::fabs(grid.lo()[a] * p.dx));
      scale = std::fmax(scale, std::fabs((grid.lo()[a] + grid.n()[a]) * p.dx));
    }
    for (const ColliderBound& b : e.colliders.bound)
      for (int a = 0; a < 3; ++a) scale = std::fmax(scale, std::fabs(b.c[a]) + b.r + b.e[a]);
    e.margin = 1e-3 * p.dx + 1e-5 * scale;
  }
  return e;
}

// One collider on the nodes with mass of a tile: the shape and surface are chosen here,
// once per tile and collider, so the node loop holds one shape's code. A free body's
// collider also sums the reaction of every node it changes (add_reaction, rigid.hpp).
template <class T>
inline void collide_tile(DenseGrid<T>& grid, const Tile& tl, const ColliderSet<T>& set,
                         const typename ColliderSet<T>::Ref& ref, T dx, double dx_d, RigidBodies* bodies) {
  auto run = [&](auto&& rule) {
    if (ref.body >= 0) {
      RigidBodyState& b = bodies->body[std::size_t(ref.body)];
      for_massive_nodes(grid, tl, [&](T* node, int i, int j, int k) {
        T x[3];
        node_position(i, j, k, dx, x);
        const T v0[3] = {node[0], node[1], node[2]};
        rule(x, node);
        const double xd[3] = {i * dx_d, j * dx_d, k * dx_d};
        add_reaction(b, node[3], xd, v0, node);
      });
      return;
    }
    for_massive_nodes(grid, tl, [&](T* node, int i, int j, int k) {
      T x[3];
      node_position(i, j, k, dx, x);
      rule(x, node);
    });
  };
  const bool sticky = ref.surface == Surface::sticky;
  switch (ref.shape) {
    case Shape::plane: {
      const PlanePose<T>& c = set.planes[ref.index];
      if (sticky) run([&](const T* x, T* v) { apply_plane<Surface::sticky>(c, x, v); });
      else run([&](const T* x, T* v) { apply_plane<Surface::slip>(c, x, v); });
      break;
    }
    case Shape::sphere: {
      const SpherePose<T>& c = set.spheres[ref.index];
      if (sticky) run([&](const T* x, T* v) { apply_sphere<Surface::sticky>(c, x, v); });
      else run([&](const T* x, T* v) { apply_sphere<Surface::slip>(c, x, v); });
      break;
    }
    case Shape::box: {
      const BoxPose<T>& c = set.boxes[ref.index];
      if (sticky) run([&](const T* x, T* v) { apply_box<Surface::sticky>(c, x, v); });
      else run([&](const T* x, T* v) { apply_box<Surface::slip>(c, x, v); });
      break;
    }
    case Shape::arc: {
      const ArcPose<T>& c = set.arcs[ref.index];
      if (sticky) run([&](const T* x, T* v) { apply_arc<Surface::sticky>(c, x, v); });
      else run([&](const T* x, T* v) { apply_arc<Surface::slip>(c, x, v); });
      break;
    }
  }
}

// The edge part of a tile whose nodes are normalized: the colliders that may touch it (in
// scene order), then the boundary if the tile reaches into a face band. Returns whether the
// tile was an edge tile.
template <class Fx, class T>
bool edge_tile(DenseGrid<T>& grid, const Tile& tl, const EdgeState<T>& e) {
  bool edge = false;
  if constexpr (Fx::colliders) {
    double blo[3], bhi[3];
    for (int a = 0; a < 3; ++a) {
      blo[a] = tl.lo[a] * e.dx;
      bhi[a] = (tl.hi[a] - 1) * e.dx;
    }
    const auto& set = e.colliders;
    for (std::size_t c = 0; c < set.order.size(); ++c)
      if (may_touch(set.bound[c], blo, bhi, e.margin)) {
        collide_tile(grid, tl, set, set.order[c], e.dx_t, e.dx, e.bodies);
        edge = true;
      }
  }
  if constexpr (Fx::boundary != Boundary::none) {
    bool near = false;
    for (int a = 0; a < 3; ++a)
      near = near || near_lo_face(tl.lo[a], e.dom, a) || near_hi_face(tl.hi[a] - 1, e.dom, a);
    if (near) {
      edge = true;
      for (int i = tl.lo[0]; i < tl.hi[0]; ++i)
        for (int j = tl.lo[1]; j < tl.hi[1]; ++j) {
          T* node = grid.node(grid.id(i, j, tl.lo[2]));
          for (int k = tl.lo[2]; k < tl.hi[2]; ++k, node += 4) {
            const int idx[3] = {i, j, k};
            bool lo_face[3], hi_face[3];
            for (int a = 0; a < 3; ++a) {
              lo_face[a] = near_lo_face(idx[a], e.dom, a);
              hi_face[a] = near_hi_face(idx[a], e.dom, a);
            }
            apply_boundary<Fx::boundary>(node, lo_face, hi_face);
          }
        }
    }
  }
  return edge;
}

// Normalizes the nodes of one tile (ni x nj x nk nodes from `base`; si, sj: the grid's
// strides in values): returns whether any has mass. A full tile's 8-node runs have a
// constant trip count, which the compiler unrolls: with the rows stepped by pointer this
// walk is as fast as one flat loop over the grid (measured, see update_grid).
template <class Fx, class T>
inline bool normalize_tile(T* base, int ni, int nj, int nk, std::ptrdiff_t si, std::ptrdiff_t sj, T dt, const T g[3],
                           T damp) {
  bool mass = false;
  for (int a = 0; a < ni; ++a)
    for (int b = 0; b < nj; ++b) {
      T* node = base + a * si + b * sj;
      if (nk == kBlock[2]) {
        for (int k = 0; k < kBlock[2]; ++k) mass |= normalize_node<Fx>(node + 4 * k, dt, g, damp);
      } else {
        for (int k = 0; k < nk; ++k) mass |= normalize_node<Fx>(node + 4 * k, dt, g, damp);
      }
    }
  return mass;
}

// The compiled grid update: tiles of kBlock nodes from grid.lo(), each normalized (with
// gravity and damping), then, for a tile with mass that touches a face band or a collider,
// the edge part. Tiles without mass need no edge part: their nodes are all v = 0, which
// the colliders (they act on nodes with mass only) and the boundary keep.
template <class Fx, class T>
void grid_update_tiled(DenseGrid<T>& grid, const SimParams& p, double t, GridPathCounts* counts, RigidBodies* bodies) {
  const T dt = T(p.dt);
  const T g[3] = {T(p.gravity[0]), T(p.gravity[1]), T(p.gravity[2])};
  const T damp = Fx::damping ? damping_factor<T>(p) : T(1);
  [[maybe_unused]] EdgeState<T> edges;
  if constexpr (Fx::edges) edges = edge_state<Fx>(grid, p, t, bodies);
  const auto lo = grid.lo();
  const auto n = grid.n();
  const std::ptrdiff_t sj = 4 * std::ptrdiff_t(n[2]), si = sj * n[1];
  GridPathCounts paths{};
  for (int i0 = 0; i0 < n[0]; i0 += kBlock[0]) {
    const int ni = i0 + kBlock[0] < n[0] ? kBlock[0] : n[0] - i0;
    for (int j0 = 0; j0 < n[1]; j0 += kBlock[1]) {
      const int nj = j0 + kBlock[1] < n[1] ? kBlock[1] : n[1] - j0;
      for (int k0 = 0; k0 < n[2]; k0 += kBlock[2]) {
        const int nk = k0 + kBlock[2] < n[2] ? kBlock[2] : n[2] - k0;
        T* base = grid.data() + i0 * si + j0 * sj + 4 * std::ptrdiff_t(k0);
        if (!normalize_tile<Fx>(base, ni, nj, nk, si, sj, dt, g, damp)) continue;
        bool edge = false;
        if constexpr (Fx::edges) {
          const Tile tl{{lo[0] + i0, lo[1] + j0, lo[2] + k0}, {lo[0] + i0 + ni, lo[1] + j0 + nj, lo[2] + k0 + nk}};
          edge = edge_tile<Fx>(grid, tl, edges);
        }
        ++(edge ? paths.edge : paths.plain);
      }
    }
  }
  if (counts) *counts = paths;
}

// The lazy grid update: one kernel for every scene, testing each effect's runtime flag at
// every node, no tiles. The same operations in the same order as the compiled path.
template <class T>
void grid_update_lazy(DenseGrid<T>& grid, const SimParams& p, double t, RigidBodies* bodies) {
  const EffectSet& fx = p.effects;
  const T dt = T(p.dt);
  const T g[3] = {T(p.gravity[0]), T(p.gravity[1]), T(p.gravity[2])};
  const bool gravity = fx.gravity, damping = fx.damping > 0.0;
  const T damp = damping ? damping_factor<T>(p) : T(1);
  const ColliderSet<T> set = poses_at<T>(fx.colliders, t, bodies);
  const NodeRange dom = domain_node_range(p.domain, p.dx);
  const T dx = T(p.dx);
  const auto lo = grid.lo();
  const auto n = grid.n();
  for (int i = lo[0]; i < lo[0] + n[0]; ++i)
    for (int j = lo[1]; j < lo[1] + n[1]; ++j) {
      T* node = grid.node(grid.id(i, j, lo[2]));
      for (int k = lo[2]; k < lo[2] + n[2]; ++k, node += 4) {
        const T m = node[3];
        if (m >= min_normal(m)) {
          const T inv_m = T(1) / m;
          for (int a = 0; a < 3; ++a) {
            node[a] = node[a] * inv_m;
            if (gravity) node[a] = node[a] + dt * g[a];
            if (damping) node[a] = node[a] * damp;
          }
          if (!set.empty()) {
            T x[3];
            node_position(i, j, k, dx, x);
            for (const auto& ref : set.order) {
              const T v0[3] = {node[0], node[1], node[2]};
              apply_collider(set, ref, x, node);
              if (ref.body >= 0) {
                const double xd[3] = {i * p.dx, j * p.dx, k * p.dx};
                add_reaction(bodies->body[std::size_t(ref.body)], node[3], xd, v0, node);
              }
            }
          }
        } else {
          node[0] = node[1] = node[2] = T(0);
        }
        if (fx.boundary != Boundary::none) {
          const int idx[3] = {i, j, k};
          bool lo_face[3], hi_face[3];
          for (int a = 0; a < 3; ++a) {
            lo_face[a] = near_lo_face(idx[a], dom, a);
            hi_face[a] = near_hi_face(idx[a], dom, a);
          }
          if (fx.boundary == Boundary::slip)
            apply_boundary<Boundary::slip>(node, lo_face, hi_face);
          else
            apply_boundary<Boundary::sticky>(node, lo_face, hi_face);
        }
      }
    }
}

// The grid update of a step at time t (the colliders' poses), with the scene's effects
// compiled in (or, with EffectSet::lazy, tested at run time): the one entry point every
// variant's grid_update() calls. `counts` gets the tiles with mass on each path (all zero on
// the lazy path, which has no tiles). `bodies`: the variant's free rigid bodies (rigid.hpp),
// reset at t = 0, moved by this update's impulses and gravity at its end; a scene with a
// free body needs them (std::invalid_argument otherwise). `cpic`: the variant's transfers take
// the CPIC path (physics/cpic.hpp); a scene with a cpic collider needs it (std::invalid_argument).
//
// Timings (grid phase of bench --variant=avx2-mls --cells=40 --threads=1, the benchmark
// scene: gravity only; median of 9 repetitions, 5 interleaved runs per build, load ~2 on
// this 2-core machine): the flat loop before the tiles 0.688 ms (runs 0.68-0.76), tiled
// 0.555 ms (0.54-0.72), lazy 0.860 ms (0.81-1.31). scenes/sphere_through_sand.toml (sticky
// boundary, a moving sphere): compiled 0.15 ms, lazy 0.47 ms.
// Whether a collider of the scene takes CPIC's rule (physics/cpic.hpp).
inline bool scene_has_cpic(const SimParams& p) {
  for (const Collider& c : p.effects.colliders)
    if (c.cpic) return true;
  return false;
}

template <class T>
[[gnu::noinline]] void update_grid(DenseGrid<T>& grid, const SimParams& p, double t, GridPathCounts* counts = nullptr,
                                   RigidBodies* bodies = nullptr, bool cpic = false) {
  bool free_bodies = false;
  for (const Collider& c : p.effects.colliders) free_bodies = free_bodies || c.mass > 0.0;
  if (scene_has_cpic(p) && !cpic)
    throw std::invalid_argument("the scene has a [[collider]] with cpic = true, whose transfers this variant does not "
                                "implement (CPIC runs in ref-mls, ref-apic, ref-pic, the cubic references, scalar-mls, "
                                "scalar-apic, and the blocked variants but avx512-mls and avx2-mls-fused)");
  if (free_bodies && !bodies)
    throw std::invalid_argument("the scene has a free rigid body ([[collider]] with a mass), which this variant's grid "
                                "update does not couple");
  if (!free_bodies) bodies = nullptr;
  if (bodies) bodies->begin(p.effects.colliders, t);
  if (p.effects.lazy) {
    grid_update_lazy(grid, p, t, bodies);
    if (counts) *counts = GridPathCounts{};
  } else {
    with_effects(p.effects, [&]<class Fx>() { grid_update_tiled<Fx>(grid, p, t, counts, bodies); });
  }
  if (bodies) bodies->advance(p);
}

MPM_TARGET_END
}  // namespace mpm

#pragma GCC pop_options
