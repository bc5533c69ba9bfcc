// A variant body for the node-as-one-register kernels (simd_node4.hpp) on the dense grid:
// particles as float SoA, one particle at a time, the 27 (quadratic) or 64 (cubic) nodes
// addressed with the grid's runtime strides. Unroll picks the hand-unrolled or the looped
// node loop.
#pragma once

#include "mpm/target.hpp"

#include "mpm/layouts/scalar_dense.hpp"
#include "mpm/simd/simd_node4.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <Scheme S, bool Unroll, int Order = 2>
class Node4Dense final : public SoaDenseBase<float> {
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
    const StepConstants<float, Order, Md> k(params_);
    const std::ptrdiff_t sx = std::ptrdiff_t(grid_.n()[1]) * grid_.n()[2] * 4, sy = std::ptrdiff_t(grid_.n()[2]) * 4;
    const std::size_t n = particles_.size();
    for (std::size_t i = 0; i < n; ++i) {
      const ParticleState<float> p = load_particle<k.plastic>(particles_, i);
      const Stencil<float, Order> s = stencil_at<Order>(p.x, k.inv_dx);
      const P2GTerms<float> t = p2g_terms<S>(p, k);
      const AxisTables<Order> tab(s, k.dx, k.inv_dx);
      p2g_node4<S, Unroll>(ScalarFactors<Order>{s, tab, &t, p.mass},
                           DenseNodes{grid_.node(grid_.id(s.base[0], s.base[1], s.base[2])), sx, sy});
    }
  }

  template <Model Md>
  void g2p_with() {
    const StepConstants<float, Order, Md> k(params_);
    const std::ptrdiff_t sx = std::ptrdiff_t(grid_.n()[1]) * grid_.n()[2] * 4, sy = std::ptrdiff_t(grid_.n()[2]) * 4;
    const std::size_t n = particles_.size();
    for (std::size_t i = 0; i < n; ++i) {
      ParticleState<float> p = load_particle<k.plastic>(particles_, i);
      const Stencil<float, Order> s = stencil_at<Order>(p.x, k.inv_dx);
      const AxisTables<Order> tab(s, k.dx, k.inv_dx);
      float v[3];
      Mat3<float> B, G;
      unpack(g2p_node4<S, Unroll>(ScalarFactors<Order>{s, tab},
                                  DenseNodes{grid_.node(grid_.id(s.base[0], s.base[1], s.base[2])), sx, sy}),
             v, B, G);
      g2p_finish<S>(p, k, v, B, G);
      store_particle<k.plastic>(particles_, i, p);
    }
  }
};

MPM_TARGET_END
}  // namespace mpm
