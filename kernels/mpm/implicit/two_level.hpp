// The two-level preconditioner of the implicit solver ([time] preconditioner = "two-level",
// solver.hpp; docs/design.md §10): overlapping additive Schwarz on small node patches plus an
// exact solve on a coarse grid,
//   z = sum_{tilings t} sum_{patches Q of t} R_Q^T A_Q^-1 R_Q r  +  P A_c^-1 P^T r.
// Why both (results/IMPLICIT.md, "Preconditioners"): after Jacobi scaling, the stiff step's
// spectrum has a cluster of soft modes (15 % of the unknowns under 1/20 of the median on
// stiff_implicit.toml at 30x), node patterns the particles' 27-node gathers nearly cancel;
// they are local, so a coarse grid does not reach them, but exact solves on overlapping
// 2 x 2 x 2-node patches do. The coarse grid takes the rigid and smooth modes, which no
// local solve reaches. Computed condition numbers there (numpy, the assembled operator):
// Jacobi 5900, Jacobi + coarse 890, patches + coarse 64.
//   Patches: the active nodes in 2 x 2 x 2 cubes at even coordinates, and again at odd
//   ones (two tilings, so every pair of neighbouring nodes shares a patch); A_Q is
//   (M + dt^2 H_lin) on the patch's 24 components, the fixed ones (mask 0) replaced by the
//   identity, inverted (Cholesky) at the build.
//   Coarse grid: P the trilinear interpolation from a coarse grid of spacing a fine nodes
//   (coarse nodes at the multiples of a), masked: a coarse unknown (node J, axis a) moves
//   the free components (mask 1) along a of the fine nodes around it by their weights
//   phi_J(i); A_c = P^T (M + dt^2 H_lin) P, factored by a sparse Cholesky (Eigen's
//   SimplicialLDLT).
// H_lin is the linear model's stiffness at the material's mu, lambda (exact for linear, the
// diagonal's approximation for the others), so every matrix here is assembled from the
// particles directly, without Hessian actions: with q_i = N_i F_p^nT d_i, node i axis a and
// node j axis b receive dt^2 V_p M_p^-2 (mu (delta_ab q_i . q_j + q_i[b] q_j[a]) +
// lambda q_i[a] q_j[b]); for A_c, q_i is summed over a coarse node's fine nodes with their
// weights first. Built once per step (F^n, the masses and the mask do not change within it).
// Not kept across steps: a body that moves changes its edge nodes' masses by orders of
// magnitude within a few steps with the same active nodes, and a preconditioner built on
// the old masses stalled CG (stiff_implicit.toml at 10x, kept 8 steps: no convergence in
// 1000 iterations at step 12).
// The coarse spacing is kSpacing = 4 fine nodes, or more where that would give over
// kMaxCoarseUnknowns coarse unknowns. Memory: 2 x 4.6 kB per 8 active nodes for the patches.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "mpm/implicit/ops.hpp"
#include "mpm/types.hpp"

namespace mpm {

class TwoLevel {
 public:
  static constexpr std::size_t kMaxCoarseUnknowns = 30000;
  static constexpr int kSpacing = 4;  // the coarse grid's spacing in fine nodes, at least
  TwoLevel();
  ~TwoLevel();
  TwoLevel(TwoLevel&&) noexcept;
  TwoLevel& operator=(TwoLevel&&) noexcept;

  // The coarse space and its factored operator for the step begun by ops.begin_step(): m the
  // node masses, mask the solver's (3 per active node).
  void build(const ImplicitOps& ops, const SimParams& params, std::span<const double> m, std::span<const double> mask);
  // z = the preconditioner applied to r: the patches' solves plus the coarse correction (z
  // and r: 3 per active node; the fixed components get 0).
  void apply(std::span<const double> r, std::span<double> z) const;
  // z += P A_c^-1 P^T r alone.
  void add_coarse(std::span<const double> r, std::span<double> z) const;
  // out = P y, or out += P y with add (y: 3 per coarse node; out: 3 per active node, the
  // fixed components get nothing).
  void prolong(std::span<const double> y, std::span<double> out, bool add = false) const;
  int spacing() const { return a_; }

  std::size_t coarse_unknowns() const { return 3 * coarse_; }

 private:
  static constexpr int kTilings = 2, kPatch = 24;  // 2 x 2 x 2-node patches, 3 components each
  struct Tiling {
    std::vector<std::int32_t> patch;  // per active node: its patch
    std::vector<std::uint8_t> local;  // and its place in it (0..7, x major)
    std::vector<std::int32_t> slots;  // per patch: its 8 nodes' slots (-1: none)
    std::vector<double> mat;          // per patch: the inverse of its 24 x 24 matrix
  };
  Tiling tilings_[kTilings];
  struct Factor;
  struct Parent {
    std::int32_t J;  // coarse node
    double w;        // its trilinear weight at the fine node
  };
  std::unique_ptr<Factor> factor_;
  std::vector<Parent> parents_;    // per active node, first_[s] .. first_[s + 1]
  std::vector<std::uint32_t> first_;
  std::vector<double> mask_;       // a copy of the solver's mask
  mutable std::vector<double> rc_;  // P^T r
  std::size_t coarse_ = 0;         // coarse nodes
  int a_ = 2;
};

}  // namespace mpm
