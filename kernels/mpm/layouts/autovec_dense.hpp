// A variant body written for the compiler's vectorizer, not with intrinsics: particles are
// processed in batches of L = 16, every per-particle quantity (weights, offsets, stress,
// affine terms, the gathered sums, the F update) lives in a small SoA scratch array and is
// computed in a plain loop over the batch, which the compiler vectorizes across particles.
// The physics is called per batch lane from transfer_kernels.hpp (BSpline::eval,
// linear_kirchhoff, p2g_terms, g2p_finish), inlined into those loops.
//
// The node scatter of P2G stays a scalar loop: two particles of a batch can hit the same
// node, and a vectorized scatter is both wrong and, on this machine class, dozens of times
// slower. G2P's gathers are loops the compiler may turn into vgatherdps.
#pragma once

#include "mpm/target.hpp"

#include <algorithm>

#include "mpm/layouts/scalar_dense.hpp"

namespace mpm {
MPM_TARGET_BEGIN

template <Scheme S>
class AutovecDense final : public SoaDenseBase<float> {
  static constexpr int L = 16;

  // Per-batch scratch: positions in grid units, base nodes, weights and node offsets.
  struct Batch {
    int base[3][L];
    float w[3][3][L], d[3][3][L], gw[3][3][L];
    int m = 0;  // particles in the batch; lanes m..L-1 repeat the last one
  };

  template <class K>
  void fill_stencils(std::size_t start, Batch& bt, const K& k) const {
    for (int ax = 0; ax < 3; ++ax) {
      const float* x = particles_.x(ax);
      for (int l = 0; l < L; ++l) {
        const std::size_t i = std::min(start + std::size_t(l), particles_.size() - 1);
        const float X = rounded(x[i] * k.inv_dx);  // no FMA into the floor: math.hpp
        const float b = std::floor(X - 0.5f);
        const float fx = X - b;
        float w[3], dw[3];
        BSpline<2>::eval(fx, w, dw);
        bt.base[ax][l] = int(b);
        for (int a = 0; a < 3; ++a) {
          bt.w[ax][a][l] = w[a];
          bt.d[ax][a][l] = (float(a) - fx) * k.dx;
          bt.gw[ax][a][l] = dw[a] * k.inv_dx;
        }
      }
    }
  }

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
    const StepConstants<float, 2, Md> k(params_);
    const std::size_t n = particles_.size();
    const std::ptrdiff_t sx = std::ptrdiff_t(grid_.n()[1]) * grid_.n()[2], sy = grid_.n()[2];
    for (std::size_t start = 0; start < n; start += L) {
      Batch bt;
      bt.m = int(std::min<std::size_t>(L, n - start));
      fill_stencils(start, bt, k);
      float A[9][L], Sf[9][L], mv[4][L];
      for (int l = 0; l < L; ++l) {
        const P2GTerms<float> t = p2g_terms<S>(load_particle<k.plastic>(particles_, std::min(start + l, n - 1)), k);
        for (int e = 0; e < 9; ++e) {
          A[e][l] = t.A(e / 3, e % 3);
          if constexpr (uses_grad_n(S)) Sf[e][l] = t.Sf(e / 3, e % 3);
        }
        for (int r = 0; r < 3; ++r) mv[r][l] = t.mv[r];
        mv[3][l] = particles_.mass()[std::min(start + l, n - 1)];
      }
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
          for (int c = 0; c < 3; ++c) {
            float dm[4][L];
            std::ptrdiff_t id[L];
            for (int l = 0; l < L; ++l) {
              const float N = bt.w[0][a][l] * bt.w[1][b][l] * bt.w[2][c][l];
              const float dd[3] = {bt.d[0][a][l], bt.d[1][b][l], bt.d[2][c][l]};
              for (int r = 0; r < 3; ++r)
                dm[r][l] = N * (mv[r][l] + A[3 * r][l] * dd[0] + A[3 * r + 1][l] * dd[1] + A[3 * r + 2][l] * dd[2]);
              if constexpr (uses_grad_n(S)) {
                const float g[3] = {bt.gw[0][a][l] * bt.w[1][b][l] * bt.w[2][c][l],
                                    bt.w[0][a][l] * bt.gw[1][b][l] * bt.w[2][c][l],
                                    bt.w[0][a][l] * bt.w[1][b][l] * bt.gw[2][c][l]};
                for (int r = 0; r < 3; ++r)
                  dm[r][l] += Sf[3 * r][l] * g[0] + Sf[3 * r + 1][l] * g[1] + Sf[3 * r + 2][l] * g[2];
              }
              dm[3][l] = N * mv[3][l];
              id[l] = ((bt.base[0][l] + a - grid_.lo()[0]) * sx + (bt.base[1][l] + b - grid_.lo()[1]) * sy +
                       (bt.base[2][l] + c - grid_.lo()[2]));
            }
            // The scatter: scalar on purpose (lanes may share a node).
#pragma GCC novector
            for (int l = 0; l < bt.m; ++l) {
              float* node = grid_.data() + 4 * id[l];
              for (int r = 0; r < 4; ++r) node[r] += dm[r][l];
            }
          }
    }
  }

