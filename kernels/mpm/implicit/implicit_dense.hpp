// ImplicitOps (ops.hpp) with particles as SoA in precision T, one particle at a time through
// the per-particle kernels of physics/implicit/implicit_kernels.hpp. T = double is the
// implicit reference (registered for ref-mls, variants/implicit_ref_mls.cpp).
//
// begin_step marks the nodes of every particle's stencil on a dense index box, numbers the
// ones with mass in grid order (the active nodes, "slots"), and keeps each particle's 27
// slots, so that force and hessian_action gather and scatter straight into the solver's
// vectors. The linearization of force() is kept per particle (ElasticPoint, the model's F
// factors) for the hessian_action calls that follow it.
#pragma once

#include "mpm/target.hpp"

#include <algorithm>
#include <cstdint>
#include <stdexcept>
#include <cstring>
#include <limits>
#include <vector>

#include "mpm/implicit/ops.hpp"
#include "mpm/physics/implicit/implicit_kernels.hpp"
#include "mpm/physics/materials/model.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <class T>
class ImplicitDense final : public ImplicitOps {
  static constexpr int kOrder = 2;
  static constexpr int kNodes = 27;

 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override {
    params_ = params;
    particles_.assign_from(initial);
    const NodeRange r = domain_nodes(params.domain, params.dx);
    for (int a = 0; a < 3; ++a) {
      lo_[a] = r.lo[a] - kGridPadding;
      n_[a] = r.hi[a] - r.lo[a] + 1 + 2 * kGridPadding;
    }
    map_.assign(std::size_t(n_[0]) * n_[1] * n_[2], -1);
  }

