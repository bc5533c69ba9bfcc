// Error types the tools turn into messages and exit codes.
#pragma once

#include <stdexcept>
#include <string>

namespace mpm {

// Bad input: a file, a flag, a name. Tools print it and exit with status 2.
struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The simulation itself failed (NaN, infinity, a particle leaving the domain): exit 1.
struct SimulationError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

}  // namespace mpm
