// A blocked variant body (blocked.hpp's bins, arenas and parity colours, as
// blocked_transfer.hpp) whose node loops are vectorized across sixteen particles: the
// "run-batched" AVX-512 design of avx512-mls.
//
// Particles of a block are taken up to sixteen at a time (F16, simd_f16.hpp) as two
// halves of eight lanes; everything per particle (stencil, stress, affine factors, the F
// update) is computed for the batch at once, as BlockedTransfer does for eight. A half is a
// "run": particles that share one base node (floor(x / dx - 0.5)), at most eight, taken in
// order (next_batch: each half is the leading run from where the previous half ended, so a
// run of 8 fills a half and runs of other lengths still fill most of one). The 27 stencil
// nodes are then the same for all lanes of a half, and
//   P2G: for each node i, lane l computes its contribution N_i(x_l) (m v_l + A_l (x_i - x_l),
//        m_l) in SoA form (x, y, z, m: four __m512, one lane per particle), the four are
//        summed across the eight lanes of each half (a shuffle-and-add tree, 8 shuffles and
//        5 adds per node for both halves), and each half does one 128-bit read-modify-write
//        of its node: 27 x 2 node updates per batch instead of 27 per particle;
//   G2P: each node's velocity (one __m128 per half) is broadcast to the eight lanes of its
//        half (one insert and three permutes per node for both halves), and the sums
//        v_p = sum N_i v_i, B_p = sum N_i v_i (x_i - x_p)^T accumulate per lane, sixteen
//        particles per FMA.
// Where the runs are short (fewer than kMinRunLanes lanes in a batch: particles not ordered
// by base node within the block), the batch is the next sixteen particles and goes through
// simd_node4.hpp's one-particle-per-__m128 loops lane by lane (the avx2-mls kernel) from the
// same F16 factors; so the variant is correct for any particle order, and fast where
// particles sharing a base node are adjacent (a sort by base node within each block). Every
// batch's halves are checked against the stencil's own base nodes (runs()) before the
// run-batched loops are used.
//
// Schemes: those without a force term through gradN and with the affine term (MLS); the
// node loops below compute N (m v + A d, m) only.
#pragma once

#include "mpm/target.hpp"

#include <algorithm>
#include <cstdint>

#include "mpm/layouts/blocked.hpp"
#include "mpm/layouts/blocked_transfer.hpp"  // Node4ArenaKernel
#include "mpm/physics/grid_update.hpp"
#include "mpm/simd/simd_f16_ops.hpp"

namespace mpm {
MPM_TARGET_BEGIN

struct Run16Kernel {
  static constexpr int kRow = kArena[2] * 4;               // floats between (a, b) and (a, b + 1)
  static constexpr int kPlane = kArena[1] * kArena[2] * 4;  // floats between (a, b) and (a + 1, b)

  // Sums x, y, z, m (16 lanes each) over the lanes of each half: (x, y, z, m) of lanes 0..7
  // in h0, of lanes 8..15 in h1.
  [[gnu::always_inline]] static void reduce_halves(__m512 x, __m512 y, __m512 z, __m512 m, __m128& h0, __m128& h1) {
    // per 128-bit lane q (particles 4q..4q+3): (x0+x2, y0+y2, x1+x3, y1+y3), (z.., m..)
    const __m512 xy = _mm512_add_ps(_mm512_unpacklo_ps(x, y), _mm512_unpackhi_ps(x, y));
    const __m512 zm = _mm512_add_ps(_mm512_unpacklo_ps(z, m), _mm512_unpackhi_ps(z, m));
    // per 128-bit lane q: (x, y, z, m) summed over its four particles
    const __m512 s = _mm512_add_ps(_mm512_shuffle_ps(xy, zm, 0x44), _mm512_shuffle_ps(xy, zm, 0xEE));
    // 128-bit lanes (0 + 1, ., 2 + 3, .)
    const __m512 u = _mm512_add_ps(s, _mm512_shuffle_f32x4(s, s, _MM_SHUFFLE(2, 3, 0, 1)));
    h0 = _mm512_castps512_ps128(u);
    h1 = _mm512_extractf32x4_ps(u, 2);
  }