  std::size_t begin_step() override {
    const std::size_t np = particles_.size();
    slots_.resize(np * kNodes);
    // Mark, then number in grid order.
    for (std::int32_t s : active_) map_[std::size_t(s)] = -1;
    active_.clear();
    std::vector<std::int64_t> ids(np * kNodes);
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<T, kOrder, Md> k(params_);
      for (std::size_t p = 0; p < np; ++p) {
        T x[3] = {particles_.x(0)[p], particles_.x(1)[p], particles_.x(2)[p]};
        const Stencil<T, kOrder> s = stencil_at<kOrder>(x, k.inv_dx);
        int q = 0;
        for_each_node<false, false>(s, k, [&](const StencilNode<T>& n) {
          const std::int64_t id = this->id(n.i, n.j, n.k);
          ids[p * kNodes + q++] = id;
          if (map_[std::size_t(id)] == -1) {
            map_[std::size_t(id)] = -2;
            active_.push_back(std::int32_t(id));
          }
        });
      }
    });
    std::sort(active_.begin(), active_.end());
    for (std::size_t s = 0; s < active_.size(); ++s) map_[std::size_t(active_[s])] = std::int32_t(s);
    for (std::size_t q = 0; q < ids.size(); ++q) slots_[q] = map_[std::size_t(ids[q])];
    const std::size_t na = active_.size();
    mass_.assign(na, 0.0);
    vstar_.assign(3 * na, 0.0);
    std::vector<T> mv(3 * na, T(0)), m(na, T(0));
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<T, kOrder, Md> k(params_);
      for (std::size_t p = 0; p < np; ++p) {
        ParticleState<T> ps = load_state<T>(particles_, [p](const T* f) { return f[p]; });
        ps.F = Mat3<T>::identity();  // no stress: the momentum of P2G alone
        const Stencil<T, kOrder> s = stencil_at<kOrder>(ps.x, k.inv_dx);
        const std::int32_t* sl = &slots_[p * kNodes];
        int q = 0;
        for_each_node<false, true>(s, k, [&](const StencilNode<T>& n) {
          const std::size_t a = std::size_t(sl[q++]);
          for (int r = 0; r < 3; ++r)
            mv[3 * a + r] += n.N * (ps.mass * ps.v[r] + ps.mass * (ps.C(r, 0) * n.dpos[0] + ps.C(r, 1) * n.dpos[1] +
                                                                    ps.C(r, 2) * n.dpos[2]));
          m[a] += n.N * ps.mass;
        });
      }
    });
    for (std::size_t a = 0; a < na; ++a) {
      mass_[a] = double(m[a]);
      for (int r = 0; r < 3; ++r)
        vstar_[3 * a + r] = m[a] > T(0) ? double(mv[3 * a + r]) / double(m[a]) + params_.dt * params_.gravity[r] : 0.0;
    }
    return na;
  }

  std::span<const double> node_mass() const override { return mass_; }
  std::span<const double> node_velocity() const override { return vstar_; }
  std::array<int, 3> node_index(std::size_t slot) const override {
    std::int64_t id = active_[slot];
    std::array<int, 3> ijk;
    ijk[2] = int(id % n_[2]) + lo_[2];
    id /= n_[2];
    ijk[1] = int(id % n_[1]) + lo_[1];
    ijk[0] = int(id / n_[1]) + lo_[0];
    return ijk;
  }
  std::size_t particles() const override { return particles_.size(); }
  double epsilon() const override { return double(std::numeric_limits<T>::epsilon()); }

  double force(std::span<const double> v, std::span<double> f) override {
    double energy = 0;
    to_t(v, vin_);
    out_.assign(f.size(), T(0));
    with_model(params_.material.model, [&]<Model Md>() {
      if constexpr (has_stress_derivative(Md)) {
        const StepConstants<T, kOrder, Md> k(params_);
        auto* pts = points<Md>();
        for (std::size_t p = 0; p < particles_.size(); ++p)
          energy += double(force_particle(stencil(p, k), load_F(p), particles_.volume()[p], k, pts[p], gatherer(p),
                                          scatterer(p)));
      } else {
        throw_no_derivative();
      }
    });
    from_t(out_, f);
    return energy;
  }

  void hessian_action(std::span<const double> du, std::span<double> out) override {
    to_t(du, vin_);
    out_.assign(out.size(), T(0));
    with_model(params_.material.model, [&]<Model Md>() {
      if constexpr (has_stress_derivative(Md)) {
        const StepConstants<T, kOrder, Md> k(params_);
        const auto* pts = points<Md>();
        for (std::size_t p = 0; p < particles_.size(); ++p)
          hessian_particle(stencil(p, k), load_F(p), particles_.volume()[p], k, pts[p], gatherer(p), scatterer(p));
      } else {
        throw_no_derivative();
      }
    });
    from_t(out_, out);
  }

  void diagonal(std::span<double> d) override { node_blocks<BlockPart::diagonal>(d); }
  void off_diagonal(std::span<double> o) override { node_blocks<BlockPart::off_diagonal>(o); }

  void finish_step(std::span<const double> v) override {
    to_t(v, vin_);
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<T, kOrder, Md> k(params_);
      for (std::size_t p = 0; p < particles_.size(); ++p) {
        ParticleState<T> ps = load_state<T>(particles_, [p](const T* f) { return f[p]; });
        g2p_implicit(ps, k, gatherer(p));
        store_state(particles_, ps, [p](T* f, T x) { f[p] = x; });
      }
    });
  }

  void read_particles(Particles<double>& out) const override { out.assign_from(particles_); }

 private:
  template <BlockPart Part>
  void node_blocks(std::span<double> d) {
    out_.assign(d.size(), T(0));
    with_model(params_.material.model, [&]<Model Md>() {
      const StepConstants<T, kOrder, Md> k(params_);
      T mu, lambda;
      diagonal_lame<Md>(k.mat, mu, lambda);
      for (std::size_t p = 0; p < particles_.size(); ++p)
        node_block_particle<Part>(stencil(p, k), load_F(p), particles_.volume()[p], k, mu, lambda, scatterer(p));
    });
    from_t(out_, d);
  }

  std::int64_t id(int i, int j, int k) const {
    return (std::int64_t(i - lo_[0]) * n_[1] + (j - lo_[1])) * n_[2] + (k - lo_[2]);
  }
  template <Model Md>
  Stencil<T, kOrder> stencil(std::size_t p, const StepConstants<T, kOrder, Md>& k) const {
    const T x[3] = {particles_.x(0)[p], particles_.x(1)[p], particles_.x(2)[p]};
    return stencil_at<kOrder>(x, k.inv_dx);
  }
  // Particle p's node q (in stencil order, one call per node): its 3 values in vin_, and
  // the accumulation of 3 values into out_.
  auto gatherer(std::size_t p) const {
    return [this, sl = &slots_[p * kNodes], q = 0](const ImplicitNode<T>&) mutable {
      return &vin_[3 * std::size_t(sl[q++])];
    };
  }
  auto scatterer(std::size_t p) {
    return [this, sl = &slots_[p * kNodes], q = 0](const ImplicitNode<T>&, const T val[3]) mutable {
      T* o = &out_[3 * std::size_t(sl[q++])];
      o[0] += val[0];
      o[1] += val[1];
      o[2] += val[2];
    };
  }
  Mat3<T> load_F(std::size_t p) const {
    Mat3<T> F;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) F(r, c) = particles_.F(r, c)[p];
    return F;
  }
  template <Model Md>
  ElasticPoint<Md, T>* points() {
    const std::size_t bytes = particles_.size() * sizeof(ElasticPoint<Md, T>);
    if (points_.size() < bytes) points_.resize(bytes);
    return reinterpret_cast<ElasticPoint<Md, T>*>(points_.data());
  }
  static void to_t(std::span<const double> a, std::vector<T>& out) {
    out.resize(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) out[i] = T(a[i]);
  }
  static void from_t(const std::vector<T>& a, std::span<double> out) {
    for (std::size_t i = 0; i < a.size(); ++i) out[i] = double(a[i]);
  }
  [[noreturn]] void throw_no_derivative() const {
    throw std::runtime_error(std::string("implicit: material model '") + std::string(to_string(params_.material.model)) +
                             "' has no stress differential; implicit models: " + kImplicitModels);
  }

  SimParams params_;
  Particles<T> particles_;
  std::array<int, 3> lo_{}, n_{};
  std::vector<std::int32_t> map_;     // dense node -> slot (-1: none)
  std::vector<std::int32_t> active_;  // slot -> dense node
  std::vector<std::int32_t> slots_;   // 27 per particle
  std::vector<double> mass_, vstar_;
  std::vector<T> vin_, out_;
  std::vector<unsigned char> points_;
};

MPM_TARGET_END
}  // namespace mpm
