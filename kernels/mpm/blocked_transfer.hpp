// A variant body for the blocked variants: BlockedState's bins and arenas (blocked.hpp),
// and a node kernel that works on an arena with compile-time strides. P2G processes the
// blocks of each parity colour in parallel (TBB), so no two threads write one node; G2P
// only reads the grid and runs over all blocks in parallel.
//
// Batched = true computes everything per particle (stencil, stress, affine factors, the F
// update and the stores) for eight particles at once with F8 (simd_f8.hpp), and runs the
// node kernel per particle on those factors; false does it one particle at a time.
//
// Kernel provides, for the factors of one particle (simd_node4.hpp: ScalarFactors,
// BatchLane) and an arena pointer at the particle's base node:
//   template <Scheme S, class Factors> static void p2g(const Factors&, float* base);
//   template <Scheme S, class Factors> static G2PSums g2p(const Factors&, const float* base);
#pragma once

#include "mpm/blocked.hpp"
#include "mpm/grid_update.hpp"
#include "mpm/scalar_dense.hpp"
#include "mpm/simd_f8.hpp"

namespace mpm {
inline namespace MPM_TARGET_NS {

// The AVX2 node-as-one-register kernels of simd_node4.hpp on a 6 x 6 x 10 arena.
template <bool Unroll>
struct Node4ArenaKernel {
  using Nodes = ArenaNodes<kArena[1], kArena[2]>;
  template <Scheme S, class Factors>
  static void p2g(const Factors& f, float* base) {
    p2g_node4<S, Unroll>(f, Nodes{base});
  }
  template <Scheme S, class Factors>
  static G2PSums g2p(const Factors& f, const float* base) {
    return g2p_node4<S, Unroll>(f, Nodes{const_cast<float*>(base)});
  }
};

template <Scheme S, class Kernel, bool Batched>
class BlockedTransfer final : public Transfer {
 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override { st_.set_up(params, initial); }
  void sort() override { st_.sort(); }
  bool has_sort() const override { return true; }

  void p2g() override {
    st_.sort();  // a no-op when the particles are binned already (bench and step() sort first)
    st_.grid().clear();
    for (int c = 0; c < 8; ++c)
      BlockedState::for_each_block(st_.colour(c), [&](std::uint32_t b) {
        alignas(64) float arena[kArenaFloats] = {};
        p2g_block(b, arena);
        st_.add_arena(b, arena);
      });
  }

  void g2p() override {
    st_.sort();  // a no-op after p2g; bins the particles when a test calls g2p alone
    BlockedState::for_each_block(st_.active_blocks(), [&](std::uint32_t b) {
      alignas(64) float arena[kArenaFloats];
      st_.load_arena(b, arena);
      g2p_block(b, arena);
    });
    st_.mark_moved();
  }

  void grid_update() override {
    with_effects(st_.params().effects, [&]<class Fx>() { grid_update_dense<Fx>(st_.grid(), st_.params()); });
  }

  void read_particles(Particles<double>& out) const override { st_.read_particles(out); }
  void read_grid(DenseGrid<double>& out) const override { st_.read_grid(out); }
  void write_grid(const DenseGrid<double>& in) override { st_.write_grid(in); }
  std::size_t state_bytes() const override { return st_.bytes(); }

 private:
  // Floats from the arena's first node to base node (i, j, k).
  static std::ptrdiff_t arena_offset(int i, int j, int k, const std::array<int, 3>& o) {
    return ((std::ptrdiff_t(i - o[0]) * kArena[1] + (j - o[1])) * kArena[2] + (k - o[2])) * 4;
  }

  void p2g_block(std::uint32_t b, float* arena) const {
    const Particles<float>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const std::uint32_t end = st_.end_particle(b);
    if constexpr (Batched) {
      const StepConstants<F8> k(st_.params());
      for (std::uint32_t i = st_.first_particle(b); i < end; i += 8) {
        const int m = int(std::min<std::uint32_t>(8, end - i));
        Batch8 bt;
        bt.fill_p2g<S>(load_particles8(ps, i, lane_mask(m)), k);
        for (int l = 0; l < m; ++l)
          Kernel::template p2g<S>(BatchLane{bt, l}, arena + arena_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o));
      }
    } else {
      const StepConstants<float> k(st_.params());
      for (std::uint32_t i = st_.first_particle(b); i < end; ++i) {
        const ParticleState<float> p = load_particle(ps, i);
        const Stencil<float, 2> s = stencil_at<2>(p.x, k.inv_dx);
        const P2GTerms<float> t = p2g_terms<S>(p, k);
        const AxisTables<2> tab(s, k.dx, k.inv_dx);
        Kernel::template p2g<S>(ScalarFactors<2>{s, tab, &t, p.mass}, arena + arena_offset(s.base[0], s.base[1], s.base[2], o));
      }
    }
  }

  void g2p_block(std::uint32_t b, const float* arena) {
    Particles<float>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const std::uint32_t end = st_.end_particle(b);
    if constexpr (Batched) {
      const StepConstants<F8> k(st_.params());
      for (std::uint32_t i = st_.first_particle(b); i < end; i += 8) {
        const int m = int(std::min<std::uint32_t>(8, end - i));
        const __m256i mask = lane_mask(m);
        ParticleState<F8> p = load_particles8(ps, i, mask);
        Batch8 bt;
        bt.fill<S>(p, k);
        alignas(32) float sums[21][8];  // v (3), B (9), G (9), row-major, per lane
        for (int l = 0; l < m; ++l) {
          float v[3];
          Mat3<float> B, G;
          unpack(Kernel::template g2p<S>(BatchLane{bt, l}, arena + arena_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o)),
                 v, B, G);
          for (int r = 0; r < 3; ++r) {
            sums[r][l] = v[r];
            for (int c = 0; c < 3; ++c) {
              sums[3 + 3 * r + c][l] = B(r, c);
              sums[12 + 3 * r + c][l] = G(r, c);
            }
          }
        }
        for (int e = 0; e < 21; ++e)
          for (int l = m; l < 8; ++l) sums[e][l] = 0.0f;
        F8 v8[3];
        Mat3<F8> B8, G8;
        for (int r = 0; r < 3; ++r) {
          v8[r] = _mm256_load_ps(sums[r]);
          for (int c = 0; c < 3; ++c) {
            B8(r, c) = _mm256_load_ps(sums[3 + 3 * r + c]);
            G8(r, c) = _mm256_load_ps(sums[12 + 3 * r + c]);
          }
        }
        g2p_finish<S>(p, k, v8, B8, G8);
        store_particles8(ps, i, mask, p);
      }
    } else {
      const StepConstants<float> k(st_.params());
      for (std::uint32_t i = st_.first_particle(b); i < end; ++i) {
        ParticleState<float> p = load_particle(ps, i);
        const Stencil<float, 2> s = stencil_at<2>(p.x, k.inv_dx);
        const AxisTables<2> tab(s, k.dx, k.inv_dx);
        float v[3];
        Mat3<float> B, G;
        unpack(Kernel::template g2p<S>(ScalarFactors<2>{s, tab}, arena + arena_offset(s.base[0], s.base[1], s.base[2], o)), v, B, G);
        g2p_finish<S>(p, k, v, B, G);
        store_particle(ps, i, p);
      }
    }
  }
  BlockedState st_;
};

}  // namespace MPM_TARGET_NS
}  // namespace mpm
