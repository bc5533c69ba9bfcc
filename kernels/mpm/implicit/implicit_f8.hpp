// ImplicitOps (ops.hpp) in float, eight particles at a time with F8 (simd_f8.hpp), for
// AVX2 + FMA files (variants/implicit_avx2_mls.cpp, registered for avx2-mls).
//
// The per-particle physics is the same generic code as the reference's
// (physics/implicit/implicit_kernels.hpp, stress_derivative.hpp) instantiated on F8: the
// stencil, the gather of B = sum N u d^T, the moved F, the material's P or dP (the SVD of
// corotated on eight lanes at once), the stress factor K, the scatter of N K d.
// Layout: begin_step sorts the particles by their stencil's base node (grid order, z
// fastest), so that the eight particles of a batch share most of their nodes; every node
// is 4 floats (x, y, z, pad), so that a lane's node update is one 128-bit add; the 27 slots
// of a batch's eight lanes are kept as [27][8] int32 for AVX2 gathers. One extra slot
// (index na) takes the writes of a partial batch's empty lanes. Serial (one thread), like
// the reference; not binned into 4x4x8 blocks (avx2-mls's explicit transfer is).
#pragma once

#include <immintrin.h>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <stdexcept>
#include <vector>

#include "mpm/implicit/ops.hpp"
#include "mpm/physics/implicit/implicit_kernels.hpp"
#include "mpm/physics/materials/model.hpp"
#include "mpm/simd/simd_f8_ops.hpp"

namespace mpm {
inline namespace MPM_TARGET_NS {

class ImplicitF8 final : public ImplicitOps {
  static constexpr int kOrder = 2;
  static constexpr int kNodes = 27;

 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override {
    params_ = params;
    particles_.assign_from(initial);
    order_.resize(initial.size());
    std::iota(order_.begin(), order_.end(), std::size_t(0));
    const NodeRange r = domain_nodes(params.domain, params.dx);
    for (int a = 0; a < 3; ++a) {
      lo_[a] = r.lo[a] - kGridPadding;
      n_[a] = r.hi[a] - r.lo[a] + 1 + 2 * kGridPadding;
    }
    map_.assign(std::size_t(n_[0]) * n_[1] * n_[2], -1);
  }

  std::size_t begin_step() override {
    const std::size_t np = particles_.size();
    const float inv_dx = float(params_.inv_dx());
    // Sort by base node.
    std::vector<std::int64_t> key(np);
    for (std::size_t p = 0; p < np; ++p) {
      const float x[3] = {particles_.x(0)[p], particles_.x(1)[p], particles_.x(2)[p]};
      const Stencil<float, kOrder> s = stencil_at<kOrder>(x, inv_dx);
      key[p] = id(s.base[0], s.base[1], s.base[2]);
    }
    std::vector<std::size_t> perm(np);
    std::iota(perm.begin(), perm.end(), std::size_t(0));
    std::stable_sort(perm.begin(), perm.end(), [&](std::size_t a, std::size_t b) { return key[a] < key[b]; });
    if (!std::is_sorted(key.begin(), key.end())) {
      Particles<float> sorted(np);
      for (int f = 0; f < kNumFields; ++f)
        for (std::size_t p = 0; p < np; ++p) sorted.field(f)[p] = particles_.field(f)[perm[p]];
      std::swap(particles_, sorted);
      std::vector<std::size_t> o(np);
      for (std::size_t p = 0; p < np; ++p) o[p] = order_[perm[p]];
      order_.swap(o);
    }
    // Active nodes, numbered in grid order.
    for (std::int32_t s : active_) map_[std::size_t(s)] = -1;
    active_.clear();
    std::vector<std::int64_t> ids(np * kNodes);
    for (std::size_t p = 0; p < np; ++p) {
      const float x[3] = {particles_.x(0)[p], particles_.x(1)[p], particles_.x(2)[p]};
      const Stencil<float, kOrder> s = stencil_at<kOrder>(x, inv_dx);
      int q = 0;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
          for (int c = 0; c < 3; ++c) {
            const std::int64_t nid = id(s.base[0] + a, s.base[1] + b, s.base[2] + c);
            ids[p * kNodes + q++] = nid;
            if (map_[std::size_t(nid)] == -1) {
              map_[std::size_t(nid)] = -2;
              active_.push_back(std::int32_t(nid));
            }
          }
    }
    std::sort(active_.begin(), active_.end());
    for (std::size_t s = 0; s < active_.size(); ++s) map_[std::size_t(active_[s])] = std::int32_t(s);
    const std::size_t na = active_.size();
    batches_ = (np + 7) / 8;
    slots_.assign(batches_ * kNodes * 8, std::int32_t(na));  // empty lanes: the extra slot
    for (std::size_t p = 0; p < np; ++p)
      for (int q = 0; q < kNodes; ++q) slots_[((p / 8) * kNodes + q) * 8 + p % 8] = map_[std::size_t(ids[p * kNodes + q])];
    // Mass and momentum (P2G without stress), in float like avx2-mls.
    std::vector<float> mv(4 * (na + 1), 0.0f);
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<float, kOrder, Md> k(params_);
      for (std::size_t p = 0; p < np; ++p) {
        const ParticleState<float> ps = load_state<float>(particles_, [p](const float* f) { return f[p]; });
        const Stencil<float, kOrder> s = stencil_at<kOrder>(ps.x, k.inv_dx);
        int q = 0;
        for_each_node<false, true>(s, k, [&](const StencilNode<float>& n) {
          float* o = &mv[4 * std::size_t(slots_[((p / 8) * kNodes + q++) * 8 + p % 8])];
          for (int r = 0; r < 3; ++r)
            o[r] += n.N * (ps.mass * ps.v[r] +
                           ps.mass * (ps.C(r, 0) * n.dpos[0] + ps.C(r, 1) * n.dpos[1] + ps.C(r, 2) * n.dpos[2]));
          o[3] += n.N * ps.mass;
        });
      }
    });
    mass_.assign(na, 0.0);
    vstar_.assign(3 * na, 0.0);
    for (std::size_t a = 0; a < na; ++a) {
      const float m = mv[4 * a + 3];
      mass_[a] = m;
      for (int r = 0; r < 3; ++r)
        vstar_[3 * a + r] = m > 0 ? double(mv[4 * a + r] / m) + params_.dt * params_.gravity[r] : 0.0;
    }
    na_ = na;
    return na;
  }

