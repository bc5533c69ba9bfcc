// The bookkeeping of the blocked variants (docs/design.md §4, "blocked"; supplement 3.2, "Sparse grid
// storage and blocked transfer"): the grid is split into SPGrid-style blocks of 4 x 4 x 8
// nodes; particles are binned by the block of their base node (the `sort` phase), and each
// block scatters into / gathers from a padded 6 x 6 x 10-node arena (5.6 KiB in float, 11.3
// KiB in double, well inside L1) that is then added to / was loaded from the global grid.
// Blocks whose coordinates have the same parity never share a node, so the 8 parity
// colours can each be processed in parallel without races.
//
// The bins are kept across steps (Rebin::incremental): each block owns a range of slots with
// some slack, and after G2P only the particles that changed block move (sort(), blocked.cpp).
// Within a block the particles are ordered by base node at every rebuild, so that those that
// share a base node (8 on the benchmark lattice) are consecutive, whatever order they arrived in.
//
// BlockedStateT<T> stores particles and grid in T (float or double); BlockedState is the
// float one. One copy of the particle state (plus an eighth of slack and an eighth of
// reserve) instead of the double buffer a full sort needs: a rebuild moves one field at a time
// through a scratch array.
//
// The global grid itself is stored densely (z fastest), padded so that every block's arena
// lies inside it; SPGrid's Morton-ordered pages are not reproduced.
//
// This class is compiled for baseline x86-64 (kernels/src/layouts/blocked.cpp): sorting and copying
// are memory-bound and need no SIMD, and keeping std:: containers and TBB out of the
// ISA-specific variant files keeps their instructions out of shared code.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "mpm/grid.hpp"
#include "mpm/particles.hpp"
#include "mpm/transfer.hpp"
#include "mpm/types.hpp"

namespace mpm {

inline constexpr std::array<int, 3> kBlock = {4, 4, 8};
inline constexpr std::array<int, 3> kArena = {kBlock[0] + 2, kBlock[1] + 2, kBlock[2] + 2};
// Values in one arena (4 per node), floats or doubles as the state's T.
inline constexpr int kArenaValues = kArena[0] * kArena[1] * kArena[2] * 4;
// The number of node (i, j, k) of an arena (z fastest) counted from its first node.
inline constexpr int arena_node(int i, int j, int k) { return (i * kArena[1] + j) * kArena[2] + k; }

// How the bins follow the particles from one step to the next (blocked.cpp):
//   incremental  the bins stay valid across steps; sort() finds the particles whose block
//                changed (one pass over the positions), and moves only those: into the
//                holes they leave and the slack each block keeps, a block that outgrows
//                its slots moving to the reserve at the end. A full rebuild runs only when
//                the reserve is used up or more than a quarter of the particles left their
//                block (then a rebuild is the cheaper way).
//   every_step   a full rebuild (the stable counting sort) after every G2P: the rung that
//                shows what the incremental bins save.
enum class Rebin { incremental, every_step };

template <class T>
class BlockedStateT {
 public:
  explicit BlockedStateT(Rebin policy = Rebin::incremental) : policy_(policy) {}
  // carry_stress: the slots get the carried stress fields (kTau.., zeroed) when the model
  // carries_stress; the owner fills them before the first P2G, and the bins move them with
  // the rest (carrying() says whether they exist).
  void set_up(const SimParams& params, const Particles<double>& initial, bool carry_stress = false);
  bool carrying() const { return parts_.fields() > kNumFields; }

  // Makes the bins valid for the particles' current positions (a no-op when they are).
  // Within a block, particles are ordered by their base node after a rebuild, so that the
  // particles that share a base node are consecutive; the incremental path keeps the order
  // of the particles that stay and puts arrivals into the holes, then at the block's end.
  void sort();
  bool binned() const { return binned_; }
  void mark_moved() { binned_ = false; }  // after G2P moved the particles
  Rebin policy() const { return policy_; }
  const RebinStats& stats() const { return stats_; }

