// The fused step of the blocked MLS variant (avx2-mls-fused; docs/design.md §4, "fused"):
// G2P of step n and P2G of step n+1 in one pass per block, as GPU codes fuse them (G2P2G),
// so that each particle's state is loaded and stored once per step instead of loaded
// twice and stored once.
//
// For each parity colour, in parallel over its blocks (blocked.hpp):
//   1. load the block's 6 x 6 x 10-node arena of grid n (velocities, after the grid update);
//   2. for each batch of eight particles: G2P (avx2-mls's run-batched gathers, the F update,
//      the advection: x, v, C, F, jp stored), then, from the same registers, the P2G of step
//      n+1 at the new positions (stress from the new F, the affine momentum, the mass) into
//      a second arena for grid n+1;
//   3. add that arena to grid n+1.
// Then grid n+1 becomes the grid, and the bins are updated by the next sort (only the
// particles that changed block move). p2g() of step n+1 then has nothing left to do.
//
// The second arena has a halo of kHalo = 1 node on every side (8 x 8 x 12 nodes, 12 KiB):
// the particles of a block have their base nodes inside it before G2P, and after it each
// may have moved into the next block, up to one cell away, and still scatter into this
// block's arena. One cell per step is the CFL bound itself (|v| dt <= dx), which every
// scene of the suite keeps (the steady setup moves 0.25 cells, the falling one at most 1.2
// at its last step). The arenas of one colour stay disjoint with the halo (8 <= 2 x 4 nodes,
// 12 <= 2 x 8), so the colouring needs no change. A particle that moves further is caught,
// never dropped: its lanes are left out of the batch's scatter and recorded; after the
// colours, the recorded particles scatter one at a time straight into the grid, in block
// order (serial, so the result does not depend on the thread count), and rebin_stats()
// counts them (RebinStats::halo_escapes).
//
// The result is avx2-mls's step to rounding: the same kernels on the same values; only the
// grouping of the P2G sums differs (by the block a particle left instead of the block it
// entered), so the grid differs in the last bits of its sums. One more difference, for
// sand: its P2G stress comes from the SVD that G2P's return mapping took of the same F
// (SandMaterial::tau_after), instead of a second SVD of the projected F, so one 3x3 SVD a
// particle and step is saved; the stress agrees to the SVD's rounding. The first P2G after set_up
// (and after write_grid) is a pass of its own, through the same scatter.
#pragma once

#include "mpm/layouts/blocked_transfer.hpp"

#include <stdexcept>
#include <utility>

namespace mpm {
MPM_TARGET_BEGIN

inline constexpr int kHalo = 1;
inline constexpr std::array<int, 3> kHaloArena = {kArena[0] + 2 * kHalo, kArena[1] + 2 * kHalo, kArena[2] + 2 * kHalo};
inline constexpr int kHaloValues = kHaloArena[0] * kHaloArena[1] * kHaloArena[2] * 4;
static_assert(kHaloArena[0] <= 2 * kBlock[0] && kHaloArena[1] <= 2 * kBlock[1] && kHaloArena[2] <= 2 * kBlock[2],
              "the halo arenas of blocks of one parity colour must not overlap");

// Prefetch: ask for the particle fields' next lines kPrefetch particles ahead (see block()).
template <int MinRun, bool Prefetch = false>
class FusedTransfer final : public Transfer {
  using Unfused = BlockedTransfer<Scheme::mls, Run8ArenaKernel<MinRun>, true>;  // its G2P gathers
  static constexpr Scheme S = Scheme::mls;

 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override {
    st_.set_up(params, initial);
    next_.allocate(st_.grid().lo(), st_.grid().n());
    primed_ = false;
    escapes_ = 0;
    time_ = 0.0;
  }
  void sort() override { st_.sort(); }
  bool has_sort() const override { return true; }
  bool fused_p2g() const override { return true; }
  const RebinStats* rebin_stats() const override {
    stats_ = st_.stats();
    stats_.halo_escapes = escapes_;
    return &stats_;
  }

  // The P2G of this step is in the grid already when the last g2p() scattered it.
  void p2g() override {
    st_.sort();
    if (primed_) {
      primed_ = false;
      return;
    }
    pass<false>();
  }

  void grid_update() override {
    update_grid(st_.grid(), st_.params(), time_, &paths_, &bodies_);
    time_ += st_.params().dt;
  }

  // G2P of this step, and the P2G of the next into the other grid.
  void g2p() override {
    st_.sort();  // a no-op after p2g; bins the particles when a test calls g2p alone
    pass<true>();
    st_.mark_moved();
    primed_ = true;
  }

