// A variant body for the blocked variants: BlockedStateT's bins and arenas (blocked.hpp),
// and a node kernel that works on an arena with compile-time strides. P2G processes the
// blocks of each parity colour in parallel (TBB), so no two threads write one node; G2P
// only reads the grid and runs over all blocks in parallel.
//
// T is the storage type of particles, grid and arenas: float, or double (the -f64
// variants). Batched = true computes everything per particle (stencil, stress, affine
// factors, the F update and the stores) for a batch of particles at once, eight with F8
// (simd_f8.hpp) in float, four with D4 (simd_d4.hpp) in double, and runs the node kernel
// per particle on those factors; false does it one particle at a time (float only).
//
// Kernel provides, for the factors of one particle (simd_node4.hpp: ScalarFactors,
// BatchLane, BatchLane4) and an arena pointer at the particle's base node:
//   template <Scheme S, class Factors> static void p2g(const Factors&, T* base);
//   template <Scheme S, class Factors> static G2PSumsT<T> g2p(const Factors&, const T* base);
// A kernel with min_run (Run8ArenaKernel, float batches only) also provides p2g_run / g2p_run
// for the lanes of a batch that share a base node (simd_run8.hpp); p2g_runs / g2p_runs below
// split each batch into such runs.
#pragma once

#include "mpm/target.hpp"

#include <bit>
#include <type_traits>

#include "mpm/layouts/blocked.hpp"
#include "mpm/physics/grid_update.hpp"
#include "mpm/layouts/scalar_dense.hpp"
#include "mpm/simd/simd_d4.hpp"
#include "mpm/simd/simd_f8_ops.hpp"
#include "mpm/simd/simd_run8.hpp"
#include "mpm/simd/simd_d4_ops.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// The AVX2 node-as-one-register kernels of simd_node4.hpp on a 6 x 6 x 10 arena of T
// (a node is an __m128 in float, an __m256d in double).
template <bool Unroll>
struct Node4ArenaKernel {
  template <class T>
  using Nodes = ArenaNodes<kArena[1], kArena[2], T>;
  template <Scheme S, class Factors, class T>
  static void p2g(const Factors& f, T* base) {
    p2g_node4<S, Unroll>(f, Nodes<T>{base});
  }
  template <Scheme S, class Factors, class T>
  static G2PSumsT<T> g2p(const Factors& f, const T* base) {
    return g2p_node4<S, Unroll>(f, Nodes<T>{const_cast<T*>(base)});
  }
};

// The run-batched kernels of simd_run8.hpp (float, MLS; avx2-mls): the lanes of an F8 batch
// that share a base node (a run) go through the SoA node loops together; the lanes of runs
// shorter than MinRun take Node4ArenaKernel's per-particle loops.
// Prefetch: P2G asks for the particle fields' next lines kP2GPrefetch particles ahead
// (BlockedTransfer::p2g_block). P2G visits the blocks colour by colour, and blocks of one
// colour are not adjacent in memory, so the hardware prefetcher starts over at every block
// (as in the fused pass, fused_transfer.hpp, where the same request paid).
template <int MinRun, bool Prefetch = false>
struct Run8ArenaKernel : Node4ArenaKernel<true> {
  static constexpr int min_run = MinRun;
  static constexpr bool prefetch = Prefetch;
  template <Scheme S>
  [[gnu::always_inline]] static void p2g_run(const Batch8& bt, const P2GTerms<F8>& t, F8 mass, __m256 sel, float* base) {
    static_assert(S == Scheme::mls, "the run-batched loops are MLS only");
    p2g_run8<kArena[1], kArena[2]>(bt, t, mass, sel, base);
  }
  template <Scheme S>
  [[gnu::always_inline]] static void g2p_run(const Batch8& bt, const float* base, F8 v[3], Mat3<F8>& B) {
    static_assert(S == Scheme::mls, "the run-batched loops are MLS only");
    g2p_run8<kArena[1], kArena[2]>(bt, base, v, B);
  }
};

template <class Kernel>
concept RunKernel = requires { Kernel::min_run; };
template <class Kernel>
concept PrefetchingKernel = requires { Kernel::prefetch; } && Kernel::prefetch;
inline constexpr std::uint32_t kP2GPrefetch = 64;  // particles ahead: 4 lines of each field

