// What a variant file includes to register itself: the interface, the registry macro and
// a factory for its class.
#pragma once

#include <memory>

#include "mpm/target.hpp"
#include "mpm/transfer.hpp"

namespace mpm {
inline namespace MPM_TARGET_NS {

template <class V>
std::unique_ptr<Transfer> make_instance() {
  return std::make_unique<V>();
}

}  // namespace MPM_TARGET_NS
}  // namespace mpm
