// Plain descriptions shared by every target: enums, simulation parameters, the domain.
// Nothing here depends on an instruction set; the types cross the interface between the
// baseline-compiled driver and the variants.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <string_view>
#include <vector>

namespace mpm {

// mls: MLS-MPM (docs/design.md §2); apic: APIC + gradN; pic: APIC + gradN with C_p = 0 (docs/design.md §8);
// polypic: MLS-MPM with the 27-mode velocity field of Fu et al. 2017 (docs/design.md §8).
enum class Scheme : std::uint8_t { mls, apic, pic, polypic };
// Whether the scheme's force and F update go through gradN (APIC-style) rather than
// through N_i and C_p (MLS-style).
constexpr bool uses_grad_n(Scheme s) { return s == Scheme::apic || s == Scheme::pic; }
// The kernels the suite has, by their `order` (VariantInfo, the CSVs' order column): the
// B-splines 2 quadratic (27 nodes), 3 cubic (64 nodes), and 1 the compact kernel of CK-MPM
// (physics/compact_kernel.hpp: two nodes per axis, as a first-order spline's support, on
// each of two staggered grids, 2 x 8 nodes; it is not the linear B-spline).
inline constexpr int kCompactOrder = 1;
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

// The constitutive models of docs/design.md §9 (kernels/mpm/physics/materials/materials.hpp).
enum class Model : std::uint8_t { linear, corotated, neohookean, fluid, snow, sand };
inline constexpr int kNumModels = 6;
// Plastic models carry the plastic volume ratio jp per particle (the CSV's jp column).
constexpr bool is_plastic(Model m) { return m == Model::snow || m == Model::sand; }
// Models whose stress a layout may carry from G2P to the next P2G (kTau, particles.hpp),
// with a quaternion beside it that the next G2P starts from (kVq): sand, whose return mapping
// takes the SVD that its stress needs (the quaternion: its V). (Snow's projection skips its
// SVD for most particles, and its stress takes the cheap Newton rotation: nothing to save.
// Corotated carried its stress too at ae1c1ef, its rotation warm-started, and its step got
// 12 % slower: the carried values cost G2P more than the warm start saved, results/MATERIALS.md,
// section 17.)
constexpr bool carries_stress(Model m) { return m == Model::sand; }
std::string_view to_string(Model);

// A material: the model and its keys (docs/design.md §11). E and nu live in SimParams.
struct MaterialKeys {
  Model model = Model::linear;
  double theta_c = 2.5e-2;       // snow: critical compression
  double theta_s = 7.5e-3;       // snow: critical stretch
  double hardening = 10.0;       // snow: xi
  double friction_angle = 30.0;  // sand: degrees
};

// Colliders (docs/design.md §9, 11): analytic shapes moving rigidly with a kinematic velocity and
// angular velocity, acting on grid nodes inside or on them.
enum class Shape : std::uint8_t { plane, sphere, box, arc };
enum class Surface : std::uint8_t { slip, sticky };
std::string_view to_string(Shape);
std::string_view to_string(Surface);
struct Collider {
  Shape shape = Shape::plane;
  std::array<double, 3> center{0.0, 0.0, 0.0};  // plane: a point on it; sphere, box: centre
  std::array<double, 3> normal{0.0, 1.0, 0.0};  // plane: unit normal pointing out of the solid
  std::array<double, 3> half{0.0, 0.0, 0.0};    // box: half extents
  double radius = 0.0;                          // sphere
  std::array<double, 3> velocity{0.0, 0.0, 0.0};
  std::array<double, 3> angular_velocity{0.0, 0.0, 0.0};  // rad/s, about center
  Surface surface = Surface::slip;
  double friction = 0.0;  // Coulomb coefficient (slip only)
  // kg; > 0: a free body (sphere, box; physics/rigid.hpp), moved by gravity and the impulses
  // it exchanges with the material, velocity and angular_velocity its initial ones.
  double mass = 0.0;
  // arc (a curved plate, the legs of docs/design.md §13's robot): the part of a cylindrical
  // shell about the collider's local z axis through center with centre-line radius `radius`,
  // `thickness` across and `width` along z, between the angles arc[0] < arc[1] (rad, from
  // local x toward local y, a span of at most 2 pi).
  double thickness = 0.0, width = 0.0;
  std::array<double, 2> arc{0.0, 0.0};
  // A kinematic child of a free body (a leg on its hip): parent, the free body's place in
  // scene order (0-based), or -1. Then center is the hip, relative to the parent's centre in
  // the parent's frame; the child turns about hip_axis (unit, parent frame) at motor_speed
  // rad/s from the angle phase; offset is its shape's centre relative to the hip, in its own
  // frame. The impulses it exchanges move the parent.
  int parent = -1;
  std::array<double, 3> hip_axis{0.0, 0.0, 1.0};
  double motor_speed = 0.0, phase = 0.0;
  std::array<double, 3> offset{0.0, 0.0, 0.0};
  // sphere, box, arc: the transfers near its surface take the CPIC compatibility rule
  // (physics/cpic.hpp): no momentum crosses the surface between a particle and a node.
  bool cpic = false;
};
inline constexpr int kMaxCpicColliders = 16;  // a point's colour is one bit per cpic collider

// Which optional effects a scene uses. Kernels receive them as compile-time types
// (physics/grid_update.hpp), so a kernel for a scene without an effect holds no code for it;
// this runtime value only selects the instantiation.
struct EffectSet {
  bool gravity = true;
  Boundary boundary = Boundary::none;
  double damping = 0.0;  // 1/s: node velocities decay as exp(-damping t)
  std::vector<Collider> colliders{};
  // The lazy way, for measuring what compiling effects out saves: one grid-update kernel
  // that tests every effect's flag at run time, node by node (bench --lazy-effects).
  bool lazy = false;
};

// Tiles of the grid update (4 x 4 x 8 nodes, the blocked variants' block) holding mass, by
// the path they took: `plain` (normalize, gravity, damping) or `edge` (also the boundary or
// a collider, for tiles that touch them: supplement 3.2's per-block kernel choice).
struct GridPathCounts {
  std::uint64_t plain = 0, edge = 0;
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

// Everything a step needs besides the particles (docs/design.md §2). Always held in double; a float
// variant converts once at set-up.
struct SimParams {
  double dx = 1.0 / 125.0;
  double dt = 1e-2;
  double E = 100.0;
  double nu = 0.3;
  MaterialKeys material{};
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

// Nodes within this many cells of a domain face get the boundary condition (docs/design.md §2).
inline constexpr int kBoundaryCells = 3;
// Nodes allocated beyond the domain on each side, so that the stencil of any particle
// inside the domain (quadratic or cubic) stays in the array.
inline constexpr int kGridPadding = 2;

}  // namespace mpm
