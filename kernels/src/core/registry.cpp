#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "mpm/harness/errors.hpp"
#include "mpm/transfer.hpp"

namespace mpm {

std::string_view to_string(Scheme s) {
  switch (s) {
    case Scheme::mls: return "mls";
    case Scheme::apic: return "apic";
    case Scheme::pic: return "pic";
    case Scheme::polypic: return "polypic";
  }
  return "?";
}
void Transfer::read_grid_of(int g, DenseGrid<double>& out) const {
  if (g < 0 || g >= grid_count())
    throw std::out_of_range("read_grid_of: grid " + std::to_string(g) + " of " + std::to_string(grid_count()));
  read_grid(out);
}

std::string_view order_name(int order) {
  return order == 3 ? "cubic" : order == 2 ? "quadratic" : order == kCompactOrder ? "compact" : "?";
}
std::string_view to_string(Boundary b) {
  switch (b) {
    case Boundary::none: return "none";
    case Boundary::slip: return "slip";
    case Boundary::sticky: return "sticky";
  }
  return "?";
}
std::string_view to_string(Layout l) { return l == Layout::dense ? "dense" : "blocked"; }
std::string_view to_string(Precision p) { return p == Precision::f32 ? "f32" : "f64"; }
std::string_view to_string(Isa i) {
  switch (i) {
    case Isa::x86_64: return "x86-64";
    case Isa::avx2: return "avx2+fma";
    case Isa::avx512: return "avx512";
  }
  return "?";
}
std::string_view to_string(Threading t) { return t == Threading::serial ? "serial" : "tbb"; }
std::string_view to_string(Model m) {
  switch (m) {
    case Model::linear: return "linear";
    case Model::corotated: return "corotated";
    case Model::neohookean: return "neohookean";
    case Model::fluid: return "fluid";
    case Model::snow: return "snow";
    case Model::sand: return "sand";
  }
  return "?";
}
std::string_view to_string(Shape s) {
  switch (s) {
    case Shape::plane: return "plane";
    case Shape::sphere: return "sphere";
    case Shape::box: return "box";
    case Shape::arc: return "arc";
  }
  return "?";
}
std::string_view to_string(Surface s) { return s == Surface::slip ? "slip" : "sticky"; }

namespace {
// A function-local static, so that registration from any file's static initializer finds
// the list constructed.
std::vector<const VariantInfo*>& registry() {
  static std::vector<const VariantInfo*> list;
  return list;
}
std::vector<std::pair<const VariantInfo*, const char*>>& flag_table() {
  static std::vector<std::pair<const VariantInfo*, const char*>> table;
  return table;
}
bool g_sorted = false;
}  // namespace

bool register_variant(const VariantInfo& info, const char* flags) {
  registry().push_back(&info);
  flag_table().emplace_back(&info, flags);
  g_sorted = false;
  return true;
}

std::span<const VariantInfo* const> variants() {
  auto& r = registry();
  if (!g_sorted) {
    std::sort(r.begin(), r.end(), [](auto* a, auto* b) { return std::string_view(a->name) < b->name; });
    g_sorted = true;
  }
  return r;
}

std::string_view variant_flags(const VariantInfo& info) {
  for (const auto& [v, f] : flag_table())
    if (v == &info) return f;
  return "";
}

const VariantInfo* find_variant(std::string_view name) {
  for (const VariantInfo* v : variants())
    if (name == v->name) return v;
  return nullptr;
}

const VariantInfo& reference_for(Scheme s, int order) {
  for (const VariantInfo* v : variants())
    if (std::string_view(v->impl) == "ref" && v->scheme == s && v->order == order) return *v;
  throw std::logic_error("no reference variant registered for scheme " + std::string(to_string(s)) + ", order " +
                         std::to_string(order));
}
const VariantInfo& reference_for(const VariantInfo& v) { return reference_for(v.scheme, v.order); }

bool isa_available(Isa isa) {
  __builtin_cpu_init();
  switch (isa) {
    case Isa::x86_64: return true;
    case Isa::avx2: return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    case Isa::avx512:
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
             __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw");
  }
  return false;
}

bool available(const VariantInfo& v) { return isa_available(v.isa); }

std::string variant_names() {
  std::string s;
  for (const VariantInfo* v : variants()) {
    if (!s.empty()) s += ", ";
    s += v->name;
  }
  return s;
}

std::vector<const VariantInfo*> select_variants(std::string_view spec) {
  std::vector<const VariantInfo*> out;
  if (spec == "all") {
    for (const VariantInfo* v : variants()) out.push_back(v);
    return out;
  }
  std::size_t start = 0;
  while (start <= spec.size()) {
    const std::size_t comma = std::min(spec.find(',', start), spec.size());
    const std::string_view name = spec.substr(start, comma - start);
    const VariantInfo* v = find_variant(name);
    if (!v)
      throw UsageError("unknown variant '" + std::string(name) + "'; valid names: all, " +
                       variant_names());
    if (std::find(out.begin(), out.end(), v) == out.end()) out.push_back(v);
    start = comma + 1;
  }
  return out;
}

std::unique_ptr<Transfer> make_variant(const VariantInfo& v) {
  if (!available(v))
    throw UsageError("variant '" + std::string(v.name) + "' needs " + std::string(to_string(v.isa)) +
                     ", which this processor lacks; run `bench --list` for the ones available here");
  return v.make();
}

}  // namespace mpm
