// ImplicitOps (ops.hpp) in float, eight particles at a time with F8 (simd_f8.hpp), binned in
// 4 x 4 x 8-node blocks and threaded like avx2-mls, for AVX2 + FMA files
// (variants/implicit_avx2_mls.cpp, registered for avx2-mls).
//
// The per-particle physics is the same generic code as the reference's
// (physics/implicit/implicit_kernels.hpp, stress_derivative.hpp) instantiated on F8: the
// stencil, the gather of B = sum N u d^T, the moved F, the material's P or dP (the SVD of
// corotated on eight lanes at once), the stress factor K, the scatter of N K d.
//
// Layout and bookkeeping: ImplicitBlocked (implicit_blocked.hpp, baseline code): the
// particles in avx2-mls's bins, the active nodes, the solver's vectors in dense 4-float node
// arrays. Here: each block loads its 6 x 6 x 10-node arena of the input (in L1); its batches
// of 8 gather from it with AVX2 gathers at arena offsets and add their results into a zeroed
// output arena, which is then added to the output array. The 8 parity colours of blocks run
// one after another, the blocks of one colour in parallel (TBB): no two of them share a
// node, so there are no races and the sums are the same, bit for bit, on any number of
// threads. force()'s energy is summed per block, then over the blocks in a fixed order.
#pragma once

#include "mpm/target.hpp"

#include <immintrin.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "mpm/implicit/implicit_blocked.hpp"
#include "mpm/physics/implicit/implicit_kernels.hpp"
#include "mpm/physics/materials/model.hpp"
#include "mpm/simd/simd_f8_ops.hpp"

namespace mpm {
MPM_TARGET_BEGIN

namespace implicit_f8 {
// Arena node of stencil node q (a, b, c, c fastest) relative to the base node's.
constexpr std::array<int, 27> kOffset = [] {
  std::array<int, 27> o{};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int c = 0; c < 3; ++c) o[(a * 3 + b) * 3 + c] = arena_node(a, b, c);
  return o;
}();
}  // namespace implicit_f8

class ImplicitF8 final : public ImplicitBlocked {
  static constexpr int kOrder = 2;

 public:
  double epsilon() const override { return double(std::numeric_limits<float>::epsilon()); }

  double force(std::span<const double> v, std::span<double> f) override {
    to_node4(v);
    with_model(params_.material.model, [&]<Model Md>() {
      if constexpr (has_stress_derivative(Md)) {
        const StepConstants<F8, kOrder, Md> k(params_);
        auto* pts = points<Md>();
        scatter_pass(k, true, [&](std::uint32_t b, const Batch& in, std::size_t q, const float* ain, float* aout) {
          const F8 e = force_particle(in.s, in.F, in.volume, k, pts[q], gatherer(in, ain), scatterer(in, aout));
          alignas(32) float el[8];
          _mm256_store_ps(el, e.v);
          for (int l = 0; l < in.m; ++l) block_energy(b) += el[l];
        });
      } else {
        throw_no_derivative();
      }
    });
    from_node4(f);
    return total_energy();
  }

  void hessian_action(std::span<const double> du, std::span<double> out) override {
    to_node4(du);
    with_model(params_.material.model, [&]<Model Md>() {
      if constexpr (has_stress_derivative(Md)) {
        const StepConstants<F8, kOrder, Md> k(params_);
        const auto* pts = points<Md>();
        scatter_pass(k, true, [&](std::uint32_t, const Batch& in, std::size_t q, const float* ain, float* aout) {
          hessian_particle(in.s, in.F, in.volume, k, pts[q], gatherer(in, ain), scatterer(in, aout));
        });
      } else {
        throw_no_derivative();
      }
    });
    from_node4(out);
  }

  void diagonal(std::span<double> d) override { node_blocks<BlockPart::diagonal>(d); }
  void off_diagonal(std::span<double> o) override { node_blocks<BlockPart::off_diagonal>(o); }

