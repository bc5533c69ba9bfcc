// What a variant file includes to register itself: the interface, the registry macro and
// a factory for its class.
#pragma once

#include <memory>

#include "mpm/target.hpp"
#include "mpm/transfer.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <class V>
std::unique_ptr<Transfer> make_instance() {
  return std::make_unique<V>();
}

MPM_TARGET_END
}  // namespace mpm