  std::span<const double> node_mass() const override { return mass_; }
  std::span<const double> node_velocity() const override { return vstar_; }
  std::array<int, 3> node_index(std::size_t slot) const override {
    std::int64_t nid = active_[slot];
    std::array<int, 3> ijk;
    ijk[2] = int(nid % n_[2]) + lo_[2];
    nid /= n_[2];
    ijk[1] = int(nid % n_[1]) + lo_[1];
    ijk[0] = int(nid / n_[1]) + lo_[0];
    return ijk;
  }
  std::size_t particles() const override { return particles_.size(); }
  double epsilon() const override { return double(std::numeric_limits<float>::epsilon()); }

  double force(std::span<const double> v, std::span<double> f) override {
    double energy = 0;
    to_node4(v);
    with_model(params_.material.model, [&]<Model Md>() {
      if constexpr (has_stress_derivative(Md)) {
        const StepConstants<F8, kOrder, Md> k(params_);
        auto* pts = points<Md>();
        for (std::size_t b = 0; b < batches_; ++b) {
          Batch in = load_batch(b, k);
          const F8 e = force_particle(in.s, in.F, in.volume, k, pts[b], gatherer(b), scatterer(b));
          alignas(32) float el[8];
          _mm256_store_ps(el, e.v);
          for (int l = 0; l < in.m; ++l) energy += el[l];
        }
      } else {
        throw_no_derivative();
      }
    });
    from_node4(f);
    return energy;
  }

  void hessian_action(std::span<const double> du, std::span<double> out) override {
    to_node4(du);
    with_model(params_.material.model, [&]<Model Md>() {
      if constexpr (has_stress_derivative(Md)) {
        const StepConstants<F8, kOrder, Md> k(params_);
        const auto* pts = points<Md>();
        for (std::size_t b = 0; b < batches_; ++b) {
          Batch in = load_batch(b, k);
          hessian_particle(in.s, in.F, in.volume, k, pts[b], gatherer(b), scatterer(b));
        }
      } else {
        throw_no_derivative();
      }
    });
    from_node4(out);
  }

