// The TOML scene file of DESIGN 6, read strictly: an unknown key, a missing required key
// or a value of the wrong type is an error that names the key and its line.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "mpm/scene.hpp"
#include "mpm/types.hpp"

namespace mpm {

struct SceneFile {
  SimParams params;
  int steps = 1;
  double density = 400.0;
  std::optional<std::filesystem::path> particle_file;  // resolved against the scene's folder
  std::optional<LatticeSpec> lattice;
};

SceneFile read_scene_file(const std::filesystem::path& file);  // throws UsageError

}  // namespace mpm
