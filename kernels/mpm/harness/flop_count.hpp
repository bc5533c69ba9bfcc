// Useful FLOPs, counted (docs/design.md §5): the generic kernels of transfer_kernels.hpp and
// grid_update.hpp run on one particle / one node with Counted<double>, a number that counts
// the operations done on it. Convention: + - * / each 1 (an FMA, written a * b + c, is 2),
// sqrt, 1/sqrt, log, exp, cbrt and sin 1 each (the materials' number_ops.hpp set: one result
// each, like a division, though they cost more cycles); comparisons, select, abs, min,
// max, negation, floor and conversions 0. These are the FLOPs of the algorithm as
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

// Counted for the scheme's P2G and G2P with the kernel `order` (2 quadratic, 3 cubic,
// kCompactOrder the compact kernel, mls only: physics/compact_kernel.hpp) and
// the material model's stress (P2G) and its projection after the F update (G2P: fluid,
// snow, sand), on the model's default keys; gravity on (the benchmark). The grid update's
// count is the normalization and gravity alone, whatever the model. Throws ModelNotBuilt
// for a model the build leaves out.
FlopCounts count_flops(Scheme s, int order = 2, Model model = Model::linear);

// Useful FLOPs per particle of one Hessian action of implicit MLS-MPM (hessian_particle,
// docs/design.md §10: the gather, dF, dP, the stress factor, the 27-node scatter, quadratic), for
// the models with a stress differential; 0 for the others.
double count_hvp_flops(Model model = Model::linear);

// The 3x3 kernels of the materials, for svd_bench: the SVD (svd3), the rotation of the polar
// decomposition from it (polar), the rotation by Newton's iteration (rotation_of), the SVD
// warm-started from a guess of V (svd3_from), and the rotation warm-started from a guess of R
// (rotation_from).
enum class MatrixOp { svd, polar_svd, rotation_newton, svd_warm, rotation_warm };
const char* to_string(MatrixOp);
// Useful FLOPs of op on the 3x3 matrix F (row-major), by the counter: rotation_of's depend on
// F (its iterations, and the SVD where det F <= 0). sweeps > 0: svd3's Jacobi sweeps
// where not the materials'. svd_warm: q is the guess (w, x, y, z), and sweeps the most sweeps
// it runs (0 allowed), since a float kernel's batch stops earlier than the counter's double
// would (svd_bench passes the sweeps its batches ran). rotation_warm: q is the guess of R, and
// sweeps the most Newton iterations it runs (1 or more), for the same reason.
double count_matrix_flops(MatrixOp op, const double F[9], int sweeps = 0, const double* q = nullptr);

// The convention above in one line, for bench's output.
std::string flop_convention();

}  // namespace mpm
