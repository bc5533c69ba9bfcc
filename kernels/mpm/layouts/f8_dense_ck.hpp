// The compact kernel (CK-MPM, physics/compact_kernel.hpp) with AVX2 + FMA on two dense
// grids: everything per particle (the stencil with its three sines, M_p and its inverse, the
// stress, Q_p; after the gather C_p, the F update, the projection, the advection) on eight
// particles at once (F8, the generic kernels of compact_kernel.hpp and the materials), and
// the node loops one particle at a time with a node as one __m128 (m v_x, m v_y, m v_z, m):
// per grid, 8 nodes, the affine term built up axis by axis (2 + 4 + 8 FMAs for the 8 nodes'
// Q_p d_i, then one FMA into each node), G2P's 8 gathers with 4 FMAs each.
#pragma once

#include "mpm/target.hpp"

#include <algorithm>
#include <cstddef>

#include "mpm/layouts/scalar_dense_ck.hpp"
#include "mpm/simd/simd_f8_ops.hpp"

namespace mpm {
MPM_TARGET_BEGIN

// The per-particle factors of eight particles for the node loops: [..][lane] scalars.
struct CompactBatch8 {
  alignas(32) int base[2][3][8];
  alignas(32) float w[2][3][2][8];  // per grid, axis, node of the cell
  alignas(32) float d[2][3][2][8];  // x_i - x_p per grid, axis, node: (a - f) dx
  void fill(const CompactStencil<F8>& s, F8 dx) {
    for (int g = 0; g < 2; ++g)
      for (int ax = 0; ax < 3; ++ax) {
        _mm256_store_si256(reinterpret_cast<__m256i*>(base[g][ax]), s.base[g][ax].v);
        for (int a = 0; a < 2; ++a) {
          _mm256_store_ps(w[g][ax][a], s.w[g][ax][a].v);
          _mm256_store_ps(d[g][ax][a], ((F8(a) - s.fx[g][ax]) * dx).v);
        }
      }
  }
};

class F8DenseCompact final : public CompactDenseBase<float> {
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
    const StepConstants<F8, 2, Md> k(params_);
    const std::size_t n = particles_.size();
    CompactBatch8 b;
    alignas(16) float cols[8][3][4];  // per lane: Q_p's columns (Q(0,c), Q(1,c), Q(2,c), 0)
    alignas(16) float mvm[8][4];      // per lane: (m v_x, m v_y, m v_z, m)
    for (std::size_t i0 = 0; i0 < n; i0 += 8) {
      const int m = int(std::min<std::size_t>(8, n - i0));
      const __m256i mask = lane_mask(m);
      const ParticleState<F8> p = load_particles8<k.plastic>(particles_, i0, mask);
      CompactStencil<F8> s;
      s.compute(p.x, k.dx, k.inv_dx);
      const Mat3<F8> Q = compact_affine(p, k, s);
      b.fill(s, k.dx);
      alignas(32) float q[3][3][8], mv[4][8];
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) _mm256_store_ps(q[r][c], Q(r, c).v);
        _mm256_store_ps(mv[r], (p.mass * p.v[r]).v);
      }
      _mm256_store_ps(mv[3], p.mass.v);
      for (int l = 0; l < m; ++l) {
        for (int c = 0; c < 3; ++c) {
          for (int r = 0; r < 3; ++r) cols[l][c][r] = q[r][c][l];
          cols[l][c][3] = 0.0f;
        }
        for (int r = 0; r < 4; ++r) mvm[l][r] = mv[r][l];
      }
      for (int l = 0; l < m; ++l) scatter_one(b, l, cols[l], mvm[l]);
    }
  }

  // One particle's 16 node updates: node += N_i (m v + Q d_i, m).
  void scatter_one(const CompactBatch8& b, int l, const float (&col)[3][4], const float (&mvm)[4]) {
    const __m128 c0 = _mm_load_ps(col[0]), c1 = _mm_load_ps(col[1]), c2 = _mm_load_ps(col[2]), base = _mm_load_ps(mvm);
    for (int g = 0; g < 2; ++g) {
      DenseGrid<float>& grid = grid_[g];
      const std::ptrdiff_t sx = std::ptrdiff_t(grid.n()[1]) * grid.n()[2] * 4, sy = std::ptrdiff_t(grid.n()[2]) * 4;
      float* origin = grid.node(grid.id(b.base[g][0][l], b.base[g][1][l], b.base[g][2][l]));
      for (int a = 0; a < 2; ++a) {
        const __m128 ta = _mm_fmadd_ps(c0, _mm_set1_ps(b.d[g][0][a][l]), base);
        const float wa = b.w[g][0][a][l];
        for (int bb = 0; bb < 2; ++bb) {
          const __m128 tab = _mm_fmadd_ps(c1, _mm_set1_ps(b.d[g][1][bb][l]), ta);
          const float wab = wa * b.w[g][1][bb][l];
          float* row = origin + a * sx + bb * sy;
          for (int c = 0; c < 2; ++c) {
            const __m128 t = _mm_fmadd_ps(c2, _mm_set1_ps(b.d[g][2][c][l]), tab);
            const __m128 N = _mm_set1_ps(wab * b.w[g][2][c][l]);
            _mm_store_ps(row + 4 * c, _mm_fmadd_ps(N, t, _mm_load_ps(row + 4 * c)));
          }
        }
      }
    }
  }

  static constexpr std::size_t kG2PPrefetch = 128;  // particles: 16 batches, 8 lines of each stream
  template <Model Md>
  void g2p_with() {
    const StepConstants<F8, 2, Md> k(params_);
    const std::size_t n = particles_.size();
    CompactBatch8 b;
    for (std::size_t i0 = 0; i0 < n; i0 += 8) {
      const int m = int(std::min<std::size_t>(8, n - i0));
      const __m256i mask = lane_mask(m);
      // The state's 26 (27) streams, kG2PPrefetch particles ahead, once per 64-byte line:
      // with 26 loaded and 25 stored streams the hardware prefetcher falls behind, and the
      // loads wait on memory (results/COMPACT.md: G2P 0.79x with this prefetch).
      if ((i0 & 15) == 0 && i0 + kG2PPrefetch < n)
        for (int f = 0; f < kNumFields; ++f)
          _mm_prefetch(reinterpret_cast<const char*>(particles_.field(f) + i0 + kG2PPrefetch), _MM_HINT_T0);
      ParticleState<F8> p = load_particles8<k.plastic>(particles_, i0, mask);
      CompactStencil<F8> s;
      s.compute(p.x, k.dx, k.inv_dx);
      b.fill(s, k.dx);
      // Each lane's four sums (v and B's three columns, as (x, y, z, -)) go to F8 lanes by an
      // 8 x 4 transpose in registers: scalar stores into [component][lane] arrays read back
      // as 32-byte vectors stalled on store forwarding (results/COMPACT.md).
      __m128 acc[8][4];
      for (int l = 0; l < 8; ++l) {
        for (auto& a : acc[l]) a = _mm_setzero_ps();
        if (l < m) gather_one(b, l, acc[l]);  // lanes past m stay zero (never stored)
      }
      F8 sums[4][3];  // [quantity][component], lanes = particles
      for (int q = 0; q < 4; ++q) transpose8x4(acc, q, sums[q]);
      Mat3<F8> Bm;
      F8 vp[3];
      for (int r = 0; r < 3; ++r) {
        vp[r] = sums[0][r];
        for (int c = 0; c < 3; ++c) Bm(r, c) = sums[1 + c][r];
      }
      compact_g2p_finish(p, k, s, vp, Bm);
      store_particles8<k.plastic>(particles_, i0, mask, p);
    }
  }

  // Quantity q of eight lanes' (x, y, z, -) sums as three F8s, component by component.
  static void transpose8x4(const __m128 (&acc)[8][4], int q, F8 (&out)[3]) {
    __m256 r[4];
    for (int l = 0; l < 4; ++l) r[l] = _mm256_set_m128(acc[l + 4][q], acc[l][q]);  // lanes l | l + 4
    const __m256 t0 = _mm256_unpacklo_ps(r[0], r[1]), t1 = _mm256_unpackhi_ps(r[0], r[1]);
    const __m256 t2 = _mm256_unpacklo_ps(r[2], r[3]), t3 = _mm256_unpackhi_ps(r[2], r[3]);
    out[0] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(1, 0, 1, 0));  // x of lanes 0 1 2 3 | 4 5 6 7
    out[1] = _mm256_shuffle_ps(t0, t2, _MM_SHUFFLE(3, 2, 3, 2));
    out[2] = _mm256_shuffle_ps(t1, t3, _MM_SHUFFLE(1, 0, 1, 0));
  }

  // One particle's 16 gathers, averaged over the grids: acc[0] = v, acc[1 + c] = column c
  // of B = 1/2 sum N_i v_i d_i^T. Each grid sums into its own four accumulators (two
  // chains of 8 dependent adds each instead of one of 16: results/COMPACT.md), added at the end.
  void gather_one(const CompactBatch8& b, int l, __m128 (&out)[4]) const {
    __m128 per_grid[2][4];
    for (int g = 0; g < 2; ++g) {
      __m128 (&acc)[4] = per_grid[g];
      for (auto& a : acc) a = _mm_setzero_ps();
      const DenseGrid<float>& grid = grid_[g];
      const std::ptrdiff_t sx = std::ptrdiff_t(grid.n()[1]) * grid.n()[2] * 4, sy = std::ptrdiff_t(grid.n()[2]) * 4;
      const float* origin = grid.node(grid.id(b.base[g][0][l], b.base[g][1][l], b.base[g][2][l]));
      for (int a = 0; a < 2; ++a) {
        const float wa = 0.5f * b.w[g][0][a][l];  // the 1/2 of the average
        const __m128 d0 = _mm_set1_ps(b.d[g][0][a][l]);
        for (int bb = 0; bb < 2; ++bb) {
          const float wab = wa * b.w[g][1][bb][l];
          const __m128 d1 = _mm_set1_ps(b.d[g][1][bb][l]);
          const float* row = origin + a * sx + bb * sy;
          for (int c = 0; c < 2; ++c) {
            const __m128 Nv = _mm_mul_ps(_mm_set1_ps(wab * b.w[g][2][c][l]), _mm_load_ps(row + 4 * c));
            acc[0] = _mm_add_ps(acc[0], Nv);
            acc[1] = _mm_fmadd_ps(d0, Nv, acc[1]);
            acc[2] = _mm_fmadd_ps(d1, Nv, acc[2]);
            acc[3] = _mm_fmadd_ps(_mm_set1_ps(b.d[g][2][c][l]), Nv, acc[3]);
          }
        }
      }
    }
    for (int q = 0; q < 4; ++q) out[q] = _mm_add_ps(per_grid[0][q], per_grid[1][q]);
  }
};

MPM_TARGET_END
}  // namespace mpm
