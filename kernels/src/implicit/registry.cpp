// The registry of implicit ops (mpm/implicit/ops.hpp), keyed by variant name.
#include <algorithm>
#include <string>
#include <vector>

#include "mpm/harness/errors.hpp"
#include "mpm/implicit/ops.hpp"

namespace mpm {

namespace {
std::vector<const ImplicitInfo*>& table() {
  static std::vector<const ImplicitInfo*> list;  // function-local: safe from any static initializer
  return list;
}
}  // namespace

bool register_implicit(const ImplicitInfo& info) {
  auto& t = table();
  t.push_back(&info);
  std::sort(t.begin(), t.end(), [](const ImplicitInfo* a, const ImplicitInfo* b) { return std::string_view(a->name) < b->name; });
  return true;
}

const ImplicitInfo* find_implicit(std::string_view variant) {
  for (const ImplicitInfo* i : table())
    if (variant == i->name) return i;
  return nullptr;
}

std::vector<const ImplicitInfo*> implicit_variants() { return table(); }

std::string implicit_names() {
  std::string s;
  for (const ImplicitInfo* i : table()) s += (s.empty() ? "" : ", ") + std::string(i->name);
  return s;
}

std::unique_ptr<ImplicitOps> make_implicit(std::string_view variant) {
  const ImplicitInfo* info = find_implicit(variant);
  if (!info)
    throw UsageError("variant '" + std::string(variant) + "' has no implicit ops (integrator = \"implicit\"); variants "
                     "with them: " + implicit_names());
  if (!isa_available(info->isa))
    throw UsageError("the implicit ops of '" + std::string(variant) + "' need " + std::string(to_string(info->isa)) +
                     ", which this processor lacks");
  return info->make();
}

}  // namespace mpm