  // P2G of a batch whose two halves are runs with base nodes at n0 and n1 (arena pointers).
  [[gnu::always_inline]] static void p2g(const Batch16& f, float* n0, float* n1) {
    repeat_n<3, true>([&](auto a) MPM_INLINE_LAMBDA {
      F16 ta[3];
      for (int r = 0; r < 3; ++r) ta[r] = f.mv[r] + f.A[r][0] * f.d[0][a];
      repeat_n<3, true>([&](auto b) MPM_INLINE_LAMBDA {
        F16 tab[3];
        for (int r = 0; r < 3; ++r) tab[r] = ta[r] + f.A[r][1] * f.d[1][b];
        const F16 wab = f.w[0][a] * f.w[1][b];
        repeat_n<3, true>([&](auto c) MPM_INLINE_LAMBDA {
          const F16 N = wab * f.w[2][c];
          const F16 dz = f.d[2][c];
          const F16 x = N * (tab[0] + f.A[0][2] * dz), y = N * (tab[1] + f.A[1][2] * dz), z = N * (tab[2] + f.A[2][2] * dz);
          const F16 m = N * f.m;
          __m128 h0, h1;
          reduce_halves(x.v, y.v, z.v, m.v, h0, h1);
          constexpr int off = a * kPlane + b * kRow + c * 4;
          _mm_store_ps(n0 + off, _mm_add_ps(_mm_load_ps(n0 + off), h0));
          _mm_store_ps(n1 + off, _mm_add_ps(_mm_load_ps(n1 + off), h1));
        });
      });
    });
  }

  // G2P sums of a batch whose two halves are runs: v = sum N v_i, B(r, c) = sum N v_i,r d_c.
  [[gnu::always_inline]] static void g2p(const Batch16& f, const float* n0, const float* n1, F16 v[3], Mat3<F16>& B) {
    const __m512i ix = _mm512_setr_epi32(0, 0, 0, 0, 0, 0, 0, 0, 4, 4, 4, 4, 4, 4, 4, 4);
    const __m512i iy = _mm512_add_epi32(ix, _mm512_set1_epi32(1)), iz = _mm512_add_epi32(ix, _mm512_set1_epi32(2));
    F16 wd[3];
    for (int c = 0; c < 3; ++c) wd[c] = f.w[2][c] * f.d[2][c];
    F16 b0[3], b1[3], b2[3];
    for (int r = 0; r < 3; ++r) v[r] = b0[r] = b1[r] = b2[r] = F16(0.0f);
    repeat_n<3, true>([&](auto a) MPM_INLINE_LAMBDA {
      F16 sa[3] = {F16(0.0f), F16(0.0f), F16(0.0f)};
      repeat_n<3, true>([&](auto b) MPM_INLINE_LAMBDA {
        F16 u[3] = {F16(0.0f), F16(0.0f), F16(0.0f)}, y[3] = {u[0], u[0], u[0]};
        repeat_n<3, true>([&](auto c) MPM_INLINE_LAMBDA {
          constexpr int off = a * kPlane + b * kRow + c * 4;
          const __m512 nn = _mm512_insertf32x4(_mm512_castps128_ps512(_mm_load_ps(n0 + off)), _mm_load_ps(n1 + off), 1);
          const F16 vi[3] = {_mm512_permutexvar_ps(ix, nn), _mm512_permutexvar_ps(iy, nn), _mm512_permutexvar_ps(iz, nn)};
          for (int r = 0; r < 3; ++r) {
            u[r] = u[r] + vi[r] * f.w[2][c];
            y[r] = y[r] + vi[r] * wd[c];
          }
        });
        const F16 wab = f.w[0][a] * f.w[1][b];
        for (int r = 0; r < 3; ++r) {
          const F16 s = wab * u[r];
          sa[r] = sa[r] + s;
          b1[r] = b1[r] + s * f.d[1][b];
          b2[r] = b2[r] + wab * y[r];
        }
      });
      for (int r = 0; r < 3; ++r) {
        v[r] = v[r] + sa[r];
        b0[r] = b0[r] + sa[r] * f.d[0][a];
      }
    });
    for (int r = 0; r < 3; ++r) {
      B(r, 0) = b0[r];
      B(r, 1) = b1[r];
      B(r, 2) = b2[r];
    }
  }
};

// Prefetch: software prefetches of the particle fields kPrefetch particles ahead (see below).
template <Scheme S, bool Prefetch = true>
class Blocked16Transfer final : public Transfer {
  static_assert(S != Scheme::pic && !uses_grad_n(S), "the run-batched node loops compute N (m v + A d, m) only (MLS)");
  using Fallback = Node4ArenaKernel<true>;

 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override {
    st_.set_up(params, initial);
    time_ = 0.0;
  }
  void sort() override { st_.sort(); }
  bool has_sort() const override { return true; }
  const RebinStats* rebin_stats() const override { return &st_.stats(); }