  // Slots: block b holds particles first_particle(b) .. end_particle(b) - 1 of particles();
  // slots outside every block's range are free and hold stale values.
  Particles<T>& particles() { return parts_; }
  const Particles<T>& particles() const { return parts_; }
  DenseGrid<T>& grid() { return grid_; }
  const DenseGrid<T>& grid() const { return grid_; }
  const SimParams& params() const { return params_; }

  // Blocks that hold particles, all of them or those of one parity colour (0..7).
  std::span<const std::uint32_t> active_blocks() const { return active_; }
  std::span<const std::uint32_t> colour(int c) const { return colour_[c]; }
  std::uint32_t first_particle(std::uint32_t block) const { return begin_[block]; }
  std::uint32_t end_particle(std::uint32_t block) const { return begin_[block] + count_[block]; }
  std::array<int, 3> block_origin(std::uint32_t block) const;  // global index of its first node

  void load_arena(std::uint32_t block, T* arena) const { load_arena(block, grid_.data(), arena); }  // arena <- grid (6 x 6 x 10 nodes)
  void add_arena(std::uint32_t block, const T* arena) { add_arena(block, arena, grid_.data()); }     // grid += arena
  // The same with another array of grid()'s shape and indexing (4 values a node): the node
  // vectors of the implicit ops (mpm/implicit/implicit_f8.hpp).
  void load_arena(std::uint32_t block, const T* nodes, T* arena) const;
  void add_arena(std::uint32_t block, const T* arena, T* nodes) const;

  // Runs f(block) for every block in the list, in parallel with TBB (blocks of one list
  // must not share grid nodes when f writes to the grid).
  static void for_each_block(std::span<const std::uint32_t> blocks, const std::function<void(std::uint32_t)>& f);

  void read_particles(Particles<double>& out) const;  // in input order
  void read_grid(DenseGrid<double>& out) const;       // the domain's node box, as DenseGrid::allocate
  void write_grid(const DenseGrid<double>& in);
  std::size_t bytes() const;
  // What the phases move (mpm/traffic.hpp): soa_traffic's, and the sort's passes.
  Traffic traffic() const;

 private:
  struct Key {
    std::uint32_t block;
    std::uint32_t local;  // base node within the block, 0 .. kBlock volume - 1
  };
  Key key_of(std::size_t slot) const;
  void block_keys(std::uint32_t s0, std::uint32_t s1, std::uint32_t* out) const;  // blocks of slots s0 .. s1-1
  int moved_fields() const;  // the fields the bins move: jp only for the plastic models, and the carried stress
  void rebuild();
  bool move_incrementally();  // false: nothing moved, a rebuild is needed
  void update_lists();

  Rebin policy_;
  SimParams params_;
  std::size_t n_ = 0;               // particles
  Particles<T> parts_;              // slots: the blocks' ranges, their slack, the reserve
  std::vector<std::uint32_t> order_;  // input index of the particle in each slot
  std::vector<std::uint32_t> begin_, count_, cap_;  // per block: first slot, particles, slots
  std::size_t reserve_ = 0;         // first free slot of the reserve (after a rebuild: the end of the blocks' slots)
  // Scratch, kept between steps to avoid allocations.
  std::vector<std::uint32_t> slot_block_;  // per slot: the particle's block (sort's first pass)
  std::vector<std::uint32_t> seq_, src_, tmp_idx_, hist_;
  std::vector<std::uint16_t> local_;
  std::vector<std::uint32_t> esc_count_, esc_off_, arr_count_, arr_off_, arrivals_, new_begin_;
  std::vector<std::uint32_t> stage_src_, stage_dest_, stage_order_;
  std::vector<T> stage_, tmp_;
  std::vector<std::uint32_t> active_;
  std::vector<std::uint32_t> colour_[8];
  std::array<int, 3> nblocks_{};
  DenseGrid<T> grid_;
  bool binned_ = false;
  RebinStats stats_;
};

extern template class BlockedStateT<float>;
extern template class BlockedStateT<double>;
using BlockedState = BlockedStateT<float>;

}  // namespace mpm