  void diagonal(std::span<double> d) override {
    out4_.assign(4 * (na_ + 1), 0.0f);
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<F8, kOrder, Md> k(params_);
      F8 mu, lambda;
      diagonal_lame<Md>(k.mat, mu, lambda);
      for (std::size_t b = 0; b < batches_; ++b) {
        Batch in = load_batch(b, k);
        diagonal_particle(in.s, in.F, in.volume, k, mu, lambda, scatterer(b));
      }
    });
    from_node4(d);
  }

  void finish_step(std::span<const double> v) override {
    to_node4(v);
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<F8, kOrder, Md> k(params_);
      const std::size_t np = particles_.size();
      for (std::size_t b = 0; b < batches_; ++b) {
        const int m = int(std::min<std::size_t>(8, np - 8 * b));
        const __m256i mask = lane_mask(m);
        ParticleState<F8> ps = load_particles8(particles_, 8 * b, mask);
        auto gather = gatherer(b);
        g2p_implicit(ps, k, gather);
        store_particles8(particles_, 8 * b, mask, ps);
      }
    });
  }

  void read_particles(Particles<double>& out) const override {
    const std::size_t np = particles_.size();
    out.resize(np);
    for (int f = 0; f < kNumFields; ++f)
      for (std::size_t p = 0; p < np; ++p) out.field(f)[order_[p]] = particles_.field(f)[p];
  }

 private:
  struct Batch {
    Stencil<F8, kOrder> s;
    Mat3<F8> F;
    F8 volume;
    int m;
  };
  template <Model Md>
  Batch load_batch(std::size_t b, const StepConstants<F8, kOrder, Md>& k) const {
    Batch in;
    const std::size_t i = 8 * b;
    in.m = int(std::min<std::size_t>(8, particles_.size() - i));
    const __m256i mask = lane_mask(in.m);
    const F8 x[3] = {load8(particles_.x(0) + i, mask), load8(particles_.x(1) + i, mask), load8(particles_.x(2) + i, mask)};
    in.s = stencil_at<kOrder>(x, k.inv_dx);
    const F8 one(1.0f);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const F8 f = load8(particles_.F(r, c) + i, mask);
        in.F(r, c) = r == c ? F8(_mm256_blendv_ps(one.v, f.v, _mm256_castsi256_ps(mask))) : f;  // empty lanes: F = I
      }
    in.volume = load8(particles_.volume() + i, mask);
    return in;
  }
  // Gathers the 3 components of lane l's node q from in4_ (4 floats a node).
  auto gatherer(std::size_t b) {
    return [this, q = 0, b, buf = std::array<F8, 3>{}](const ImplicitNode<F8>&) mutable -> const F8* {
      const __m256i idx = _mm256_slli_epi32(
          _mm256_loadu_si256(reinterpret_cast<const __m256i*>(&slots_[(b * kNodes + std::size_t(q++)) * 8])), 2);
      buf[0] = _mm256_i32gather_ps(in4_.data(), idx, 4);
      buf[1] = _mm256_i32gather_ps(in4_.data() + 1, idx, 4);
      buf[2] = _mm256_i32gather_ps(in4_.data() + 2, idx, 4);
      return buf.data();
    };
  }
  // Adds each lane's 3 values to its node in out4_.
  auto scatterer(std::size_t b) {
    return [this, q = 0, b](const ImplicitNode<F8>&, const F8 val[3]) mutable {
      alignas(32) float t[3][8];
      _mm256_store_ps(t[0], val[0].v);
      _mm256_store_ps(t[1], val[1].v);
      _mm256_store_ps(t[2], val[2].v);
      const std::int32_t* sl = &slots_[(b * kNodes + std::size_t(q++)) * 8];
      for (int l = 0; l < 8; ++l) {
        float* o = &out4_[4 * std::size_t(sl[l])];
        _mm_storeu_ps(o, _mm_add_ps(_mm_loadu_ps(o), _mm_setr_ps(t[0][l], t[1][l], t[2][l], 0.0f)));
      }
    };
  }
  void to_node4(std::span<const double> a) {
    in4_.assign(4 * (na_ + 1), 0.0f);
    out4_.assign(4 * (na_ + 1), 0.0f);
    for (std::size_t s = 0; s < na_; ++s)
      for (int r = 0; r < 3; ++r) in4_[4 * s + r] = float(a[3 * s + r]);
  }
  void from_node4(std::span<double> a) const {
    for (std::size_t s = 0; s < na_; ++s)
      for (int r = 0; r < 3; ++r) a[3 * s + r] = out4_[4 * s + r];
  }
  template <Model Md>
  ElasticPoint<Md, F8>* points() {
    const std::size_t bytes = batches_ * sizeof(ElasticPoint<Md, F8>) + 32;
    if (points_.size() < bytes) points_.resize(bytes);
    auto addr = reinterpret_cast<std::uintptr_t>(points_.data());
    return reinterpret_cast<ElasticPoint<Md, F8>*>((addr + 31) & ~std::uintptr_t(31));
  }
  std::int64_t id(int i, int j, int k) const {
    return (std::int64_t(i - lo_[0]) * n_[1] + (j - lo_[1])) * n_[2] + (k - lo_[2]);
  }
  [[noreturn]] void throw_no_derivative() const {
    throw std::runtime_error(std::string("implicit: material model '") + std::string(to_string(params_.material.model)) +
                             "' has no stress differential; implicit models: " + kImplicitModels);
  }

  SimParams params_;
  Particles<float> particles_;
  std::vector<std::size_t> order_;  // sorted position -> input index
  std::array<int, 3> lo_{}, n_{};
  std::vector<std::int32_t> map_, active_;
  std::vector<std::int32_t> slots_;
  std::size_t batches_ = 0, na_ = 0;
  std::vector<double> mass_, vstar_;
  std::vector<float> in4_, out4_;
  std::vector<unsigned char> points_;
};

}  // namespace MPM_TARGET_NS
}  // namespace mpm