  void finish_step(std::span<const double> v) override {
    to_node4(v);
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<F8, kOrder, Md> k(params_);
      Particles<float>& ps = st_.particles();
      BlockedState::for_each_block(st_.active_blocks(), [&](std::uint32_t b) {
        alignas(64) float ain[kArenaValues];
        st_.load_arena(b, in4(), ain);
        const auto o = st_.block_origin(b);
        for (std::uint32_t i = st_.first_particle(b); i < st_.end_particle(b); i += 8) {
          Batch in;
          in.m = int(std::min<std::uint32_t>(8, st_.end_particle(b) - i));
          const __m256i mask = lane_mask(in.m);
          ParticleState<F8> pp = load_particles8(ps, i, mask);
          place(in, stencil_at<kOrder>(pp.x, k.inv_dx), mask, o);
          g2p_implicit(pp, k, gatherer(in, ain));
          store_particles8(ps, i, mask, pp);
        }
      });
    });
    st_.mark_moved();
  }

 private:
  template <BlockPart Part>
  void node_blocks(std::span<double> d) {
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<F8, kOrder, Md> k(params_);
      F8 mu, lambda;
      diagonal_lame<Md>(k.mat, mu, lambda);
      scatter_pass(k, false, [&](std::uint32_t, const Batch& in, std::size_t, const float*, float* aout) {
        node_block_particle<Part>(in.s, in.F, in.volume, k, mu, lambda, scatterer(in, aout));
      });
    });
    from_node4(d);
  }

  struct Batch {
    Stencil<F8, kOrder> s;
    Mat3<F8> F;
    F8 volume;
    alignas(32) int base[8];  // each lane's base node in the block's arena (0 for empty lanes)
    bool run;                 // the occupied lanes share one base node (one_base)
    int m;
  };

  // The batch's stencil s, and from it each lane's base node in the arena of the block with
  // origin o (the empty lanes, mask off, read node 0 and write nothing) and whether it is a run.
  static void place(Batch& in, const Stencil<F8, kOrder>& s, __m256i mask, const std::array<int, 3>& o) {
    in.s = s;
    const __m256i a = arena_base(s, mask, o);
    _mm256_store_si256(reinterpret_cast<__m256i*>(in.base), a);
    in.run = one_base(a, mask);
  }
  static __m256i arena_base(const Stencil<F8, kOrder>& s, __m256i mask, const std::array<int, 3>& o) {
    const __m256i i = _mm256_sub_epi32(s.base[0].v, _mm256_set1_epi32(o[0]));
    const __m256i j = _mm256_sub_epi32(s.base[1].v, _mm256_set1_epi32(o[1]));
    const __m256i k = _mm256_sub_epi32(s.base[2].v, _mm256_set1_epi32(o[2]));
    const __m256i a = _mm256_add_epi32(
        _mm256_mullo_epi32(_mm256_add_epi32(_mm256_mullo_epi32(i, _mm256_set1_epi32(kArena[1])), j),
                           _mm256_set1_epi32(kArena[2])),
        k);
    return _mm256_and_si256(a, mask);
  }

  template <Model Md>
  Batch load_batch(std::uint32_t i, int m, const StepConstants<F8, kOrder, Md>& k, const std::array<int, 3>& o) const {
    const Particles<float>& ps = st_.particles();
    Batch in;
    in.m = m;
    const __m256i mask = lane_mask(m);
    const F8 x[3] = {load8(ps.x(0) + i, mask), load8(ps.x(1) + i, mask), load8(ps.x(2) + i, mask)};
    place(in, stencil_at<kOrder>(x, k.inv_dx), mask, o);
    const F8 one(1.0f);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const F8 f = load8(ps.F(r, c) + i, mask);
        in.F(r, c) = r == c ? F8(_mm256_blendv_ps(one.v, f.v, _mm256_castsi256_ps(mask))) : f;  // empty lanes: F = I
      }
    in.volume = load8(ps.volume() + i, mask);
    return in;
  }

  // For every block, one colour at a time, its colour's blocks in parallel: the arena of the
  // input (when `gather`), a zeroed output arena, per batch of 8
  // body(block, batch, batch number, input arena, output arena), then out4 += the output arena.
  template <Model Md, class Body>
  void scatter_pass(const StepConstants<F8, kOrder, Md>& k, bool gather, Body&& body) {
    for (int c = 0; c < 8; ++c)
      BlockedState::for_each_block(st_.colour(c), [&](std::uint32_t b) {
        alignas(64) float ain[kArenaValues];
        alignas(64) float aout[kArenaValues] = {};
        if (gather) st_.load_arena(b, in4(), ain);
        block_energy(b) = 0;
        const auto o = st_.block_origin(b);
        std::size_t q = first_batch(b);
        for (std::uint32_t i = st_.first_particle(b); i < st_.end_particle(b); i += 8, ++q) {
          const Batch in = load_batch(i, int(std::min<std::uint32_t>(8, st_.end_particle(b) - i)), k, o);
          body(b, in, q, ain, aout);
        }
        st_.add_arena(b, aout, out4());
      });
  }

  // Node values (x, y, z, pad) of lanes 0..7 as one F8 per component: 8 loads of 128 bits and
  // a 4 x 8 transpose.
  [[gnu::always_inline]] static void load_transposed(const float* arena, const int* base, int off, F8 out[3]) {
    __m256 r[4];
    for (int l = 0; l < 4; ++l)
      r[l] = _mm256_insertf128_ps(_mm256_castps128_ps256(_mm_load_ps(arena + 4 * (base[l] + off))),
                                  _mm_load_ps(arena + 4 * (base[l + 4] + off)), 1);
    const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
    const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
    out[0] = F8(_mm256_shuffle_ps(t0, t2, 0x44));
    out[1] = F8(_mm256_shuffle_ps(t0, t2, 0xEE));
    out[2] = F8(_mm256_shuffle_ps(t1, t3, 0x44));
  }

  // A batch whose occupied lanes share one base node (a run: 8 particles of a lattice cell,
  // binned together) reads and writes one node per stencil node for all its lanes.
  static bool one_base(__m256i base, __m256i mask) {
    const __m256i first = _mm256_permutevar8x32_epi32(base, _mm256_setzero_si256());
    const __m256i eq = _mm256_or_si256(_mm256_cmpeq_epi32(base, first), _mm256_xor_si256(mask, _mm256_set1_epi32(-1)));
    return _mm256_movemask_epi8(eq) == -1;
  }

  // Gathers the 3 components of each lane's node q from the arena (4 floats a node): for a
  // run, three broadcasts of its one node; otherwise 8 node loads and a transpose.
  static auto gatherer(const Batch& in, const float* arena) {
    return [arena, run = in.run, q = 0, base = in.base, buf = std::array<F8, 3>{}](
               const ImplicitNode<F8>&) mutable -> const F8* {
      const int off = implicit_f8::kOffset[q++];
      if (run) {
        const float* p = arena + 4 * (base[0] + off);
        for (int r = 0; r < 3; ++r) buf[r] = F8(_mm256_broadcast_ss(p + r));
      } else {
        load_transposed(arena, base, off, buf.data());
      }
      return buf.data();
    };
  }
  // Adds each occupied lane's 4 values (x, y, z, w) to its node at arena offset base[l] + off:
  // for a run, the sums over the lanes (empty lanes hold zeros) in one read-modify-write;
  // otherwise a 4 x 8 transpose into one __m128 per lane and a read-modify-write per lane, in
  // lane order (lanes may share a node).
  [[gnu::always_inline]] static void add_node4(float* arena, const int* base, bool run, int m, int off, __m256 x,
                                               __m256 y, __m256 z, __m256 w) {
    if (run) {
      const __m256 a = _mm256_hadd_ps(x, y);  // x01 x23 y01 y23 | x45 x67 y45 y67
      const __m256 b = _mm256_hadd_ps(z, w);
      const __m256 c = _mm256_hadd_ps(a, b);  // x0123 y0123 z0123 w0123 | x4567 ...
      const __m128 sum = _mm_add_ps(_mm256_castps256_ps128(c), _mm256_extractf128_ps(c, 1));
      float* o = arena + 4 * (base[0] + off);
      _mm_store_ps(o, _mm_add_ps(_mm_load_ps(o), sum));
      return;
    }
    const __m256 t0 = _mm256_unpacklo_ps(x, y), t1 = _mm256_unpackhi_ps(x, y);
    const __m256 t2 = _mm256_unpacklo_ps(z, w), t3 = _mm256_unpackhi_ps(z, w);
    const __m256 r[4] = {_mm256_shuffle_ps(t0, t2, 0x44), _mm256_shuffle_ps(t0, t2, 0xEE),
                         _mm256_shuffle_ps(t1, t3, 0x44), _mm256_shuffle_ps(t1, t3, 0xEE)};
    for (int l = 0; l < m; ++l) {
      const __m128 v = l < 4 ? _mm256_castps256_ps128(r[l]) : _mm256_extractf128_ps(r[l - 4], 1);
      float* o = arena + 4 * (base[l] + off);
      _mm_store_ps(o, _mm_add_ps(_mm_load_ps(o), v));
    }
  }

  // Adds each occupied lane's 3 values to its node q in the arena (add_node4 with w = 0).
  static auto scatterer(const Batch& in, float* arena) {
    return [arena, m = in.m, run = in.run, q = 0, base = in.base](const ImplicitNode<F8>&, const F8 val[3]) mutable {
      add_node4(arena, base, run, m, implicit_f8::kOffset[q++], val[0].v, val[1].v, val[2].v,
                _mm256_setzero_ps());
    };
  }

  // P2G of mass and momentum (no stress) for ImplicitBlocked::begin_step, 8 particles at a
  // time: node i receives N_i m_p (v_p + C_p d_i) and N_i m_p.
  void p2g_mass() override {
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<F8, kOrder, Md> k(params_);
      const Particles<float>& ps = st_.particles();
      for (int c = 0; c < 8; ++c)
        BlockedState::for_each_block(st_.colour(c), [&](std::uint32_t b) {
          alignas(64) float arena[kArenaValues] = {};
          const auto o = st_.block_origin(b);
          for (std::uint32_t i = st_.first_particle(b); i < st_.end_particle(b); i += 8) {
            Batch in;
            in.m = int(std::min<std::uint32_t>(8, st_.end_particle(b) - i));
            const __m256i mask = lane_mask(in.m);
            const ParticleState<F8> pp = load_particles8(ps, i, mask);
            place(in, stencil_at<kOrder>(pp.x, k.inv_dx), mask, o);
            int q = 0;
            for_each_implicit_node(in.s, k, [&](const ImplicitNode<F8>& n) {
              const F8 mN = n.N * pp.mass;
              F8 mv[3];
              for (int r = 0; r < 3; ++r)
                mv[r] = mN * (pp.v[r] + pp.C(r, 0) * n.dpos[0] + pp.C(r, 1) * n.dpos[1] + pp.C(r, 2) * n.dpos[2]);
              add_node4(arena, in.base, in.run, in.m, implicit_f8::kOffset[q++], mv[0].v, mv[1].v, mv[2].v, mN.v);
            });
          }
          st_.add_arena(b, arena);
        });
    });
  }

  template <Model Md>
  ElasticPoint<Md, F8>* points() {
    return static_cast<ElasticPoint<Md, F8>*>(batch_storage(sizeof(ElasticPoint<Md, F8>)));
  }
  [[noreturn]] void throw_no_derivative() const {
    throw std::runtime_error(std::string("implicit: material model '") + std::string(to_string(params_.material.model)) +
                             "' has no stress differential; implicit models: " + kImplicitModels);
  }

};

MPM_TARGET_END
}  // namespace mpm
