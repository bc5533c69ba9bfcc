// Plain descriptions shared by every target: enums, simulation parameters, the domain.
// Nothing here depends on an instruction set; the types cross the interface between the
// baseline-compiled driver and the variants.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string_view>

namespace mpm {

// mls: MLS-MPM (DESIGN 2); apic: APIC + gradN; pic: APIC + gradN with C_p = 0 (DESIGN 8);
// polypic: MLS-MPM with the 27-mode velocity field of Fu et al. 2017 (DESIGN 8).
enum class Scheme : std::uint8_t { mls, apic, pic, polypic };
// Whether the scheme's force and F update go through gradN (APIC-style) rather than
// through N_i and C_p (MLS-style).
constexpr bool uses_grad_n(Scheme s) { return s == Scheme::apic || s == Scheme::pic; }
// The B-spline orders the suite has: 2 quadratic (27 nodes), 3 cubic (64 nodes).
std::string_view order_name(int order);
enum class Boundary : std::uint8_t { none, slip, sticky };
enum class Layout : std::uint8_t { dense, blocked };
enum class Precision : std::uint8_t { f32, f64 };
enum class Isa : std::uint8_t { x86_64, avx2, avx512 };
enum class Threading : std::uint8_t { serial, tbb };

std::string_view to_string(Scheme);
std::string_view to_string(Boundary);
std::string_view to_string(Layout);
std::string_view to_string(Precision);
std::string_view to_string(Isa);
std::string_view to_string(Threading);

// Which optional effects a scene uses. Kernels receive them as the compile-time type
// `Effects<gravity, boundary>` (grid_update.hpp), so a kernel for a scene without gravity or
// boundary holds no code for them; this runtime value only selects the instantiation.
struct EffectSet {
  bool gravity = true;
  Boundary boundary = Boundary::none;
};

// The simulated box [origin, origin + size]. Particles must stay inside it.
struct Domain {
  std::array<double, 3> origin{0.0, 0.0, 0.0};
  std::array<double, 3> size{1.0, 1.0, 1.0};
  bool contains(double x, double y, double z) const {
    return x >= origin[0] && x <= origin[0] + size[0] && y >= origin[1] &&
           y <= origin[1] + size[1] && z >= origin[2] && z <= origin[2] + size[2];
  }
};

// Everything a step needs besides the particles (DESIGN 2). Always held in double; a float
// variant converts once at set-up.
struct SimParams {
  double dx = 1.0 / 125.0;
  double dt = 1e-2;
  double E = 100.0;
  double nu = 0.3;
  std::array<double, 3> gravity{0.0, -9.8, 0.0};
  EffectSet effects{};
  Domain domain{};

  double inv_dx() const { return 1.0 / dx; }
  double mu() const { return E / (2.0 * (1.0 + nu)); }
  double lambda() const { return E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)); }
};

// Grid-node index range of a domain: the nodes of the box, without padding.
struct NodeRange {
  std::array<int, 3> lo{};  // first node index inside the domain, per axis
  std::array<int, 3> hi{};  // last node index inside the domain, per axis
};
inline NodeRange domain_nodes(const Domain& d, double dx) {
  NodeRange r;
  for (int a = 0; a < 3; ++a) {
    r.lo[a] = static_cast<int>(std::floor(d.origin[a] / dx));
    r.hi[a] = static_cast<int>(std::ceil((d.origin[a] + d.size[a]) / dx));
  }
  return r;
}

// Nodes within this many cells of a domain face get the boundary condition (DESIGN 2).
inline constexpr int kBoundaryCells = 3;
// Nodes allocated beyond the domain on each side, so that the stencil of any particle
// inside the domain (quadratic or cubic) stays in the array.
inline constexpr int kGridPadding = 2;

}  // namespace mpm
