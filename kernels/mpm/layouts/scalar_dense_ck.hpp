// The compact kernel's (CK-MPM, physics/compact_kernel.hpp) dense variants: particles as
// SoA in precision T, two dense grids (A at i dx, B at (i + 1/2) dx). CompactDenseBase holds
// the state and everything but P2G and G2P; ScalarDenseCompact adds the per-particle kernels
// of compact_kernel.hpp in plain loops (the reference ref-mls-ck is it with T = double), and
// f8_dense_ck.hpp the AVX2 ones.
//
// Grid B is held in its own frame, shifted by -1/2 dx on every axis: its node (i, j, k)
// sits there at (i, j, k) dx, so that it is an ordinary DenseGrid and its update is the
// ordinary update_grid with the domain's origin and every collider's centre shifted by
// -1/2 dx (velocities and spins unchanged: the shift is a translation).
//
// The particles' C field holds B_p (compact_kernel.hpp says why); read_particles and
// set_up convert to and from C_p = B_p M_p^-1 at the particle's position. read_grid gives
// grid A and read_grid_of(g) either grid; write_grid sets grid A and grid B (B by trilinear
// interpolation of A's node velocities, exact for the affine fields the G2P tests write).
#pragma once

#include "mpm/grid.hpp"
#include "mpm/particles.hpp"
#include "mpm/physics/compact_kernel.hpp"
#include "mpm/physics/grid_update.hpp"
#include "mpm/target.hpp"
#include "mpm/transfer.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// The scene of grid B, in its frame: the domain and the colliders moved by -1/2 dx.
inline SimParams staggered_frame(const SimParams& p) {
  SimParams b = p;
  for (int a = 0; a < 3; ++a) b.domain.origin[a] -= 0.5 * p.dx;
  for (Collider& c : b.effects.colliders)
    for (int a = 0; a < 3; ++a) c.center[a] -= 0.5 * p.dx;
  return b;
}

template <class T>
class CompactDenseBase : public Transfer {
 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override {
    params_ = params;
    params_b_ = staggered_frame(params);
    time_ = 0.0;
    Particles<double> with_b = initial;  // C_p -> B_p at each particle's position
    convert_c(with_b, compact_b_from_c<double>);
    particles_.assign_from(with_b);
    grid_[0].allocate(params_.domain, params.dx);
    grid_[1].allocate(params_b_.domain, params.dx);
  }
  void grid_update() override {
    update_grid(grid_[0], params_, time_, &paths_);
    GridPathCounts b{};
    update_grid(grid_[1], params_b_, time_, &b);
    paths_.plain += b.plain;
    paths_.edge += b.edge;
    time_ += params_.dt;
  }
  void read_particles(Particles<double>& out) const override {
    out.assign_from(particles_);
    convert_c(out, compact_c_from_b<double>);  // B_p -> C_p
  }
  void read_grid(DenseGrid<double>& out) const override { out.assign_from(grid_[0]); }
  int grid_count() const override { return 2; }
  void read_grid_of(int g, DenseGrid<double>& out) const override {
    if (g < 0 || g > 1) Transfer::read_grid_of(g, out);  // throws
    out.assign_from(grid_[g]);
  }
  void write_grid(const DenseGrid<double>& in) override;
  std::size_t state_bytes() const override { return particles_.bytes() + grid_[0].bytes() + grid_[1].bytes(); }
  Traffic traffic() const override {
    const bool plastic = is_plastic(params_.material.model);
    return soa_traffic(sizeof(T), loaded_fields(plastic), stored_fields(plastic), grid_[0].nodes() + grid_[1].nodes());
  }


 protected:
  SimParams params_, params_b_;
  Particles<T> particles_;
  DenseGrid<T> grid_[2];

 private:
  // Replaces every particle's C by convert(C, x, dx, inv_dx) (compact_kernel.hpp's conversions).
  template <class Convert>
  void convert_c(Particles<double>& ps, Convert&& convert) const {
    const double dx = params_.dx;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      ParticleState<double> p = load_state<double>(ps, [i](const double* f) { return f[i]; });
      p.C = convert(p.C, p.x, dx, 1 / dx);
      store_state(ps, p, [i](double* f, double v) { f[i] = v; });
    }
  }
};

template <class T>
class ScalarDenseCompact final : public CompactDenseBase<T> {
  using CompactDenseBase<T>::params_;
  using CompactDenseBase<T>::particles_;
  using CompactDenseBase<T>::grid_;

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
    grid_[0].clear();
    grid_[1].clear();
    const StepConstants<T, 2, Md> k(params_);
    const std::size_t n = particles_.size();
    for (std::size_t i = 0; i < n; ++i) {
      const ParticleState<T> p = load_state<T, k.plastic>(particles_, [i](const T* f) { return f[i]; });
      p2g_compact_particle(p, k, [&](int g, int gi, int gj, int gk, const T dmv[3], T dm) {
        T* node = grid_[g].node(grid_[g].id(gi, gj, gk));
        node[0] += dmv[0];
        node[1] += dmv[1];
        node[2] += dmv[2];
        node[3] += dm;
      });
    }
  }

  template <Model Md>
  void g2p_with() {
    const StepConstants<T, 2, Md> k(params_);
    const std::size_t n = particles_.size();
    for (std::size_t i = 0; i < n; ++i) {
      ParticleState<T> p = load_state<T, k.plastic>(particles_, [i](const T* f) { return f[i]; });
      g2p_compact_particle(p, k, [&](int g, int gi, int gj, int gk) { return grid_[g].node(grid_[g].id(gi, gj, gk)); });
      store_state<k.plastic>(particles_, p, [i](T* f, T v) { f[i] = v; });
    }
  }
};

template <class T>
void CompactDenseBase<T>::write_grid(const DenseGrid<double>& in) {
  grid_[0].assign_from(in);
  // Grid B's node (i, j, k) lies at the centre of A's cell (i, j, k): the mean of that
  // cell's 8 corners, velocity and mass (a node whose cell leaves A's array gets zero).
  DenseGrid<T>& b = grid_[1];
  const auto lo = b.lo();
  const auto nb = b.n();
  for (int i = lo[0]; i < lo[0] + nb[0]; ++i)
    for (int j = lo[1]; j < lo[1] + nb[1]; ++j)
      for (int k = lo[2]; k < lo[2] + nb[2]; ++k) {
        double sum[4] = {0, 0, 0, 0};
        bool inside = true;
        for (int c = 0; c < 8 && inside; ++c) {
          const int a = i + (c >> 2), bb = j + ((c >> 1) & 1), cc = k + (c & 1);
          if (!in.in_range(a, bb, cc)) {
            inside = false;
            break;
          }
          const double* node = in.node(in.id(a, bb, cc));
          for (int q = 0; q < 4; ++q) sum[q] += node[q];
        }
        T* out = b.node(b.id(i, j, k));
        for (int q = 0; q < 4; ++q) out[q] = inside ? T(sum[q] / 8) : T(0);
      }
}

MPM_TARGET_END
}  // namespace mpm
