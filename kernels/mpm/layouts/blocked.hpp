// The bookkeeping of the blocked variants (DESIGN 4, "blocked"; supplement 3.2, "Sparse grid
// storage and blocked transfer"): the grid is split into SPGrid-style blocks of 4 x 4 x 8
// nodes; every step particles are binned by the block of their base node with a stable
// counting sort (the `sort` phase), and each block scatters into / gathers from a padded
// 6 x 6 x 10-node arena (5.6 KiB in float, 11.3 KiB in double, well inside L1) that is
// then added to / was loaded from the global grid. Blocks whose coordinates have the same
// parity never share a node, so the 8 parity colours can each be processed in parallel
// without races.
//
// BlockedStateT<T> stores particles and grid in T (float or double); BlockedState is the
// float one.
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
#include "mpm/types.hpp"

namespace mpm {

inline constexpr std::array<int, 3> kBlock = {4, 4, 8};
inline constexpr std::array<int, 3> kArena = {kBlock[0] + 2, kBlock[1] + 2, kBlock[2] + 2};
// Values in one arena (4 per node), floats or doubles as the state's T.
inline constexpr int kArenaValues = kArena[0] * kArena[1] * kArena[2] * 4;

template <class T>
class BlockedStateT {
 public:
  void set_up(const SimParams& params, const Particles<double>& initial);

  // Bins particles by block and reorders them, unless they are binned already. Stable, so
  // a sorted state stays in place.
  void sort();
  bool binned() const { return binned_; }
  void mark_moved() { binned_ = false; }  // after G2P moved the particles

  Particles<T>& particles() { return parts_[cur_]; }
  const Particles<T>& particles() const { return parts_[cur_]; }
  DenseGrid<T>& grid() { return grid_; }
  const SimParams& params() const { return params_; }

  // Blocks that hold particles, all of them or those of one parity colour (0..7).
  std::span<const std::uint32_t> active_blocks() const { return active_; }
  std::span<const std::uint32_t> colour(int c) const { return colour_[c]; }
  std::uint32_t first_particle(std::uint32_t block) const { return start_[block]; }
  std::uint32_t end_particle(std::uint32_t block) const { return start_[block + 1]; }
  std::array<int, 3> block_origin(std::uint32_t block) const;  // global index of its first node

  void load_arena(std::uint32_t block, T* arena) const;  // arena <- grid (6 x 6 x 10 nodes)
  void add_arena(std::uint32_t block, const T* arena);   // grid += arena

  // Runs f(block) for every block in the list, in parallel with TBB (blocks of one list
  // must not share grid nodes when f writes to the grid).
  static void for_each_block(std::span<const std::uint32_t> blocks, const std::function<void(std::uint32_t)>& f);

  void read_particles(Particles<double>& out) const;  // in input order
  void read_grid(DenseGrid<double>& out) const;       // the domain's node box, as DenseGrid::allocate
  void write_grid(const DenseGrid<double>& in);
  std::size_t bytes() const;

 private:
  SimParams params_;
  Particles<T> parts_[2];
  int cur_ = 0;
  std::vector<std::uint32_t> order_[2];  // input index of each stored particle
  std::vector<std::uint32_t> key_;    // block of each particle, then its destination
  std::vector<std::uint32_t> start_;  // per block: first particle; start_[nblocks] = n
  std::vector<std::uint32_t> hist_;   // per sort chunk and block: count, then first slot
  std::vector<std::uint32_t> active_;
  std::vector<std::uint32_t> colour_[8];
  std::array<int, 3> nblocks_{};
  DenseGrid<T> grid_;
  bool binned_ = false;
};

extern template class BlockedStateT<float>;
extern template class BlockedStateT<double>;
using BlockedState = BlockedStateT<float>;

}  // namespace mpm
