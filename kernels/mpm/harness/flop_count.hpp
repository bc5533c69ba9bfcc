// Useful FLOPs, counted (DESIGN 5): the generic kernels of transfer_kernels.hpp and
// grid_update.hpp run on one particle / one node with Counted<double>, a number that counts
// the operations done on it. Convention: + - * / each 1 (an FMA, written a * b + c, is 2),
// comparisons, negation, floor and conversions 0. These are the FLOPs of the algorithm as
// the references compute it; a variant that hoists or fuses work does fewer instructions,
// but is credited with the same useful FLOPs.
#pragma once

#include <cstdint>
#include <string>

#include "mpm/types.hpp"

namespace mpm {

struct FlopCounts {
  double p2g = 0;        // per particle: stress, affine factors, the 27- or 64-node scatter
  double g2p = 0;        // per particle: the node gather, C, F update, advection
  double grid_node = 0;  // per grid node with mass: normalization and gravity
};

// Counted for the scheme's P2G and G2P at the B-spline order (2 quadratic, 3 cubic),
// gravity on (the benchmark).
FlopCounts count_flops(Scheme s, int order = 2);

// "useful FLOPs counted by running the scalar kernels on a counting type: + - * / = 1, FMA = 2,
// comparisons 0"
std::string flop_convention();

}  // namespace mpm