  void read_particles(Particles<double>& out) const override { st_.read_particles(out); }
  // After a g2p(): the next step's P2G grid (momentum, mass), as after that step's p2g().
  void read_grid(DenseGrid<double>& out) const override { st_.read_grid(out); }
  void write_grid(const DenseGrid<double>& in) override {
    st_.write_grid(in);
    primed_ = false;
  }
  std::size_t state_bytes() const override { return st_.bytes() + next_.bytes(); }
  // P2G moves nothing of its own (its scatter is in G2P's pass); G2P moves the particle
  // state once (26 fields read, 24 written), reads grid n's nodes with mass, and clears
  // and accumulates grid n+1.
  Traffic traffic() const override {
    Traffic t = st_.traffic();
    t.g2p.per_grid_node += t.p2g.per_grid_node;
    t.g2p.per_mass_node += t.p2g.per_mass_node;
    t.p2g = {};
    return t;
  }

 private:
  static constexpr std::uint32_t kPrefetch = 64;
  // Values from the halo arena's first node (block origin - kHalo) to node (i, j, k).
  static std::ptrdiff_t halo_offset(int i, int j, int k, const std::array<int, 3>& o) {
    return ((std::ptrdiff_t(i - o[0] + kHalo) * kHaloArena[1] + (j - o[1] + kHalo)) * kHaloArena[2] + (k - o[2] + kHalo)) * 4;
  }

  // One pass over the colours: with Gather, G2P of every particle and then its P2G into
  // grid n+1; without, the P2G of the particles as they are (the first step). Either
  // writes grid n+1 into next_, which then becomes the grid.
  template <bool Gather>
  void pass() {
    next_.clear();
    with_model(st_.params().material.model, [&]<Model Md>() {
      const auto active = st_.active_blocks();
      std::uint32_t last = 0;
      for (std::uint32_t b : active) last = std::max(last, b);
      if (escaped_.size() <= last) escaped_.resize(last + 1);
      for (int c = 0; c < 8; ++c)
        BlockedState::for_each_block(st_.colour(c), [&](std::uint32_t b) {
          alignas(64) float halo[kHaloValues] = {};
          block<Md, Gather>(b, halo);
          add_halo(b, halo);
        });
      scatter_escaped<Md>();
    });
    std::swap(st_.grid(), next_);
  }

  template <Model Md, bool Gather>
  void block(std::uint32_t b, float* halo) {
    Particles<float>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const std::uint32_t end = st_.end_particle(b);
    const StepConstants<F8, 2, Md> k(st_.params());
    alignas(64) float arena[kArenaValues];
    if constexpr (Gather) st_.load_arena(b, arena);
    std::vector<std::uint32_t>& out = escaped_[b];
    const std::uint32_t first = st_.first_particle(b);
    for (std::uint32_t i = first; i < end; i += 8) {
      if constexpr (Prefetch) {
        // The pass visits the blocks colour by colour, and those of a colour are not adjacent
        // in memory, so the hardware prefetcher starts over at every block (as in
        // blocked16_transfer.hpp, where P2G does the same): the next lines of every field,
        // once per 64-byte line.
        if (((i - first) & 15) == 0)
          for (int f = 0; f < (k.plastic ? kNumFields : kCsvFields); ++f)
            _mm_prefetch(reinterpret_cast<const char*>(ps.field(f) + i + kPrefetch), _MM_HINT_T0);
      }
      const int m = int(std::min<std::uint32_t>(8, end - i));
      const __m256i mask = lane_mask(m);
      ParticleState<F8> p = load_particles8<k.plastic>(ps, i, mask);
      Batch8 bt;
      [[maybe_unused]] Mat3<F8> tau;  // sand: the stress of the projected F, from the projection's SVD
      constexpr bool kReuse = Gather && carries_stress(Md);
      if constexpr (Gather) {
        bt.fill<S>(p, k);
        F8 vs[3];
        Mat3<F8> Bs;
        Unfused::g2p_runs(bt, m, arena, o, vs, Bs);
        if constexpr (kReuse) {
          // Drucker-Prager's return mapping takes the SVD of F; the next P2G's stress needs
          // the SVD of the projected F, which that one gives (SandMaterial::tau_after).
          g2p_finish<S, false>(p, k, vs, Bs, Mat3<F8>::zero());
          tau = project_with_stress<Md>(k.mat, p.F, p.jp);
        } else {
          g2p_finish<S>(p, k, vs, Bs, Mat3<F8>::zero());
        }
        store_particles8<k.plastic>(ps, i, mask, p);
      }
      // The next step's P2G from the registers: the lanes whose new base node lies in the
      // halo arena; the others are recorded for scatter_escaped.
      bt.fill<S>(p, k);
      unsigned lanes = (1u << m) - 1;
      for (int l = 0; l < m; ++l)
        for (int a = 0; a < 3; ++a) {
          const int d = bt.base[a][l] - o[a];
          if (d < -kHalo || d > kBlock[a] - 1 + kHalo) {
            lanes &= ~(1u << l);
            out.push_back(i + std::uint32_t(l));
            break;
          }
        }
      const P2GTerms<F8> t = [&] {
        if constexpr (kReuse)
          return p2g_terms_from<S>(p, k, tau);
        else
          return p2g_terms<S>(p, k);
      }();
      scatter(p, t, bt, lanes, halo, o);
    }
  }