// The batch of a storage type: its SIMD number type V (width particles per register), the
// factors' layout for the node loops (Batch, Lane) and the masked particle loads and stores.
template <class T>
struct BatchOf;

template <>
struct BatchOf<float> {
  static constexpr int width = 8;
  using V = F8;
  using Batch = Batch8;
  using Lane = BatchLane;
  [[gnu::always_inline]] static __m256i mask(int m) { return lane_mask(m); }
  template <bool Plastic, bool WithF = true>
  [[gnu::always_inline]] static ParticleState<F8> load(const Particles<float>& ps, std::size_t i, __m256i mask) {
    return load_particles8<Plastic, WithF>(ps, i, mask);
  }
  [[gnu::always_inline]] static F8 load1(const float* p, __m256i mask) { return load8(p, mask); }
  [[gnu::always_inline]] static void store1(float* p, __m256i mask, F8 x) { store8(p, mask, x); }
  template <bool Plastic>
  [[gnu::always_inline]] static void store(Particles<float>& ps, std::size_t i, __m256i mask, const ParticleState<F8>& p) {
    store_particles8<Plastic>(ps, i, mask, p);
  }
  [[gnu::always_inline]] static F8 load_aligned(const float* p) { return _mm256_load_ps(p); }
};

template <>
struct BatchOf<double> {
  static constexpr int width = 4;
  using V = D4;
  using Batch = Batch4;
  using Lane = BatchLane4;
  [[gnu::always_inline]] static __m256i mask(int m) { return lane_mask4(m); }
  template <bool Plastic, bool WithF = true>
  [[gnu::always_inline]] static ParticleState<D4> load(const Particles<double>& ps, std::size_t i, __m256i mask) {
    return load_particles4<Plastic, WithF>(ps, i, mask);
  }
  [[gnu::always_inline]] static D4 load1(const double* p, __m256i mask) { return load4(p, mask); }
  [[gnu::always_inline]] static void store1(double* p, __m256i mask, D4 x) { store4(p, mask, x); }
  template <bool Plastic>
  [[gnu::always_inline]] static void store(Particles<double>& ps, std::size_t i, __m256i mask, const ParticleState<D4>& p) {
    store_particles4<Plastic>(ps, i, mask, p);
  }
  [[gnu::always_inline]] static D4 load_aligned(const double* p) { return _mm256_load_pd(p); }
};

template <Scheme S, class Kernel, bool Batched, class T = float, Rebin R = Rebin::incremental>
class BlockedTransfer final : public Transfer {
  static_assert(Batched || std::is_same_v<T, float>, "the one-particle-at-a-time path (ScalarFactors) is float only");
  using BT = BatchOf<T>;
  using V = typename BT::V;
  static constexpr int kWidth = BT::width;
  static constexpr bool kRuns = RunKernel<Kernel>;
  static_assert(!kRuns || (Batched && std::is_same_v<T, float>), "run batches are F8 batches");
  // The batched paths carry the stress of a model that carries_stress (sand) from G2P to the
  // next P2G (kTau, particles.hpp): G2P's return mapping has the SVD the stress needs, so P2G
  // reads 6 values instead of taking a second SVD (and 3 logs) of F. Beside it, that SVD's V
  // (kVq), from which the next G2P's SVD starts.
  static constexpr bool kCarry = Batched;
  template <Model Md>
  static constexpr bool carried = kCarry && carries_stress(Md);

 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override {
    st_.set_up(params, initial, kCarry);
    time_ = 0.0;
    if (st_.carrying()) {
      // The first P2G's stress, of the initial F, as a P2G without the carried stress computes it.
      with_model(params.material.model, [&]<Model Md>() {
        if constexpr (carried<Md>)
          BlockedStateT<T>::for_each_block(st_.active_blocks(), [&](std::uint32_t b) {
            Particles<T>& ps = st_.particles();
            const StepConstants<V, 2, Md> k(st_.params());
            for (std::uint32_t i = st_.first_particle(b), end = st_.end_particle(b); i < end; i += kWidth) {
              const __m256i mask = BT::mask(int(std::min<std::uint32_t>(kWidth, end - i)));
              const ParticleState<V> p = BT::template load<k.plastic>(ps, i, mask);
              store_carried_tau(ps, kirchhoff<Md>(k.mat, p.F, p.jp), [&](T* f, V x) { BT::store1(f + i, mask, x); });
            }
          });
      });
    }
  }
  void sort() override { st_.sort(); }
  bool has_sort() const override { return true; }
  const RebinStats* rebin_stats() const override { return &st_.stats(); }

