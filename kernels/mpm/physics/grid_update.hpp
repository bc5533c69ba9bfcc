// The grid update (DESIGN 2): for a node with m_i > 0,
//   v_i = (mv)_i / m_i + dt g,   then the boundary condition;
// nodes with m_i = 0 get v_i = 0. "m_i > 0" is read in the node's number type as "m_i is
// at least the smallest normal number" (min_normal, math.hpp): see normalize_node. In both schemes the node's momentum channel already holds
// the impulse of the forces: MLS folds dt f_i into Q_p, APIC + gradN scatters dt f_i
// into it (dense_transfer.hpp), so (mv)_i here is (mv)_i + dt f_i of DESIGN 2.
//
// Effects are compile-time: Effects<false, Boundary::none> compiles to the bare
// normalization, with no gravity add and no boundary test.
#pragma once

#include <utility>

#include "mpm/grid.hpp"
#include "mpm/math.hpp"
#include "mpm/target.hpp"
#include "mpm/types.hpp"

namespace mpm {
inline namespace MPM_TARGET_NS {

template <bool Gravity, Boundary B>
struct Effects {
  static constexpr bool gravity = Gravity;
  static constexpr Boundary boundary = B;
};

// Calls f.template operator()<Effects<...>>() for the runtime effect set: the one place
// where a runtime choice turns into a compile-time one.
template <class Fn>
void with_effects(const EffectSet& e, Fn&& f) {
  auto pick = [&]<bool G>() {
    switch (e.boundary) {
      case Boundary::none: f.template operator()<Effects<G, Boundary::none>>(); break;
      case Boundary::slip: f.template operator()<Effects<G, Boundary::slip>>(); break;
      case Boundary::sticky: f.template operator()<Effects<G, Boundary::sticky>>(); break;
    }
  };
  if (e.gravity)
    pick.template operator()<true>();
  else
    pick.template operator()<false>();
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

// Normalizes one node in place: (mv, m) -> (v, m).
//
// A node whose mass is below the smallest normal number of T counts as empty. Without this
// a particle a few ulps off a cell centre on all three axes (fx = 0.5 + e, e ~ 1e-7 in
// float, so the far weight per axis is e^2 / 2 ~ 1e-14) gives its corner node N_i ~ 1e-39
// and m_i = N_i m_p ~ 1e-44, a subnormal whose reciprocal overflows: 1 / m = inf, and
// G2P's N_i v_i then makes x = inf (issue 8). Any m >= min_normal has a finite reciprocal
// (1 / FLT_MIN = 8.5e37). Dropping such a node changes no particle by more than
// N_i |v_i| <= (m_i / m_p) |v_i| < FLT_MIN / m_p |v_i|, some 30 orders of magnitude below
// float rounding for any particle mass above 1e-30: DESIGN 2's physics to the last bit that
// float can hold. In double the floor is DBL_MIN (2.2e-308), which no realistic scene nears.
template <class Fx, class T>
inline void normalize_node(T* node, T dt, const T g[3]) {
  const T m = node[3];
  if (m >= min_normal(m)) {
    const T inv_m = T(1) / m;
    for (int a = 0; a < 3; ++a) {
      node[a] = node[a] * inv_m;
      if constexpr (Fx::gravity) node[a] = node[a] + dt * g[a];
    }
  } else {
    node[0] = node[1] = node[2] = T(0);
  }
}

template <class Fx, class T>
void grid_update_dense(DenseGrid<T>& grid, const SimParams& p) {
  const T dt = T(p.dt);
  const T g[3] = {T(p.gravity[0]), T(p.gravity[1]), T(p.gravity[2])};
  if constexpr (Fx::boundary == Boundary::none) {
    const std::size_t n = grid.nodes();
    for (std::size_t id = 0; id < n; ++id) normalize_node<Fx>(grid.node(id), dt, g);
  } else {
    const NodeRange dom = domain_nodes(p.domain, p.dx);
    const auto lo = grid.lo();
    const auto n = grid.n();
    for (int i = lo[0]; i < lo[0] + n[0]; ++i) {
      for (int j = lo[1]; j < lo[1] + n[1]; ++j) {
        T* node = grid.node(grid.id(i, j, lo[2]));
        for (int k = lo[2]; k < lo[2] + n[2]; ++k, node += 4) {
          normalize_node<Fx>(node, dt, g);
          const int idx[3] = {i, j, k};
          bool lo_face[3], hi_face[3];
          for (int a = 0; a < 3; ++a) {
            lo_face[a] = idx[a] - dom.lo[a] < kBoundaryCells;
            hi_face[a] = dom.hi[a] - idx[a] < kBoundaryCells;
          }
          apply_boundary<Fx::boundary>(node, lo_face, hi_face);
        }
      }
    }
  }
}

// The grid update of a step at time t (the colliders' positions), with the scene's effects
// compiled in: the one entry point every variant's grid_update() calls.
template <class T>
void update_grid(DenseGrid<T>& grid, const SimParams& p, double t, GridPathCounts* counts = nullptr) {
  (void)t;
  if (counts) *counts = GridPathCounts{};
  with_effects(p.effects, [&]<class Fx>() { grid_update_dense<Fx>(grid, p); });
}

}  // namespace MPM_TARGET_NS
}  // namespace mpm
