// Particle sets: the paper's benchmark scene (docs/design.md §3) and general lattices.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "mpm/particles.hpp"
#include "mpm/types.hpp"

namespace mpm {

// lattice: particles at regular sub-cell centres, generated in x-y-z order (z fastest);
// jittered: each one moved uniformly within its sub-cell; shuffled: jittered, in random order.
enum class Arrangement : std::uint8_t { lattice, jittered, shuffled };
std::string_view to_string(Arrangement);
Arrangement parse_arrangement(std::string_view);  // throws UsageError

struct LatticeSpec {
  std::array<int, 3> cell_lo{};  // first cell index, per axis
  std::array<int, 3> cell_hi{};  // one past the last cell index, per axis
  int per_axis = 2;              // per_axis^3 particles per cell
  double density = 400.0;        // mass = density * volume, volume = dx^3 / per_cell
  Arrangement arrangement = Arrangement::lattice;
  std::uint64_t seed = 1;
};

// Particles with v = 0, C = 0, F = I.
Particles<double> make_lattice(const LatticeSpec& spec, double dx);

// docs/design.md §3: dx = 1/125, particles in cells 13 .. 13+cells-1 per axis (100 for the paper:
// 8,000,000 particles), 8 per cell, density 400, E 100, nu 0.3, dt 1e-2, gravity
// (0, -9.8, 0), no boundary (the particles never reach it). The domain is [0, (cells + 25) dx]^3:
// the paper's [0,1]^3 for 100 cells, and a grid that shrinks with a smaller cube, so that
// a quick run is not dominated by clearing an empty grid.
SimParams benchmark_params(int cells = 100);

// Gives every particle a random velocity (|v_a| <= v_amp), affine matrix (|C_ab| <= c_amp)
// and deformation gradient I + G (|G_ab| <= f_amp): a state that exercises every term.
void randomize_state(Particles<double>& ps, std::uint64_t seed, double v_amp = 0.5, double c_amp = 2.0,
                     double f_amp = 0.05);
LatticeSpec benchmark_lattice(int cells, Arrangement arrangement, std::uint64_t seed = 1);

// The steady setup (docs/design.md §3): the benchmark's cube of particles, material and grid,
// but a scene that moves like a simulation and never runs out of motion. No gravity, no
// boundary; dt = 5e-3, a CFL number (c_p dt / dx, c_p the material's P-wave speed) of 0.36;
// the body spins rigidly about the vertical axis through its centre, the fastest particles of
// the paper's 100^3-cell cube (its corners) moving kSteadyCellsPerStep cells per step (a
// smaller cube spins at the same rate, so that its particles move less). Every step then moves the same
// particles by the same amounts: the work per step does not drift along the reset cycle.
inline constexpr double kSteadyCellsPerStep = 0.25;
SimParams steady_params(int cells = 100);
// Sets v = w x (x - c) and C = grad v (the rigid spin's) on particles at rest, w along +y
// through their bounding box's centre c, |w| dt = kSteadyCellsPerStep / (50 sqrt 2).
void spin_steady(Particles<double>& ps, const SimParams& params);
// The fastest particle's displacement per step, |v| dt / dx, at this state.
double max_cells_per_step(const Particles<double>& ps, const SimParams& params);

}  // namespace mpm