  void p2g() override {
    st_.sort();  // a no-op when the particles are binned already (bench and step() sort first)
    st_.grid().clear();
    const bool cpic = cpic_prepare(true);
    with_model(st_.params().material.model, [&]<Model Md>() {
      for (int c = 0; c < 8; ++c)
        BlockedStateT<T>::for_each_block(st_.colour(c), [&](std::uint32_t b) {
          alignas(64) T arena[kArenaValues] = {};
          if (cpic && cpic_mask_[b] != 0)
            cpic_p2g_block<Md>(b, arena);
          else
            p2g_block<Md>(b, arena);
          st_.add_arena(b, arena);
        });
    });
    if (cpic) cpic_finish(false);
  }

  void g2p() override {
    st_.sort();  // a no-op after p2g; bins the particles when a test calls g2p alone
    const bool cpic = cpic_prepare(false);
    with_model(st_.params().material.model, [&]<Model Md>() {
      BlockedStateT<T>::for_each_block(st_.active_blocks(), [&](std::uint32_t b) {
        alignas(64) T arena[kArenaValues];
        st_.load_arena(b, arena);
        if (cpic && cpic_mask_[b] != 0)
          cpic_g2p_block<Md>(b, arena);
        else
          g2p_block<Md>(b, arena);
      });
    });
    if (cpic) cpic_finish(true);
    st_.mark_moved();
  }

  void grid_update() override {
    update_grid(st_.grid(), st_.params(), time_, &paths_, &bodies_, true);
    time_ += st_.params().dt;
  }
  const CpicStats* cpic_stats() const override { return &cpic_stats_; }

  void read_particles(Particles<double>& out) const override { st_.read_particles(out); }
  void read_grid(DenseGrid<double>& out) const override { st_.read_grid(out); }
  void write_grid(const DenseGrid<double>& in) override { st_.write_grid(in); }
  std::size_t state_bytes() const override { return st_.bytes(); }
  Traffic traffic() const override { return st_.traffic(); }

 private:
  // Values from the arena's first node to base node (i, j, k).
  static std::ptrdiff_t arena_offset(int i, int j, int k, const std::array<int, 3>& o) {
    return ((std::ptrdiff_t(i - o[0]) * kArena[1] + (j - o[1])) * kArena[2] + (k - o[2])) * 4;
  }

  // CPIC (physics/cpic.hpp), block by block: a block whose arena a cpic surface's band may
  // reach runs its particles one at a time through cpic_p2g_particle / cpic_g2p_sums (in T,
  // scalar), every other block the variant's own kernels. The impulses are summed per block,
  // then over the blocks in the active list's order, in double: the same bits at any thread
  // count. Before P2G (p2g: true) the colours of the step's start and the block choice; before
  // G2P the bodies' velocities after the grid update (and everything, for a G2P alone).
  bool cpic_prepare(bool p2g) {
    const SimParams& prm = st_.params();
    if (!scene_has_cpic(prm)) return false;
    if (p2g || !cpic_ready_) {
      if (p2g) bodies_.ensure(prm.effects.colliders, time_);
      cpic_ = cpic_at<T, 2>(prm, time_, &bodies_);
      cpic_ready_ = p2g;
      const auto active = st_.active_blocks();
      std::uint32_t top = 0;
      for (std::uint32_t b : active) top = std::max(top, b + 1);
      cpic_mask_.assign(top, 0u);
      cpic_slot_.assign(top, -1);
      cpic_blocks_.clear();
      for (std::uint32_t b : active) {
        const auto o = st_.block_origin(b);
        double lo[3], hi[3];
        for (int a = 0; a < 3; ++a) {
          lo[a] = o[a] * prm.dx;
          hi[a] = (o[a] + kArena[a] - 1) * prm.dx;
        }
        if (const std::uint32_t m = cpic_mask_near_box(cpic_, lo, hi)) {
          cpic_mask_[b] = m;
          cpic_slot_[b] = std::int32_t(cpic_blocks_.size());
          cpic_blocks_.push_back(b);
        }
      }
      cpic_stats_ = CpicStats{"blocks", active.size(), cpic_blocks_.size(), 0};
      // P2G writes it for every particle of a CPIC block, which G2P alone reads; a G2P
      // without its P2G (tests) presses nothing.
      if (p2g)
        cpic_press_.resize(st_.particles().size());
      else
        cpic_press_.assign(st_.particles().size(), CpicPress<T>{});
    }
    if (!p2g) cpic_refresh_velocities(cpic_, prm, time_, &bodies_);
    cpic_imp_.assign(cpic_blocks_.size(), CpicImpulses{});
    return true;
  }
  void cpic_finish(bool g2p) {
    CpicImpulses sum;
    for (const CpicImpulses& imp : cpic_imp_) sum.add(imp);
    cpic_stats_.pairs = g2p ? cpic_stats_.pairs + sum.pairs : sum.pairs;
    cpic_kick(cpic_, sum, &bodies_);
    if (g2p) cpic_ready_ = false;
  }