  void p2g() override {
    st_.sort();  // a no-op when the particles are binned already (bench and step() sort first)
    st_.grid().clear();
    with_model(st_.params().material.model, [&]<Model Md>() {
      for (int c = 0; c < 8; ++c)
        BlockedState::for_each_block(st_.colour(c), [&](std::uint32_t b) {
          alignas(64) float arena[kArenaValues] = {};
          p2g_block<Md>(b, arena);
          st_.add_arena(b, arena);
        });
    });
  }

  void g2p() override {
    st_.sort();  // a no-op after p2g; bins the particles when a test calls g2p alone
    with_model(st_.params().material.model, [&]<Model Md>() {
      BlockedState::for_each_block(st_.active_blocks(), [&](std::uint32_t b) {
        alignas(64) float arena[kArenaValues];
        st_.load_arena(b, arena);
        g2p_block<Md>(b, arena);
      });
    });
    st_.mark_moved();
  }

  void grid_update() override {
    update_grid(st_.grid(), st_.params(), time_, &paths_, &bodies_);
    time_ += st_.params().dt;
  }

  void read_particles(Particles<double>& out) const override { st_.read_particles(out); }
  void read_grid(DenseGrid<double>& out) const override { st_.read_grid(out); }
  void write_grid(const DenseGrid<double>& in) override { st_.write_grid(in); }
  std::size_t state_bytes() const override { return st_.bytes(); }
  Traffic traffic() const override { return st_.traffic(); }

 private:
  // Floats from the arena's first node to base node (i, j, k).
  static std::ptrdiff_t arena_offset(int i, int j, int k, const std::array<int, 3>& o) {
    return ((std::ptrdiff_t(i - o[0]) * kArena[1] + (j - o[1])) * kArena[2] + (k - o[2])) * 4;
  }

  // The particle loop of a block is a memory stream over 26 fields (27 with jp); each
  // batch of 16 reads one 64-byte line of each. The hardware prefetcher starts over at every
  // block (the blocks of a colour are not adjacent in memory), so the next lines of every
  // field are asked for kPrefetch particles ahead.
  static constexpr std::uint32_t kPrefetch = 64;
  template <bool Plastic>
  [[gnu::always_inline]] static void prefetch(const Particles<float>& ps, std::uint32_t i) {
    if constexpr (Prefetch) {
      const int nf = Plastic ? kNumFields : kCsvFields;
      for (int f = 0; f < nf; ++f) _mm_prefetch(reinterpret_cast<const char*>(ps.field(f) + i + kPrefetch), _MM_HINT_T0);
    }
  }

  // The lanes of a batch: half 0 holds particles i .. i+m0-1 (lanes 0..m0-1), half 1
  // particles j .. j+m1-1 (lanes 8..8+m1-1); valid has those lanes' bits.
  struct Halves {
    std::uint32_t i, j;
    int m0, m1;
    __mmask16 valid;
  };

