// A complete variant body for scalar code: particles as SoA in precision T, a dense grid,
// the per-particle kernels of transfer_kernels.hpp in plain loops over particles. The
// references (T = double) and the scalar variants (T = float, compiled without
// vectorization) are this class; their files choose T, the scheme and the compiler flags.
#pragma once

#include <cstring>
#include <memory>

#include "mpm/grid.hpp"
#include "mpm/physics/cpic.hpp"
#include "mpm/physics/grid_update.hpp"
#include "mpm/particles.hpp"
#include "mpm/target.hpp"
#include "mpm/transfer.hpp"
#include "mpm/physics/transfer_kernels.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// Plastic: with jp (the plastic models; StepConstants::plastic says).
template <bool Plastic = false, class T>
inline ParticleState<T> load_particle(const Particles<T>& ps, std::size_t i) {
  return load_state<T, Plastic>(ps, [i](const T* f) { return f[i]; });
}

// Writes back what G2P changes: x, v, C, F (and jp).
template <bool Plastic = false, class T>
inline void store_particle(Particles<T>& ps, std::size_t i, const ParticleState<T>& p) {
  store_state<Plastic>(ps, p, [i](T* f, T v) { f[i] = v; });
}

// State and plumbing shared by the variants that keep particles as SoA in precision T and
// one dense grid: set-up, the grid update, and the hooks that tests use. A variant adds
// its p2g() and g2p().
template <class T>
class SoaDenseBase : public Transfer {
 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override {
    params_ = params;
    time_ = 0.0;
    particles_.assign_from(initial);
    grid_.allocate(params.domain, params.dx);
  }
  void grid_update() override {
    update_grid(grid_, params_, time_, &paths_, &bodies_, cpic_path_);
    time_ += params_.dt;
  }
  const CpicStats* cpic_stats() const override { return cpic_path_ ? &cpic_stats_ : nullptr; }
  void read_particles(Particles<double>& out) const override { out.assign_from(particles_); }
  void read_grid(DenseGrid<double>& out) const override { out.assign_from(grid_); }
  void write_grid(const DenseGrid<double>& in) override { grid_.assign_from(in); }
  std::size_t state_bytes() const override { return particles_.bytes() + grid_.bytes(); }
  Traffic traffic() const override {
    const bool plastic = is_plastic(params_.material.model);
    return soa_traffic(sizeof(T), loaded_fields(plastic), stored_fields(plastic), grid_.nodes());
  }

 protected:
  SimParams params_;
  Particles<T> particles_;
  DenseGrid<T> grid_;
  // CPIC (physics/cpic.hpp), for a derived class whose transfers take it (cpic_path_): the
  // step's colours, from P2G to G2P (ready: P2G built them).
  bool cpic_path_ = false;
  CpicSet<T> cpic_;
  bool cpic_ready_ = false;
  CpicStats cpic_stats_;
  std::vector<CpicPress<T>> cpic_press_;  // per particle, from P2G to G2P
};

template <class T, Scheme S, int Order = 2>
class ScalarDense final : public SoaDenseBase<T> {
  using SoaDenseBase<T>::params_;
  using SoaDenseBase<T>::particles_;
  using SoaDenseBase<T>::grid_;
  using SoaDenseBase<T>::cpic_;
  using SoaDenseBase<T>::cpic_ready_;
  using SoaDenseBase<T>::cpic_stats_;
  using SoaDenseBase<T>::cpic_press_;
  using Transfer::bodies_;
  using Transfer::time_;

 public:
  ScalarDense() { this->cpic_path_ = true; }
  void p2g() override {
    with_model(params_.material.model, [&]<Model Md>() { p2g_with<Md>(); });
  }
  void g2p() override {
    with_model(params_.material.model, [&]<Model Md>() { g2p_with<Md>(); });
  }

 private:
  // The cpic surfaces whose band may reach particle x's stencil (a box of W dx about x).
  std::uint32_t cpic_mask_at(const T x[3]) const {
    const double reach = double(Order + 1) * params_.dx;
    double lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      lo[a] = double(x[a]) - reach;
      hi[a] = double(x[a]) + reach;
    }
    return cpic_mask_near_box(cpic_, lo, hi);
  }

  template <Model Md>
  void p2g_with() {
    grid_.clear();
    const StepConstants<T, Order, Md> k(params_);
    const std::size_t n = particles_.size();
    auto scatter = [&](int gi, int gj, int gk, const T dmv[3], T dm) {
      T* node = grid_.node(grid_.id(gi, gj, gk));
      node[0] += dmv[0];
      node[1] += dmv[1];
      node[2] += dmv[2];
      node[3] += dm;
    };
    if (scene_has_cpic(params_)) {
      bodies_.ensure(params_.effects.colliders, time_);
      cpic_ = cpic_at<T, Order>(params_, time_, &bodies_);
      cpic_ready_ = true;
      cpic_stats_ = CpicStats{"particles", n, 0, 0};
      cpic_press_.resize(n);  // written below for every particle on the path, which G2P alone reads
      CpicImpulses imp;
      for (std::size_t i = 0; i < n; ++i) {
        const ParticleState<T> p = load_particle<k.plastic>(particles_, i);
        if (const std::uint32_t mask = cpic_mask_at(p.x)) {
          ++cpic_stats_.on_path;
          cpic_press_[i] = cpic_p2g_particle<S, Order>(p, p2g_terms<S>(p, k), k, cpic_, mask, imp, scatter);
        } else {
          p2g_particle<S, Order>(p, k, scatter);
        }
      }
      cpic_stats_.pairs = imp.pairs;
      cpic_kick(cpic_, imp, &bodies_);
      return;
    }
    for (std::size_t i = 0; i < n; ++i) p2g_particle<S, Order>(load_particle<k.plastic>(particles_, i), k, scatter);
  }

  template <Model Md>
  void g2p_with() {
    const StepConstants<T, Order, Md> k(params_);
    const std::size_t n = particles_.size();
    auto gather = [&](int gi, int gj, int gk) { return grid_.node(grid_.id(gi, gj, gk)); };
    if (scene_has_cpic(params_)) {
      if (!cpic_ready_) {  // a G2P without its P2G (tests)
        cpic_ = cpic_at<T, Order>(params_, time_, &bodies_);
        cpic_press_.assign(n, CpicPress<T>{});
      }
      cpic_refresh_velocities(cpic_, params_, time_, &bodies_);
      CpicImpulses imp;
      for (std::size_t i = 0; i < n; ++i) {
        ParticleState<T> p = load_particle<k.plastic>(particles_, i);
        if (const std::uint32_t mask = cpic_mask_at(p.x)) {
          T v[3];
          Mat3<T> B, G;
          cpic_g2p_sums<S, Order>(p, k, cpic_, mask, imp, gather, v, B, G, cpic_press_[i]);
          g2p_finish<S>(p, k, v, B, G);
        } else {
          g2p_particle<S, Order>(p, k, gather);
        }
        store_particle<k.plastic>(particles_, i, p);
      }
      cpic_stats_.pairs += imp.pairs;
      cpic_kick(cpic_, imp, &bodies_);
      cpic_ready_ = false;
      return;
    }
    for (std::size_t i = 0; i < n; ++i) {
      ParticleState<T> p = load_particle<k.plastic>(particles_, i);
      g2p_particle<S, Order>(p, k, gather);
      store_particle<k.plastic>(particles_, i, p);
    }
  }
};

MPM_TARGET_END
}  // namespace mpm
