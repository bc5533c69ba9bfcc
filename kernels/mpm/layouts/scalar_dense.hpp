// A complete variant body for scalar code: particles as SoA in precision T, a dense grid,
// the per-particle kernels of transfer_kernels.hpp in plain loops over particles. The
// references (T = double) and the scalar variants (T = float, compiled without
// vectorization) are this class; their files choose T, the scheme and the compiler flags.
#pragma once

#include <cstring>
#include <memory>

#include "mpm/grid.hpp"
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
    update_grid(grid_, params_, time_, &paths_, &bodies_);
    time_ += params_.dt;
  }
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
};

template <class T, Scheme S, int Order = 2>
class ScalarDense final : public SoaDenseBase<T> {
  using SoaDenseBase<T>::params_;
  using SoaDenseBase<T>::particles_;
  using SoaDenseBase<T>::grid_;

 public:
  void p2g() override {
    with_model(params_.material.model, [&]<Model Md>() { p2g_with<Md>(); });
  }
  void g2p() override {
    with_model(params_.material.model, [&]<Model Md>() { g2p_with<Md>(); });
  }

 private:
  template <Model Md>
  void p2g_with() {
    grid_.clear();
    const StepConstants<T, Order, Md> k(params_);
    const std::size_t n = particles_.size();
    for (std::size_t i = 0; i < n; ++i) {
      const ParticleState<T> p = load_particle<k.plastic>(particles_, i);
      p2g_particle<S, Order>(p, k, [&](int gi, int gj, int gk, const T dmv[3], T dm) {
        T* node = grid_.node(grid_.id(gi, gj, gk));
        node[0] += dmv[0];
        node[1] += dmv[1];
        node[2] += dmv[2];
        node[3] += dm;
      });
    }
  }

  template <Model Md>
  void g2p_with() {
    const StepConstants<T, Order, Md> k(params_);
    const std::size_t n = particles_.size();
    for (std::size_t i = 0; i < n; ++i) {
      ParticleState<T> p = load_particle<k.plastic>(particles_, i);
      g2p_particle<S, Order>(p, k, [&](int gi, int gj, int gk) { return grid_.node(grid_.id(gi, gj, gk)); });
      store_particle<k.plastic>(particles_, i, p);
    }
  }
};

MPM_TARGET_END
}  // namespace mpm
