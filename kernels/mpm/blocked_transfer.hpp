// A variant body for the blocked variants: BlockedState's bins and arenas (blocked.hpp),
// and a node kernel that works on an arena with compile-time strides. P2G processes the
// blocks of each parity colour in parallel (TBB), so no two threads write one node; G2P
// only reads the grid and runs over all blocks in parallel.
//
// Kernel provides, for an arena pointer at the particle's base node:
//   template <Scheme S> static void p2g(stencil, P2GTerms, mass, AxisTables, float* base);
//   template <Scheme S> static void g2p(stencil, AxisTables, const float* base, v, B, G);
#pragma once

#include "mpm/blocked.hpp"
#include "mpm/grid_update.hpp"
#include "mpm/scalar_dense.hpp"
#include "mpm/simd_node4.hpp"

namespace mpm {
inline namespace MPM_TARGET_NS {

// The AVX2 node-as-one-register kernels of simd_node4.hpp on a 6 x 6 x 10 arena.
template <bool Unroll>
struct Node4ArenaKernel {
  using Nodes = ArenaNodes<kArena[1], kArena[2]>;
  template <Scheme S>
  static void p2g(const Stencil<float, 2>& s, const P2GTerms<float>& t, float mass, const AxisTables& tab, float* base) {
    p2g_node4<S, Unroll>(s, t, mass, tab, Nodes{base});
  }
  template <Scheme S>
  static void g2p(const Stencil<float, 2>& s, const AxisTables& tab, float* base, float v[3], Mat3<float>& B,
                  Mat3<float>& G) {
    g2p_node4<S, Unroll>(s, tab, Nodes{base}, v, B, G);
  }
};

template <Scheme S, class Kernel>
class BlockedTransfer final : public Transfer {
 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override { st_.set_up(params, initial); }
  void sort() override { st_.sort(); }
  bool has_sort() const override { return true; }

  void p2g() override {
    st_.sort();  // a no-op when the particles are binned already (bench and step() sort first)
    st_.grid().clear();
    const StepConstants<float> k(st_.params());
    const Particles<float>& ps = st_.particles();
    for (int c = 0; c < 8; ++c)
      BlockedState::for_each_block(st_.colour(c), [&](std::uint32_t b) {
        alignas(64) float arena[kArenaFloats] = {};
        const auto o = st_.block_origin(b);
        for (std::uint32_t i = st_.first_particle(b); i < st_.end_particle(b); ++i) {
          const ParticleState<float> p = load_particle(ps, i);
          const Stencil<float, 2> s = stencil_at<2>(p.x, k.inv_dx);
          const P2GTerms<float> t = p2g_terms<S>(p, k);
          const AxisTables tab(s, k.dx, k.inv_dx);
          Kernel::template p2g<S>(s, t, p.mass, tab, arena + arena_offset(s, o));
        }
        st_.add_arena(b, arena);
      });
  }

  void grid_update() override {
    with_effects(st_.params().effects, [&]<class Fx>() { grid_update_dense<Fx>(st_.grid(), st_.params()); });
  }

  void g2p() override {
    st_.sort();  // a no-op after p2g; bins the particles when a test calls g2p alone
    const StepConstants<float> k(st_.params());
    Particles<float>& ps = st_.particles();
    BlockedState::for_each_block(st_.active_blocks(), [&](std::uint32_t b) {
      alignas(64) float arena[kArenaFloats];
      st_.load_arena(b, arena);
      const auto o = st_.block_origin(b);
      for (std::uint32_t i = st_.first_particle(b); i < st_.end_particle(b); ++i) {
        ParticleState<float> p = load_particle(ps, i);
        const Stencil<float, 2> s = stencil_at<2>(p.x, k.inv_dx);
        const AxisTables tab(s, k.dx, k.inv_dx);
        float v[3];
        Mat3<float> B, G;
        Kernel::template g2p<S>(s, tab, arena + arena_offset(s, o), v, B, G);
        g2p_finish<S>(p, k, v, B, G);
        store_particle(ps, i, p);
      }
    });
    st_.mark_moved();
  }

  void read_particles(Particles<double>& out) const override { st_.read_particles(out); }
  void read_grid(DenseGrid<double>& out) const override { st_.read_grid(out); }
  void write_grid(const DenseGrid<double>& in) override { st_.write_grid(in); }
  std::size_t state_bytes() const override { return st_.bytes(); }

 private:
  // Floats from the arena's first node to the particle's base node.
  static std::ptrdiff_t arena_offset(const Stencil<float, 2>& s, const std::array<int, 3>& o) {
    return ((std::ptrdiff_t(s.base[0] - o[0]) * kArena[1] + (s.base[1] - o[1])) * kArena[2] + (s.base[2] - o[2])) * 4;
  }
  BlockedState st_;
};

}  // namespace MPM_TARGET_NS
}  // namespace mpm