  template <Model Md>
  void cpic_p2g_block(std::uint32_t b, T* arena) {
    const Particles<T>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const StepConstants<T, 2, Md> k(st_.params());
    CpicImpulses& imp = cpic_imp_[std::size_t(cpic_slot_[b])];
    auto scatter = [&](int gi, int gj, int gk, const T dmv[3], T dm) {
      T* node = arena + arena_offset(gi, gj, gk, o);
      node[0] += dmv[0];
      node[1] += dmv[1];
      node[2] += dmv[2];
      node[3] += dm;
    };
    for (std::uint32_t i = st_.first_particle(b), end = st_.end_particle(b); i < end; ++i) {
      const auto at = [i](const T* f) { return f[i]; };
      if constexpr (carried<Md>) {  // the stress G2P left, and no F or jp
        const ParticleState<T> p = load_state<T, false, false>(ps, at);
        cpic_press_[i] = cpic_p2g_particle<S, 2>(p, p2g_terms_from<S>(p, k, load_carried_tau<T>(ps, at)), k, cpic_, cpic_mask_[b],
                                                 imp, scatter);
      } else {
        const ParticleState<T> p = load_particle<k.plastic>(ps, i);
        cpic_press_[i] = cpic_p2g_particle<S, 2>(p, p2g_terms<S>(p, k), k, cpic_, cpic_mask_[b], imp, scatter);
      }
    }
  }

  template <Model Md>
  void cpic_g2p_block(std::uint32_t b, const T* arena) {
    Particles<T>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const StepConstants<T, 2, Md> k(st_.params());
    CpicImpulses& imp = cpic_imp_[std::size_t(cpic_slot_[b])];
    auto gather = [&](int gi, int gj, int gk) { return arena + arena_offset(gi, gj, gk, o); };
    for (std::uint32_t i = st_.first_particle(b), end = st_.end_particle(b); i < end; ++i) {
      ParticleState<T> p = load_particle<k.plastic>(ps, i);
      T v[3];
      Mat3<T> B, G;
      cpic_g2p_sums<S, 2>(p, k, cpic_, cpic_mask_[b], imp, gather, v, B, G, cpic_press_[i]);
      if constexpr (carried<Md>) {
        g2p_finish<S, false>(p, k, v, B, G);
        T q[kNumVq];
        for (int e = 0; e < kNumVq; ++e) q[e] = ps.field(kVq + e)[i];
        const Mat3<T> tau = project_with_stress<Md>(k.mat, p.F, p.jp, q);
        for (int e = 0; e < kNumVq; ++e) ps.field(kVq + e)[i] = q[e];
        store_carried_tau(ps, tau, [i](T* f, T x) { f[i] = x; });
      } else {
        g2p_finish<S>(p, k, v, B, G);
      }
      store_particle<k.plastic>(ps, i, p);
    }
  }

