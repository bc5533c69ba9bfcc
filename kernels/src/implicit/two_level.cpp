// The two-level preconditioner of mpm/implicit/two_level.hpp.
#include "mpm/implicit/two_level.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "mpm/harness/errors.hpp"
#include "mpm/particles.hpp"
#include "mpm/physics/transfer_kernels.hpp"

namespace mpm {

struct TwoLevel::Factor {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt;
};

TwoLevel::TwoLevel() = default;
TwoLevel::~TwoLevel() = default;
TwoLevel::TwoLevel(TwoLevel&&) noexcept = default;
TwoLevel& TwoLevel::operator=(TwoLevel&&) noexcept = default;

namespace {

// A dense index over the box [lo, lo + n) of integer coordinates.
struct Box {
  std::array<int, 3> lo{}, n{};
  std::size_t size() const { return std::size_t(n[0]) * n[1] * n[2]; }
  bool inside(const std::array<int, 3>& c) const {
    for (int d = 0; d < 3; ++d)
      if (c[d] < lo[d] || c[d] >= lo[d] + n[d]) return false;
    return true;
  }
  std::size_t at(const std::array<int, 3>& c) const {
    return (std::size_t(c[0] - lo[0]) * n[1] + std::size_t(c[1] - lo[1])) * n[2] + std::size_t(c[2] - lo[2]);
  }
};

int floor_div(int x, int a) { return x >= 0 ? x / a : -((-x + a - 1) / a); }

}  // namespace

void TwoLevel::build(const ImplicitOps& ops, const SimParams& params, std::span<const double> m,
                     std::span<const double> solver_mask) {
  const std::size_t na = m.size();
  std::vector<std::array<int, 3>> ijk(na);
  for (std::size_t s = 0; s < na; ++s) ijk[s] = ops.node_index(s);
  // The solver's mask, with the components of nodes without mass fixed as well (a stencil
  // node of weight 0, as for a particle at a cell centre: no mass, no stiffness, nothing to
  // precondition; Jacobi gives it 0 likewise).
  mask_.assign(solver_mask.begin(), solver_mask.end());
  for (std::size_t s = 0; s < na; ++s)
    if (!(m[s] > 0)) mask_[3 * s] = mask_[3 * s + 1] = mask_[3 * s + 2] = 0.0;
  const std::span<const double> mask = mask_;
  parents_.clear();
  first_.assign(na + 1, 0);
  for (Tiling& T : tilings_) T = Tiling{};
  coarse_ = 0;
  if (na == 0) return;  // (apply then gives z = 0)
  Box nodes;
  std::array<int, 3> hi{};
  for (int d = 0; d < 3; ++d) {
    nodes.lo[d] = std::numeric_limits<int>::max();
    hi[d] = std::numeric_limits<int>::min();
  }
  for (std::size_t s = 0; s < na; ++s) {
    for (int d = 0; d < 3; ++d) {
      nodes.lo[d] = std::min(nodes.lo[d], ijk[s][d]);
      hi[d] = std::max(hi[d], ijk[s][d]);
    }
  }
  for (int d = 0; d < 3; ++d) nodes.n[d] = hi[d] - nodes.lo[d] + 1;

  // The coarse spacing: kSpacing, or more where that gives over kMaxCoarseUnknowns coarse
  // unknowns (coarse nodes at the multiples of a that some active node interpolates from).
  std::vector<std::int32_t> ids;
  Box cbox;
  const auto each_parent = [&](const std::array<int, 3>& c, auto&& f) {  // f(coarse coordinate, weight)
    int J[3];
    double t[3];
    for (int d = 0; d < 3; ++d) {
      J[d] = floor_div(c[d], a_);
      t[d] = double(c[d] - a_ * J[d]) / a_;
    }
    for (int x = 0; x < 2; ++x)
      for (int y = 0; y < 2; ++y)
        for (int z = 0; z < 2; ++z) {
          const double w = (x ? t[0] : 1 - t[0]) * (y ? t[1] : 1 - t[1]) * (z ? t[2] : 1 - t[2]);
          if (w > 0) f(std::array<int, 3>{J[0] + x, J[1] + y, J[2] + z}, w);
        }
  };
  for (a_ = kSpacing;; ++a_) {
    for (int d = 0; d < 3; ++d) {
      cbox.lo[d] = floor_div(nodes.lo[d], a_);
      cbox.n[d] = floor_div(hi[d], a_) + 2 - cbox.lo[d];
    }
    ids.assign(cbox.size(), -1);
    std::size_t count = 0;
    for (std::size_t s = 0; s < na; ++s)
      each_parent(ijk[s], [&](const std::array<int, 3>& c, double) {
        std::int32_t& id = ids[cbox.at(c)];
        if (id < 0) id = std::int32_t(count++);
      });
    coarse_ = count;
    if (3 * count <= kMaxCoarseUnknowns || a_ >= 64) break;
  }
  std::vector<std::array<int, 3>> coord(coarse_);
  for (std::size_t s = 0; s < na; ++s) {
    each_parent(ijk[s], [&](const std::array<int, 3>& c, double w) {
      const std::int32_t J = ids[cbox.at(c)];
      coord[std::size_t(J)] = c;
      parents_.push_back({J, w});
    });
    first_[s + 1] = std::uint32_t(parents_.size());
  }
  std::vector<std::int32_t> slot(nodes.size(), -1);
  for (std::size_t s = 0; s < na; ++s) slot[nodes.at(ijk[s])] = std::int32_t(s);

  // A_c as 125 neighbour blocks of 3 x 3 per coarse node: two coarse nodes that share a
  // particle are at most 2 apart per axis (a stencil spans 3 fine nodes, whose parents span
  // at most 3 coarse nodes per axis).
  constexpr int R = 2, Wd = 2 * R + 1, NB = Wd * Wd * Wd;
  std::vector<double> A(coarse_ * NB * 9, 0.0);
  const auto block = [&](std::int32_t J, std::int32_t L) -> double* {
    const auto& k = coord[std::size_t(J)];
    const auto& l = coord[std::size_t(L)];
    const int off = ((l[0] - k[0] + R) * Wd + (l[1] - k[1] + R)) * Wd + (l[2] - k[2] + R);
    return &A[(std::size_t(J) * NB + std::size_t(off)) * 9];
  };
  // The patches: for each tiling, the patch of every active node and its place in it.
  for (int tiling = 0; tiling < kTilings; ++tiling) {
    Tiling& T = tilings_[tiling];
    T.patch.assign(na, -1);
    std::vector<std::int32_t> pid;
    Box pbox;
    for (int d = 0; d < 3; ++d) {
      pbox.lo[d] = floor_div(nodes.lo[d] + tiling, 2);
      pbox.n[d] = floor_div(hi[d] + tiling, 2) - pbox.lo[d] + 1;
    }
    pid.assign(pbox.size(), -1);
    std::size_t count = 0;
    T.local.assign(na, 0);
    for (std::size_t s = 0; s < na; ++s) {
      std::array<int, 3> c;
      int l = 0;
      for (int d = 0; d < 3; ++d) {
        c[d] = floor_div(ijk[s][d] + tiling, 2);
        l = 2 * l + (ijk[s][d] + tiling - 2 * c[d]);
      }
      std::int32_t& id = pid[pbox.at(c)];
      if (id < 0) id = std::int32_t(count++);
      T.patch[s] = id;
      T.local[s] = std::uint8_t(l);
    }
    T.mat.assign(count * kPatch * kPatch, 0.0);
    T.slots.assign(count * 8, -1);
    for (std::size_t s = 0; s < na; ++s) T.slots[std::size_t(T.patch[s]) * 8 + T.local[s]] = std::int32_t(s);
  }

  // One pass over the particles: each one's stencil nodes (slot, q_i = N_i F^nT d_i), then
  // its terms of A_c (S_J^a summed over each coarse node's fine nodes first) and of the
  // patches' matrices (pairs of its stencil nodes in the same patch), both with the fixed
  // components' terms left out of A_c and replaced by the identity in the patches below.
  Particles<double> ps;
  ops.read_particles(ps);
  const double dx = params.dx, inv_dx = 1.0 / dx, m_inv = 4.0 * inv_dx * inv_dx, dt2 = params.dt * params.dt;
  const double mu = params.mu(), lambda = params.lambda();
  // Node i axis a against node j axis b: mu (delta_ab qi . qj + qi[b] qj[a]) + lambda qi[a] qj[b].
  const auto entry = [mu, lambda](const double* qi, const double* qj, int a, int b) {
    const double d = a == b ? qi[0] * qj[0] + qi[1] * qj[1] + qi[2] * qj[2] : 0.0;
    return mu * (d + qi[b] * qj[a]) + lambda * qi[a] * qj[b];
  };
  struct Local {
    std::int32_t J;
    double S[3][3];  // S[a]: sum over the free (i, a) in p's stencil of phi_J(i) q_i
  };
  std::vector<Local> loc;
  for (std::size_t p = 0; p < ps.size(); ++p) {
    const double x[3] = {ps.x(0)[p], ps.x(1)[p], ps.x(2)[p]};
    const Stencil<double, 2> st = stencil_at<2>(x, inv_dx);  // the ops' own stencil
    const auto& base = st.base;
    const auto& fx = st.fx;
    const auto& w = st.w;
    std::int32_t sl[27];
    double q[27][3];
    int ns = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) {
          const std::array<int, 3> c{base[0] + i, base[1] + j, base[2] + k};
          if (!nodes.inside(c)) continue;
          const std::int32_t s = slot[nodes.at(c)];
          if (s < 0) continue;  // (not active: none should be, as this is the ops' own stencil)
          const double N = w[0][i] * w[1][j] * w[2][k];
          const double dpos[3] = {(i - fx[0]) * dx, (j - fx[1]) * dx, (k - fx[2]) * dx};
          for (int cc = 0; cc < 3; ++cc)
            q[ns][cc] = N * (ps.F(0, cc)[p] * dpos[0] + ps.F(1, cc)[p] * dpos[1] + ps.F(2, cc)[p] * dpos[2]);
          sl[ns++] = s;
        }
    const double wp = dt2 * ps.volume()[p] * m_inv * m_inv;
    loc.clear();
    for (int x = 0; x < ns; ++x) {
      const std::size_t s = std::size_t(sl[x]);
      for (std::uint32_t e = first_[s]; e < first_[s + 1]; ++e) {
        const Parent& pa = parents_[e];
        std::size_t li = 0;
        while (li < loc.size() && loc[li].J != pa.J) ++li;
        if (li == loc.size()) {
          loc.push_back(Local{pa.J, {}});
          std::fill(&loc[li].S[0][0], &loc[li].S[0][0] + 9, 0.0);
        }
        for (int a = 0; a < 3; ++a)
          if (mask[3 * s + a] != 0)
            for (int cc = 0; cc < 3; ++cc) loc[li].S[a][cc] += pa.w * q[x][cc];
      }
    }
    for (const Local& x : loc)
      for (const Local& y : loc) {
        double* B = block(x.J, y.J);
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b) B[a * 3 + b] += wp * entry(x.S[a], y.S[b], a, b);
      }
    for (Tiling& T : tilings_)
      for (int x = 0; x < ns; ++x) {
        const std::int32_t P = T.patch[std::size_t(sl[x])];
        double* Mp = &T.mat[std::size_t(P) * kPatch * kPatch];
        const int lx = T.local[std::size_t(sl[x])];
        for (int y = 0; y < ns; ++y) {
          if (T.patch[std::size_t(sl[y])] != P) continue;
          double* B = Mp + 3 * lx * kPatch + 3 * T.local[std::size_t(sl[y])];
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) B[a * kPatch + b] += wp * entry(q[x], q[y], a, b);
        }
      }
  }
  // Masses, the fixed components, then each patch's inverse in place (Cholesky).
  for (Tiling& T : tilings_) {
    const std::size_t np = T.slots.size() / 8;
    for (std::size_t P = 0; P < np; ++P) {
      Eigen::Map<Eigen::Matrix<double, kPatch, kPatch, Eigen::RowMajor>> Mp(&T.mat[P * kPatch * kPatch]);
      for (int l = 0; l < 8; ++l) {
        const std::int32_t s = T.slots[P * 8 + std::size_t(l)];
        for (int a = 0; a < 3; ++a) {
          const int r = 3 * l + a;
          if (s < 0 || mask[3 * std::size_t(s) + a] == 0) {
            Mp.row(r).setZero();
            Mp.col(r).setZero();
            Mp(r, r) = 1.0;
          } else {
            Mp(r, r) += m[std::size_t(s)];
          }
        }
      }
      const Eigen::Matrix<double, kPatch, kPatch> sym = 0.5 * (Mp + Mp.transpose());
      Eigen::LLT<Eigen::Matrix<double, kPatch, kPatch>> llt(sym);
      if (llt.info() != Eigen::Success)
        throw SimulationError("implicit: a two-level preconditioner patch is not positive definite");
      Mp = llt.solve(Eigen::Matrix<double, kPatch, kPatch>::Identity());  // the inverse: a matvec per apply
      // (two triangular solves instead cost as many flops, but in a dependent chain: measured
      // 0.4 ms against 0.06 ms per CG iteration on 550 patches)
    }
  }
  // P^T M P: node i's mass between each pair of its parents, on its free components.
  for (std::size_t s = 0; s < na; ++s)
    for (std::uint32_t e = first_[s]; e < first_[s + 1]; ++e)
      for (std::uint32_t f = first_[s]; f < first_[s + 1]; ++f) {
        double* B = block(parents_[e].J, parents_[f].J);
        for (int a = 0; a < 3; ++a)
          if (mask[3 * s + a] != 0) B[a * 3 + a] += m[s] * parents_[e].w * parents_[f].w;
      }
  std::vector<Eigen::Triplet<double>> t;
  t.reserve(coarse_ * 27 * 9);
  for (std::size_t J = 0; J < coarse_; ++J) {
    double diag[3] = {0, 0, 0};
    for (int off = 0; off < NB; ++off) {
      const double* B = &A[(J * NB + std::size_t(off)) * 9];
      const std::array<int, 3> l{coord[J][0] + off / (Wd * Wd) - R, coord[J][1] + off / Wd % Wd - R,
                                 coord[J][2] + off % Wd - R};
      if (!cbox.inside(l)) continue;
      const std::int32_t L = ids[cbox.at(l)];
      if (L < 0) continue;
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
          if (B[a * 3 + b] != 0) {
            t.emplace_back(int(3 * J + a), int(3 * L + b), B[a * 3 + b]);
            if (std::size_t(L) == J && a == b) diag[a] = B[a * 3 + b];
          }
    }
    for (int a = 0; a < 3; ++a)  // a coarse axis with no free fine component is decoupled (1)
      if (!(diag[a] > 0)) t.emplace_back(int(3 * J + a), int(3 * J + a), 1.0);
  }
  Eigen::SparseMatrix<double> Ac(int(3 * coarse_), int(3 * coarse_));
  Ac.setFromTriplets(t.begin(), t.end());
  if (!factor_) factor_ = std::make_unique<Factor>();
  factor_->ldlt.compute(Ac);
  if (factor_->ldlt.info() != Eigen::Success)
    throw SimulationError(fmt::format("implicit: the two-level preconditioner's coarse operator ({} unknowns) could "
                                      "not be factored",
                                      3 * coarse_));
  rc_.assign(3 * coarse_, 0.0);
}