  template <Model Md>
  void g2p_with() {
    const StepConstants<float, 2, Md> k(params_);
    const std::size_t n = particles_.size();
    const std::ptrdiff_t sx = std::ptrdiff_t(grid_.n()[1]) * grid_.n()[2], sy = grid_.n()[2];
    for (std::size_t start = 0; start < n; start += L) {
      Batch bt;
      bt.m = int(std::min<std::size_t>(L, n - start));
      fill_stencils(start, bt, k);
      float v[3][L] = {}, B[9][L] = {}, G[9][L] = {};
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
          for (int c = 0; c < 3; ++c)
            for (int l = 0; l < L; ++l) {
              const std::ptrdiff_t id = ((bt.base[0][l] + a - grid_.lo()[0]) * sx + (bt.base[1][l] + b - grid_.lo()[1]) * sy +
                                         (bt.base[2][l] + c - grid_.lo()[2]));
              const float* vi = grid_.data() + 4 * id;
              const float N = bt.w[0][a][l] * bt.w[1][b][l] * bt.w[2][c][l];
              const float dd[3] = {bt.d[0][a][l], bt.d[1][b][l], bt.d[2][c][l]};
              for (int r = 0; r < 3; ++r) {
                const float Nv = N * vi[r];
                v[r][l] += Nv;
                for (int e = 0; e < 3; ++e) B[3 * r + e][l] += Nv * dd[e];
              }
              if constexpr (uses_grad_n(S)) {
                const float g[3] = {bt.gw[0][a][l] * bt.w[1][b][l] * bt.w[2][c][l],
                                    bt.w[0][a][l] * bt.gw[1][b][l] * bt.w[2][c][l],
                                    bt.w[0][a][l] * bt.w[1][b][l] * bt.gw[2][c][l]};
                for (int r = 0; r < 3; ++r)
                  for (int e = 0; e < 3; ++e) G[3 * r + e][l] += vi[r] * g[e];
              }
            }
      for (int l = 0; l < bt.m; ++l) {
        ParticleState<float> p = load_particle<k.plastic>(particles_, start + l);
        Mat3<float> Bl, Gl;
        for (int e = 0; e < 9; ++e) {
          Bl(e / 3, e % 3) = B[e][l];
          Gl(e / 3, e % 3) = G[e][l];
        }
        const float vl[3] = {v[0][l], v[1][l], v[2][l]};
        g2p_finish<S>(p, k, vl, Bl, Gl);
        store_particle<k.plastic>(particles_, start + l, p);
      }
    }
  }
};

MPM_TARGET_END
}  // namespace mpm