  template <Model Md>
  void p2g_block(std::uint32_t b, T* arena) const {
    const Particles<T>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const std::uint32_t end = st_.end_particle(b);
    if constexpr (Batched) {
      const StepConstants<V, 2, Md> k(st_.params());
      const std::uint32_t first = st_.first_particle(b);
      for (std::uint32_t i = first; i < end; i += kWidth) {
        if constexpr (PrefetchingKernel<Kernel>) {
          if (((i - first) & 15) == 0) prefetch_p2g<Md>(ps, i + kP2GPrefetch);  // once per 64-byte line
        }
        const int m = int(std::min<std::uint32_t>(kWidth, end - i));
        const __m256i mask = BT::mask(m);
        ParticleState<V> p;
        P2GTerms<V> t;
        if constexpr (carried<Md>) {  // the stress G2P left, and no F or jp
          p = BT::template load<false, false>(ps, i, mask);
          t = p2g_terms_from<S>(p, k, load_carried_tau<V>(ps, [&](const T* f) { return BT::load1(f + i, mask); }));
        } else {
          p = BT::template load<k.plastic>(ps, i, mask);
          t = p2g_terms<S>(p, k);
        }
        typename BT::Batch bt;
        if constexpr (kRuns) {
          p2g_runs(p, t, k, bt, m, arena, o);
          continue;
        }
        bt.template fill_p2g<S>(p, k, t);
        for (int l = 0; l < m; ++l)
          Kernel::template p2g<S>(typename BT::Lane{bt, l}, arena + arena_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o));
      }
    } else {
      const StepConstants<float, 2, Md> k(st_.params());
      for (std::uint32_t i = st_.first_particle(b); i < end; ++i) {
        const ParticleState<float> p = load_particle<k.plastic>(ps, i);
        const Stencil<float, 2> s = stencil_at<2>(p.x, k.inv_dx);
        const P2GTerms<float> t = p2g_terms<S>(p, k);
        const AxisTables<2> tab(s, k.dx, k.inv_dx);
        Kernel::template p2g<S>(ScalarFactors<2>{s, tab, &t, p.mass}, arena + arena_offset(s.base[0], s.base[1], s.base[2], o));
      }
    }
  }

  template <Model Md>
  void g2p_block(std::uint32_t b, const T* arena) {
    Particles<T>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const std::uint32_t end = st_.end_particle(b);
    if constexpr (Batched) {
      const StepConstants<V, 2, Md> k(st_.params());
      for (std::uint32_t i = st_.first_particle(b); i < end; i += kWidth) {
        const int m = int(std::min<std::uint32_t>(kWidth, end - i));
        const __m256i mask = BT::mask(m);
        ParticleState<V> p = BT::template load<k.plastic>(ps, i, mask);
        typename BT::Batch bt;
        bt.template fill<S>(p, k);
        if constexpr (kRuns) {
          F8 vs[3];
          Mat3<F8> Bs;
          g2p_runs(bt, m, arena, o, vs, Bs);
          finish<Md>(p, k, vs, Bs, Mat3<F8>::zero(), ps, i, mask);
        } else if constexpr (std::is_same_v<T, double>) {
          // One G2PSumsD per lane, transposed in registers (simd_d4.hpp).
          G2PSumsD lanes[4];
          for (int l = 0; l < 4; ++l)
            lanes[l] = l < m ? Kernel::template g2p<S>(typename BT::Lane{bt, l},
                                                       arena + arena_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o))
                             : G2PSumsD{};
          D4 vs[3];
          Mat3<D4> Bs, Gs;
          gather_sums4(lanes, vs, Bs, Gs);
          finish<Md>(p, k, vs, Bs, Gs, ps, i, mask);
        } else {
          alignas(32) T sums[21][kWidth];  // v (3), B (9), G (9), row-major, per lane
          for (int l = 0; l < m; ++l) {
            T v[3];
            Mat3<T> B, G;
            unpack(Kernel::template g2p<S>(typename BT::Lane{bt, l},
                                           arena + arena_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o)),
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
            for (int l = m; l < kWidth; ++l) sums[e][l] = T(0);
          V vs[3];
          Mat3<V> Bs, Gs;
          for (int r = 0; r < 3; ++r) {
            vs[r] = BT::load_aligned(sums[r]);
            for (int c = 0; c < 3; ++c) {
              Bs(r, c) = BT::load_aligned(sums[3 + 3 * r + c]);
              Gs(r, c) = BT::load_aligned(sums[12 + 3 * r + c]);
            }
          }
          finish<Md>(p, k, vs, Bs, Gs, ps, i, mask);
        }
        BT::template store<k.plastic>(ps, i, mask, p);
      }
    } else {
      const StepConstants<float, 2, Md> k(st_.params());
      for (std::uint32_t i = st_.first_particle(b); i < end; ++i) {
        ParticleState<float> p = load_particle<k.plastic>(ps, i);
        const Stencil<float, 2> s = stencil_at<2>(p.x, k.inv_dx);
        const AxisTables<2> tab(s, k.dx, k.inv_dx);
        float v[3];
        Mat3<float> B, G;
        unpack(Kernel::template g2p<S>(ScalarFactors<2>{s, tab}, arena + arena_offset(s.base[0], s.base[1], s.base[2], o)), v, B, G);
        g2p_finish<S>(p, k, v, B, G);
        store_particle<k.plastic>(ps, i, p);
      }
    }
  }
  // The lines of the fields P2G reads, at particle i (past a block's end: the next block's,
  // or free slots; a prefetch never faults). Plain loops: written with a lambda per line,
  // gcc 12 emitted no prefetch at all (check with objdump -d | grep prefetcht0).
  template <Model Md>
  [[gnu::always_inline]] static void prefetch_p2g(const Particles<T>& ps, std::uint32_t i) {
    // x, v, C, mass, volume; then F (and jp), or the carried stress instead.
    constexpr int kState[] = {kX, kX + 1, kX + 2, kV, kV + 1, kV + 2, kC, kC + 1, kC + 2, kC + 3, kC + 4, kC + 5, kC + 6, kC + 7,
                              kC + 8, kMass, kVolume};
    for (int f : kState) _mm_prefetch(reinterpret_cast<const char*>(ps.field(f) + i), _MM_HINT_T0);
    if constexpr (carried<Md>) {
      for (int f = kTau; f < kTau + kNumTau; ++f) _mm_prefetch(reinterpret_cast<const char*>(ps.field(f) + i), _MM_HINT_T0);
    } else {
      for (int f = kF; f < kF + 9; ++f) _mm_prefetch(reinterpret_cast<const char*>(ps.field(f) + i), _MM_HINT_T0);
      if constexpr (is_plastic(Md)) _mm_prefetch(reinterpret_cast<const char*>(ps.jp() + i), _MM_HINT_T0);
    }
  }

  // The end of a batch's G2P (g2p_finish), and for a carried stress, the projection that
  // gives it and its store.
  template <Model Md, class K>
  [[gnu::always_inline]] static void finish(ParticleState<V>& p, const K& k, const V vs[3], const Mat3<V>& Bs, const Mat3<V>& Gs,
                                            Particles<T>& ps, std::size_t i, __m256i mask) {
    if constexpr (carried<Md>) {
      g2p_finish<S, false>(p, k, vs, Bs, Gs);
      // The return mapping's SVD warm-started from the last one's V (kVq), which it updates.
      V q[kNumVq];
      for (int e = 0; e < kNumVq; ++e) q[e] = BT::load1(ps.field(kVq + e) + i, mask);
      const Mat3<V> tau = project_with_stress<Md>(k.mat, p.F, p.jp, q);
      for (int e = 0; e < kNumVq; ++e) BT::store1(ps.field(kVq + e) + i, mask, q[e]);
      store_carried_tau(ps, tau, [&](T* f, V x) { BT::store1(f + i, mask, x); });
    } else {
      g2p_finish<S>(p, k, vs, Bs, Gs);
    }
  }

  // P2G of one F8 batch by runs: each group of lanes with one base node goes through the
  // SoA loops if it has at least Kernel::min_run lanes, else lane by lane through node4.
  template <class K>
  [[gnu::always_inline]] static void p2g_runs(const ParticleState<F8>& p, const P2GTerms<F8>& t, const K& k, Batch8& bt, int m,
                                              float* arena, const std::array<int, 3>& o) {
    bt.template fill<S>(p, k);
    bool lanes = false;  // bt's per-lane registers filled (only the node4 fallback reads them)
    for (unsigned todo = (1u << m) - 1; todo != 0;) {
      const int l = std::countr_zero(todo);
      const unsigned run = same_base(bt, l) & todo;
      todo &= ~run;
      if (std::popcount(run) >= Kernel::min_run) {
        Kernel::template p2g_run<S>(bt, t, p.mass, lane_select(run),
                                    arena + arena_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o));
        continue;
      }
      if (!lanes) {
        bt.template fill_lanes<S>(t, p.mass);
        lanes = true;
      }
      for (unsigned g = run; g != 0; g &= g - 1) {
        const int q = std::countr_zero(g);
        Kernel::template p2g<S>(BatchLane{bt, q}, arena + arena_offset(bt.base[0][q], bt.base[1][q], bt.base[2][q], o));
      }
    }
  }

 public:
  // G2P sums of one F8 batch by runs (as p2g_runs); v and B per lane, as g2p_finish takes them.
  // (Also the gathers of the fused variant, fused_transfer.hpp.)
  [[gnu::always_inline]] static void g2p_runs(const Batch8& bt, int m, const float* arena, const std::array<int, 3>& o,
                                              F8 vs[3], Mat3<F8>& Bs) {
    const unsigned all = (1u << m) - 1;
    const unsigned first = same_base(bt, 0) & all;
    if (first == all && std::popcount(all) >= Kernel::min_run) {  // one run: the common case after the sort
      Kernel::template g2p_run<S>(bt, arena + arena_offset(bt.base[0][0], bt.base[1][0], bt.base[2][0], o), vs, Bs);
      return;
    }
    for (int r = 0; r < 3; ++r) {
      vs[r] = F8(0.0f);
      for (int c = 0; c < 3; ++c) Bs(r, c) = F8(0.0f);
    }
    alignas(32) float sums[12][8] = {};  // v (3), B (9, row-major) of the lanes done one at a time
    unsigned single = 0;
    for (unsigned todo = all; todo != 0;) {
      const int l = std::countr_zero(todo);
      const unsigned run = same_base(bt, l) & todo;
      todo &= ~run;
      if (std::popcount(run) >= Kernel::min_run) {
        F8 rv[3];
        Mat3<F8> rB;
        Kernel::template g2p_run<S>(bt, arena + arena_offset(bt.base[0][l], bt.base[1][l], bt.base[2][l], o), rv, rB);
        const __m256 sel = lane_select(run);
        for (int r = 0; r < 3; ++r) {
          vs[r] = _mm256_blendv_ps(vs[r].v, rv[r].v, sel);
          for (int c = 0; c < 3; ++c) Bs(r, c) = _mm256_blendv_ps(Bs(r, c).v, rB(r, c).v, sel);
        }
        continue;
      }
      single |= run;
      for (unsigned g = run; g != 0; g &= g - 1) {
        const int q = std::countr_zero(g);
        float v[3];
        Mat3<float> B, G;
        unpack(Kernel::template g2p<S>(BatchLane{bt, q}, arena + arena_offset(bt.base[0][q], bt.base[1][q], bt.base[2][q], o)),
               v, B, G);
        for (int r = 0; r < 3; ++r) {
          sums[r][q] = v[r];
          for (int c = 0; c < 3; ++c) sums[3 + 3 * r + c][q] = B(r, c);
        }
      }
    }
    if (single != 0) {
      const __m256 sel = lane_select(single);
      for (int r = 0; r < 3; ++r) {
        vs[r] = _mm256_blendv_ps(vs[r].v, _mm256_load_ps(sums[r]), sel);
        for (int c = 0; c < 3; ++c) Bs(r, c) = _mm256_blendv_ps(Bs(r, c).v, _mm256_load_ps(sums[3 + 3 * r + c]), sel);
      }
    }
  }

 private:
  BlockedStateT<T> st_{R};
  CpicSet<T> cpic_;
  bool cpic_ready_ = false;
  CpicStats cpic_stats_{"blocks", 0, 0, 0};
  std::vector<std::uint32_t> cpic_mask_;  // per block id: the cpic surfaces its arena may meet (0: the plain path)
  std::vector<std::int32_t> cpic_slot_;   // per block id: its place in cpic_blocks_, or -1
  std::vector<std::uint32_t> cpic_blocks_;
  std::vector<CpicImpulses> cpic_imp_;    // per block of cpic_blocks_
  std::vector<CpicPress<T>> cpic_press_;  // per slot, from P2G to G2P (the blocks' on the path)
};

MPM_TARGET_END
}  // namespace mpm