void TwoLevel::apply(std::span<const double> r, std::span<double> z) const {
  std::fill(z.begin(), z.end(), 0.0);
  for (const Tiling& T : tilings_) {
    const std::size_t np = T.slots.size() / 8;
    for (std::size_t P = 0; P < np; ++P) {
      double rp[kPatch], zp[kPatch];
      const std::int32_t* sl = &T.slots[P * 8];
      for (int l = 0; l < 8; ++l)
        for (int a = 0; a < 3; ++a) rp[3 * l + a] = sl[l] < 0 ? 0.0 : mask_[3 * std::size_t(sl[l]) + a] * r[3 * std::size_t(sl[l]) + a];
      const double* Mi = &T.mat[P * kPatch * kPatch];  // A_Q^-1 (symmetric): zp = sum_j rp_j row j
      std::fill(zp, zp + kPatch, 0.0);
      for (int j = 0; j < kPatch; ++j) {
        const double rj = rp[j];
        if (rj == 0) continue;
        const double* row = Mi + j * kPatch;
        for (int i = 0; i < kPatch; ++i) zp[i] += row[i] * rj;
      }
      for (int l = 0; l < 8; ++l)
        if (sl[l] >= 0)
          for (int a = 0; a < 3; ++a) z[3 * std::size_t(sl[l]) + a] += mask_[3 * std::size_t(sl[l]) + a] * zp[3 * l + a];
    }
  }
  add_coarse(r, z);
}

