// The memory floor of the phases (docs/design.md §5, "The memory floor"): the bytes of
// particle and grid state that each phase must move between memory and the cores, as each
// variant declares them next to state_bytes().
//
// What counts: every array a phase touches, streamed once (nothing reused from the phase
// before it, the L1 arenas and a block's nodes held in cache), as
//   reads + writes + the read-for-ownership of a line stored without being read first
// (a plain store brings its line in before it overwrites it). So a field a phase reads and
// writes back costs 2 x its bytes, and so does a field it only writes. What does not count:
// the arenas, the per-batch factors, the stencil tables (cache-resident), and the halo
// nodes that neighbouring blocks share (held in cache, counted once).
//
// A variant states its bytes in three parts, because only bench knows how many particles
// moved and how many nodes have mass in the state it times:
//   per_particle   bytes for each particle of the state
//   per_grid_node  bytes for each node of the grid array the variant holds (grid_nodes
//                  of them: a pass that touches every node, such as the clear before P2G)
//   per_mass_node  bytes for each node with mass (the nodes that P2G accumulates into, the
//                  grid update writes and G2P gathers from)
// and the sort, which moves only the particles that changed block, adds per moved
// particle (per_moved) and per rebuilt particle (per_rebuilt; a full rebuild moves all).
#pragma once

#include <cstddef>

#include "mpm/particles.hpp"
#include "mpm/types.hpp"

namespace mpm {

struct PhaseTraffic {
  double per_particle = 0;
  double per_grid_node = 0;
  double per_mass_node = 0;
};

struct Traffic {
  PhaseTraffic sort, p2g, grid, g2p;
  double per_moved = 0;    // sort: bytes for each particle an incremental sort moves
  double per_rebuilt = 0;  // sort: bytes for each particle of a full rebuild
  std::size_t grid_nodes = 0;  // nodes of the grid array the variant holds
  int carried = 0;             // values per particle carried beside the state (sand's stress and SVD quaternion, kTau and kVq: 10 or 0)

  // Bytes per particle of a phase's traffic for n particles, mass_nodes nodes with mass,
  // and the sort's moved and rebuilt particles per sort.
  double bytes_per_particle(const PhaseTraffic& p, std::size_t n, double mass_nodes) const {
    return n == 0 ? 0.0 : p.per_particle + (p.per_grid_node * double(grid_nodes) + p.per_mass_node * mass_nodes) / double(n);
  }
  double sort_bytes_per_particle(std::size_t n, double mass_nodes, double moved, double rebuilt) const {
    return n == 0 ? 0.0 : bytes_per_particle(sort, n, mass_nodes) + (per_moved * moved + per_rebuilt * rebuilt) / double(n);
  }
};

// The traffic of the phases of a variant that stores `particle_values` values of `value`
// bytes per particle and a grid of `grid_nodes` nodes of four values (momentum or velocity,
// and mass), as the SoA variants do (Particles<T>, DenseGrid<T>):
//   P2G   reads every field the particle loads name (mpm/physics/transfer_kernels.hpp,
//         load_state: x, v, C, F, mass, volume, and jp for the plastic models); clears the
//         grid (plain stores: write + read-for-ownership of every node); reads and writes
//         each node with mass once as the particles' sums are added.
//   grid  reads every node (the update walks the tiles and tests their mass); writes the
//         velocity of each node with mass.
//   G2P   reads the particle loads' fields as P2G does, and writes back the stores' fields
//         (store_state: x, v, C, F, and jp), lines it read already; reads each node with mass.
//   sort  none (a dense variant does not bin).
// Plastic models add jp to P2G's reads and to G2P's reads and writes.
inline Traffic soa_traffic(std::size_t value, int loaded, int stored, std::size_t grid_nodes) {
  Traffic t;
  const double node = 4.0 * double(value);
  t.grid_nodes = grid_nodes;
  t.p2g = {double(loaded) * double(value), 2 * node, 2 * node};
  t.grid = {0, node, node};
  t.g2p = {double(loaded + stored) * double(value), 0, node};
  return t;
}

// The fields that load_state and store_state name: kCsvFields (26) loaded and 24 (x, v, C,
// F) stored; jp adds one to each for the plastic models.
inline int loaded_fields(bool plastic) { return kCsvFields + (plastic ? 1 : 0); }
inline int stored_fields(bool plastic) { return 24 + (plastic ? 1 : 0); }

}  // namespace mpm
