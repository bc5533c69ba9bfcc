// The TOML scene file of docs/design.md §6, read strictly: an unknown key, a missing required key
// or a value of the wrong type is an error that names the key and its line.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "mpm/harness/scene.hpp"
#include "mpm/implicit/solver.hpp"
#include "mpm/types.hpp"

namespace mpm {

enum class Integrator { explicit_euler, implicit_euler };

struct SceneFile {
  SimParams params;
  // [time] integrator (docs/design.md §11): "explicit" (the default) or "implicit" (backward Euler,
  // mpm/implicit/solver.hpp, with the keys newton_tol, cg_tol, max_newton, max_cg, preconditioner).
  Integrator integrator = Integrator::explicit_euler;
  ImplicitSettings implicit;
  int steps = 1;
  double density = 400.0;
  std::optional<std::filesystem::path> particle_file;  // resolved against the scene's folder
  std::optional<LatticeSpec> lattice;
};

SceneFile read_scene_file(const std::filesystem::path& file);  // throws UsageError

// For a float variant: the first step constant (dx, 1/dx, M_p^-1 = 4/dx^2, dt, E, mu,
// lambda, gravity, the domain's corners) that float cannot hold as a normal number, as a
// message naming it; nullopt when all fit, or for a double variant.
std::optional<std::string> float_range_problem(const SimParams& p, Precision precision);

// The number of grid nodes a dense grid over the domain holds (with its padding).
double dense_grid_nodes(const SimParams& p);

}  // namespace mpm