  // P2G of the lanes of a batch into the halo arena: the runs of lanes that share a base
  // node through the SoA loops (at least MinRun lanes), the others one by one (node4), as
  // avx2-mls's p2g_runs on its own arena.
  [[gnu::always_inline]] static void scatter(const ParticleState<F8>& p, const P2GTerms<F8>& t, Batch8& bt, unsigned lanes,
                                             float* halo, const std::array<int, 3>& o) {
    bool filled = false;  // bt's per-lane registers (only the node4 path reads them)
    for (unsigned todo = lanes; todo != 0;) {
      const int l = std::countr_zero(todo);
      const unsigned run = same_base(bt, l) & todo;
      todo &= ~run;
      if (std::popcount(run) >= MinRun) {
        p2g_run8<kHaloArena[1], kHaloArena[2]>(bt, t, p.mass, lane_select(run),
                                               halo + halo_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o));
        continue;
      }
      if (!filled) {
        bt.fill_lanes<S>(t, p.mass);
        filled = true;
      }
      for (unsigned g = run; g != 0; g &= g - 1) {
        const int q = std::countr_zero(g);
        p2g_node4<S, true>(BatchLane{bt, q}, ArenaNodes<kHaloArena[1], kHaloArena[2]>{
                                                 halo + halo_offset(bt.base[0][q], bt.base[1][q], bt.base[2][q], o)});
      }
    }
  }

  // grid n+1 += the halo arena, clipped to the grid (the halo's nodes below its first node
  // and past its last get nothing from particles inside the grid).
  void add_halo(std::uint32_t b, const float* halo) {
    const auto o = st_.block_origin(b);
    const auto lo = next_.lo();
    const auto n = next_.n();
    int from[3], to[3];
    for (int a = 0; a < 3; ++a) {
      from[a] = std::max(0, lo[a] - (o[a] - kHalo));
      to[a] = std::min(kHaloArena[a], lo[a] + n[a] - (o[a] - kHalo));
    }
    for (int i = from[0]; i < to[0]; ++i)
      for (int j = from[1]; j < to[1]; ++j) {
        float* dst = next_.node(next_.id(o[0] - kHalo + i, o[1] - kHalo + j, o[2] - kHalo + from[2]));
        const float* src = halo + ((i * kHaloArena[1] + j) * kHaloArena[2] + from[2]) * 4;
        for (int e = 0; e < (to[2] - from[2]) * 4; ++e) dst[e] += src[e];
      }
  }

  // The particles that moved past the halo, one at a time into grid n+1, in block order.
  template <Model Md>
  void scatter_escaped() {
    const StepConstants<float, 2, Md> k(st_.params());
    const Particles<float>& ps = st_.particles();
    const auto lo = next_.lo();
    const auto n = next_.n();
    const std::ptrdiff_t sx = 4 * std::ptrdiff_t(n[1]) * n[2], sy = 4 * std::ptrdiff_t(n[2]);
    for (int c = 0; c < 8; ++c)
      for (std::uint32_t b : st_.colour(c)) {
        for (std::uint32_t i : escaped_[b]) {
          const ParticleState<float> p = load_particle<k.plastic>(ps, i);
          const Stencil<float, 2> s = stencil_at<2>(p.x, k.inv_dx);
          for (int a = 0; a < 3; ++a)
            if (s.base[a] < lo[a] || s.base[a] + 2 >= lo[a] + n[a])
              throw std::runtime_error("avx2-mls-fused: a particle left the grid (its stencil reaches past the domain's nodes)");
          const P2GTerms<float> t = p2g_terms<S>(p, k);
          const AxisTables<2> tab(s, k.dx, k.inv_dx);
          p2g_node4<S, true>(ScalarFactors<2>{s, tab, &t, p.mass},
                             DenseNodes{next_.node(next_.id(s.base[0], s.base[1], s.base[2])), sx, sy});
        }
        escapes_ += escaped_[b].size();
        escaped_[b].clear();
      }
  }

  BlockedState st_;
  DenseGrid<float> next_;  // grid n+1 while a pass scatters into it
  bool primed_ = false;    // the grid holds this step's P2G (the last g2p scattered it)
  std::vector<std::vector<std::uint32_t>> escaped_;  // per block: the slots that moved past the halo
  std::uint64_t escapes_ = 0;
  mutable RebinStats stats_;
};

MPM_TARGET_END
}  // namespace mpm