  // How many of the particles i .. i+avail-1 (avail <= 8) share particle i's base node
  // floor(x inv_dx - 0.5), computed as stencil_at does.
  [[gnu::always_inline]] static int run_length(const Particles<float>& ps, std::uint32_t i, int avail, __m256 inv_dx) {
    const __mmask8 in = __mmask8((1u << avail) - 1u);
    __mmask8 eq = 0xFF;
    for (int ax = 0; ax < 3; ++ax) {
      const __m256 X = __builtin_assoc_barrier(_mm256_mul_ps(_mm256_maskz_loadu_ps(in, ps.x(ax) + i), inv_dx));
      const __m256 base = _mm256_floor_ps(_mm256_sub_ps(X, _mm256_set1_ps(float(BSpline<2>::kBaseShift))));
      eq &= _mm256_cmp_ps_mask(base, _mm256_broadcastss_ps(_mm256_castps256_ps128(base)), _CMP_EQ_OQ);
    }
    return std::min(__builtin_ctz((~unsigned(eq) & 0xFFu) | 0x100u), avail);
  }

  // The next batch from particle i of a block ending at end. Run-aware: each half takes the
  // leading run (particles sharing a base node, at most 8) from where the previous half
  // ended, so that runs of any length (particles that moved off the lattice, block edges)
  // still fill halves. Where that gives fewer than kMinRunLanes lanes (particles not ordered
  // by base node), the batch is the next 16 particles, for the per-lane loops.
  static constexpr int kMinRunLanes = 6;
  [[gnu::always_inline]] static Halves next_batch(const Particles<float>& ps, std::uint32_t i, std::uint32_t end,
                                                  __m256 inv_dx) {
    const int left = int(std::min<std::uint32_t>(end - i, 16));
    int m0 = run_length(ps, i, std::min(left, 8), inv_dx);
    int m1 = left > m0 ? run_length(ps, i + m0, std::min(left - m0, 8), inv_dx) : 0;
    if (m0 + m1 < kMinRunLanes && m0 + m1 < left) {
      m0 = std::min(left, 8);
      m1 = left - m0;
    }
    return {i, i + std::uint32_t(m0), m0, m1, __mmask16(((1u << m0) - 1u) | (((1u << m1) - 1u) << 8))};
  }

  template <bool Plastic>
  [[gnu::always_inline]] static ParticleState<F16> load_halves(const Particles<float>& ps, const Halves& h) {
    return load_state<F16, Plastic>(ps, [&](const float* f) {
      const __m256 lo = _mm256_maskz_loadu_ps(__mmask8(h.valid), f + h.i);
      const __m256 hi = _mm256_maskz_loadu_ps(__mmask8(h.valid >> 8), f + h.j);
      return F16(_mm512_insertf32x8(_mm512_castps256_ps512(lo), hi, 1));
    });
  }
  template <bool Plastic>
  [[gnu::always_inline]] static void store_halves(Particles<float>& ps, const Halves& h, const ParticleState<F16>& p) {
    store_state<Plastic>(ps, p, [&](float* f, F16 v) {
      _mm256_mask_storeu_ps(f + h.i, __mmask8(h.valid), _mm512_castps512_ps256(v.v));
      _mm256_mask_storeu_ps(f + h.j, __mmask8(h.valid >> 8), _mm512_extractf32x8_ps(v.v, 1));
    });
  }

  // Whether each half of the batch is a run (its valid lanes share lane 0's / lane 8's base
  // node, from the stencil itself: the check that makes the run-batched loops safe whatever
  // next_batch chose); an empty half counts as one.
  [[gnu::always_inline]] static bool runs(const Batch16& f, __mmask16 valid) {
    const __m512i first = _mm512_setr_epi32(0, 0, 0, 0, 0, 0, 0, 0, 8, 8, 8, 8, 8, 8, 8, 8);
    __mmask16 same = 0xFFFF;
    for (int ax = 0; ax < 3; ++ax)
      same &= _mm512_cmpeq_epi32_mask(f.base[ax].v, _mm512_permutexvar_epi32(first, f.base[ax].v));
    return __mmask16(same | ~valid) == 0xFFFF;
  }

