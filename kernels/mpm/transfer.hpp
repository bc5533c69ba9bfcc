// The one interface every variant implements, and the registry that names them.
//
// A variant owns its particle and grid storage in its own layout and precision. The driver
// hands it the problem once (set_up), then calls the phases; everything crosses the
// interface in double precision so that any two variants can be compared.
//
//   sort()         bin particles (blocked variants; a no-op elsewhere), timed on its own
//   p2g()          clear the grid, stress from F, scatter mass, momentum and forces
//   grid_update()  normalize, gravity, boundary (the scene's effects only)
//   g2p()          gather v, C (and grad v for APIC), update F, advect
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "mpm/grid.hpp"
#include "mpm/particles.hpp"
#include "mpm/physics/rigid.hpp"
#include "mpm/traffic.hpp"
#include "mpm/types.hpp"

namespace mpm {

// What a variant's sort() did since set_up (blocked variants; kernels/src/layouts/blocked.cpp).
struct RebinStats {
  std::uint64_t sorts = 0;      // sort() calls that had work (particles had moved)
  std::uint64_t rebuilds = 0;   // full rebuilds among them
  std::uint64_t moved = 0;      // particles moved by the incremental path
  std::uint64_t relocated = 0;  // blocks that outgrew their slots and moved to the reserve
  std::uint64_t halo_escapes = 0;  // the fused variant: particles that moved past its halo in a step
};

// The CPIC path in the last step (physics/cpic.hpp): its units are particles (the dense
// variants choose per particle) or blocks (the blocked ones choose per block).
struct CpicStats {
  const char* unit = "particles";
  std::uint64_t units = 0;    // particles or active blocks in the last P2G
  std::uint64_t on_path = 0;  // of them, on the CPIC path
  std::uint64_t pairs = 0;    // incompatible particle-node pairs in the last P2G and G2P, and G2P's contacts
};

class Transfer {
 public:
  virtual ~Transfer() = default;

  virtual void set_up(const SimParams& params, const Particles<double>& initial) = 0;
  virtual void sort() {}
  virtual bool has_sort() const { return false; }  // whether sort() does work worth timing
  // Whether g2p() also scatters the next step's P2G, so that the p2g() after it has nothing
  // left to do (the fused variant, mpm/layouts/fused_transfer.hpp): bench then counts the
  // P2G's FLOPs in G2P's row.
  virtual bool fused_p2g() const { return false; }
  virtual void p2g() = 0;
  virtual void grid_update() = 0;
  virtual void g2p() = 0;
  void step() {
    sort();
    p2g();
    grid_update();
    g2p();
  }

  // Copies of the state, in double and in input order, for checks and output.
  virtual void read_particles(Particles<double>& out) const = 0;
  // The grid as (momentum, mass) after p2g, or (velocity, mass) after grid_update.
  virtual void read_grid(DenseGrid<double>& out) const = 0;
  // Replaces the grid (velocity, mass) before a g2p, for tests of G2P alone.
  virtual void write_grid(const DenseGrid<double>& in) = 0;
  // The grids a variant scatters to: 1, or the compact kernel's 2 (physics/compact_kernel.hpp),
  // whose grid g has node (i, j, k) at (i + g / 2, j + g / 2, k + g / 2) dx and each the
  // particles' full mass; their average carries the momenta. read_grid_of(0, ..) is
  // read_grid; a g out of range throws std::out_of_range.
  virtual int grid_count() const { return 1; }
  virtual void read_grid_of(int g, DenseGrid<double>& out) const;
  // Bytes the variant holds for particles, grid and buffers.
  virtual std::size_t state_bytes() const = 0;
  // Bytes each phase must move between memory and the cores, for the state set up
  // (mpm/traffic.hpp): bench's bytes_per_particle and memory floor.
  virtual Traffic traffic() const = 0;

  // The grid update's tiles on each path in the last grid_update (physics/grid_update.hpp).
  const GridPathCounts& grid_paths() const { return paths_; }
  // What sort() did since set_up; null for variants that do not bin their particles.
  virtual const RebinStats* rebin_stats() const { return nullptr; }
  // Simulated time since set_up: colliders move with it.
  double time() const { return time_; }
  // The scene's free rigid bodies (physics/rigid.hpp) after the last grid_update; empty before
  // the first, or without any.
  const RigidBodies& bodies() const { return bodies_; }
  // The CPIC path's share in the last step; null for a variant without it (which refuses a
  // scene with a cpic collider: std::invalid_argument from its grid update).
  virtual const CpicStats* cpic_stats() const { return nullptr; }

 protected:
  double time_ = 0.0;  // set_up resets it, grid_update advances it by dt
  GridPathCounts paths_{};
  RigidBodies bodies_;  // the grid update resets it at time 0 and moves it every step
};

// A variant's registry entry. Constant-initialized (no constructor runs), so that a file
// compiled for AVX2 registers itself without executing any AVX2 instruction.
struct VariantInfo {
  const char* name;
  Scheme scheme;
  const char* impl;  // ref, scalar, baseline, autovec, avx2, ...
  Layout layout;
  Precision precision;
  Isa isa;  // the instruction set its file is compiled for
  Threading threading;
  const char* summary;  // one line: what it computes and how
  std::unique_ptr<Transfer> (*make)();
  int order = 2;  // kernel: 2 quadratic (27 nodes), 3 cubic (64 nodes), kCompactOrder (types.hpp)
};

// `flags`: the compiler flags the variant's file was built with beyond the project's own
// (MPM_VARIANT_FLAGS, set by variants/CMakeLists.txt).
bool register_variant(const VariantInfo& info, const char* flags);
std::string_view variant_flags(const VariantInfo& info);

// All registered variants, sorted by name.
std::span<const VariantInfo* const> variants();
const VariantInfo* find_variant(std::string_view name);
// The double-precision reference of a scheme and B-spline order, and of a variant (same
// scheme and order). Every variant is checked against reference_for(itself).
const VariantInfo& reference_for(Scheme s, int order = 2);
const VariantInfo& reference_for(const VariantInfo& v);
// Whether this processor can run code compiled for the instruction set.
bool isa_available(Isa isa);
bool available(const VariantInfo& v);
// Comma-separated names of all variants, for error messages.
std::string variant_names();

// Resolves "all", one name or a comma list; throws UsageError naming the unknown name and
// listing the valid ones.
std::vector<const VariantInfo*> select_variants(std::string_view spec);

// Creates a variant; throws UsageError when the processor lacks its instruction set.
std::unique_ptr<Transfer> make_variant(const VariantInfo& v);

}  // namespace mpm

#define MPM_CONCAT_INNER(a, b) a##b
#define MPM_CONCAT(a, b) MPM_CONCAT_INNER(a, b)
// Registers a constexpr VariantInfo at static-initialization time.
#ifndef MPM_VARIANT_FLAGS
#define MPM_VARIANT_FLAGS ""
#endif
#define MPM_REGISTER_VARIANT(info)                                    \
  [[maybe_unused]] static const bool MPM_CONCAT(mpm_registered_, __LINE__) = \
      ::mpm::register_variant(info, MPM_VARIANT_FLAGS)