void TwoLevel::add_coarse(std::span<const double> r, std::span<double> z) const {
  if (coarse_ == 0) return;
  std::fill(rc_.begin(), rc_.end(), 0.0);
  const std::size_t na = first_.size() - 1;
  for (std::size_t s = 0; s < na; ++s)
    for (std::uint32_t e = first_[s]; e < first_[s + 1]; ++e)
      for (int a = 0; a < 3; ++a) rc_[3 * std::size_t(parents_[e].J) + a] += parents_[e].w * mask_[3 * s + a] * r[3 * s + a];
  const Eigen::Map<const Eigen::VectorXd> rhs(rc_.data(), Eigen::Index(rc_.size()));
  const Eigen::VectorXd y = factor_->ldlt.solve(rhs);
  prolong(std::span<const double>(y.data(), std::size_t(y.size())), z, true);
}

void TwoLevel::prolong(std::span<const double> y, std::span<double> out, bool add) const {
  const std::size_t na = first_.empty() ? 0 : first_.size() - 1;
  for (std::size_t s = 0; s < na; ++s)
    for (int a = 0; a < 3; ++a) {
      double v = 0;
      for (std::uint32_t e = first_[s]; e < first_[s + 1]; ++e) v += parents_[e].w * y[3 * std::size_t(parents_[e].J) + a];
      out[3 * s + a] = (add ? out[3 * s + a] : 0.0) + mask_[3 * s + a] * v;
    }
}

}  // namespace mpm