  // The arena pointers at the base nodes of the two halves (lane 0, lane 8); an empty
  // second half points at the first half's (it adds zeros there / is not stored).
  [[gnu::always_inline]] static void half_bases(const Batch16& f, const Halves& h, const std::array<int, 3>& o,
                                                float* arena, float*& n0, float*& n1) {
    int b0[3], b1[3];
    for (int ax = 0; ax < 3; ++ax) {
      b0[ax] = _mm_cvtsi128_si32(_mm512_castsi512_si128(f.base[ax].v));
      b1[ax] = _mm_cvtsi128_si32(_mm512_extracti32x4_epi32(f.base[ax].v, 2));
    }
    n0 = arena + arena_offset(b0[0], b0[1], b0[2], o);
    n1 = h.m1 > 0 ? arena + arena_offset(b1[0], b1[1], b1[2], o) : n0;
  }

  template <Model Md>
  void p2g_block(std::uint32_t b, float* arena) const {
    const Particles<float>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const std::uint32_t end = st_.end_particle(b);
    const StepConstants<F16, 2, Md> k(st_.params());
    const __m256 inv_dx = _mm256_set1_ps(k.inv_dx.v[0]);
    for (std::uint32_t i = st_.first_particle(b); i < end;) {
      const Halves h = next_batch(ps, i, end, inv_dx);
      i += std::uint32_t(h.m0 + h.m1);
      prefetch<k.plastic>(ps, h.i);
      Batch16 f;
      f.fill_p2g<S>(load_halves<k.plastic>(ps, h), k, h.valid);
      if (runs(f, h.valid)) {
        float *n0, *n1;
        half_bases(f, h, o, arena, n0, n1);
        Run16Kernel::p2g(f, n0, n1);
      } else {
        Batch16Lanes lanes;
        lanes.set<S>(f, true);
        for (int l = 0; l < 16; ++l)
          if (h.valid >> l & 1)
            Fallback::p2g<S>(BatchLane16{lanes, l},
                             arena + arena_offset(lanes.base[0][l], lanes.base[1][l], lanes.base[2][l], o));
      }
    }
  }

  template <Model Md>
  void g2p_block(std::uint32_t b, const float* arena) {
    Particles<float>& ps = st_.particles();
    const auto o = st_.block_origin(b);
    const std::uint32_t end = st_.end_particle(b);
    const StepConstants<F16, 2, Md> k(st_.params());
    const __m256 inv_dx = _mm256_set1_ps(k.inv_dx.v[0]);
    for (std::uint32_t i = st_.first_particle(b); i < end;) {
      const Halves h = next_batch(ps, i, end, inv_dx);
      i += std::uint32_t(h.m0 + h.m1);
      ParticleState<F16> p = load_halves<k.plastic>(ps, h);
      Batch16 f;
      f.fill<S>(p, k, h.valid);
      F16 vs[3];
      Mat3<F16> Bs, Gs;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) Gs(r, c) = F16(0.0f);
      if (runs(f, h.valid)) {
        float *n0, *n1;
        half_bases(f, h, o, const_cast<float*>(arena), n0, n1);
        Run16Kernel::g2p(f, n0, n1, vs, Bs);
      } else {
        Batch16Lanes lanes;
        lanes.set<S>(f, false);
        alignas(64) float sums[12][16] = {};  // v (3), B (9) row-major, per lane
        for (int l = 0; l < 16; ++l) {
          if (!(h.valid >> l & 1)) continue;
          float v[3];
          Mat3<float> B, G;
          unpack(Fallback::g2p<S>(BatchLane16{lanes, l},
                                  arena + arena_offset(lanes.base[0][l], lanes.base[1][l], lanes.base[2][l], o)),
                 v, B, G);
          for (int r = 0; r < 3; ++r) {
            sums[r][l] = v[r];
            for (int c = 0; c < 3; ++c) sums[3 + 3 * r + c][l] = B(r, c);
          }
        }
        for (int r = 0; r < 3; ++r) {
          vs[r] = _mm512_load_ps(sums[r]);
          for (int c = 0; c < 3; ++c) Bs(r, c) = _mm512_load_ps(sums[3 + 3 * r + c]);
        }
      }
      g2p_finish<S>(p, k, vs, Bs, Gs);
      store_halves<k.plastic>(ps, h, p);
    }
  }

  BlockedState st_;
};

MPM_TARGET_END
}  // namespace mpm
