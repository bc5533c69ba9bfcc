// The Newton / Jacobi-PCG / line-search solver of mpm/implicit/solver.hpp.
#include "mpm/implicit/solver.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "mpm/harness/errors.hpp"

namespace mpm {

namespace {

// The residual's floor from the force's precision: kVelocityFloor times dt^2 |H dv| for a
// velocity perturbation dv_i = +-eps |v*_i| at the rounding level of the ops' precision (a
// float force's 27-node gathers round the velocities by about that much).
constexpr double kVelocityFloor = 32;

double dot(std::span<const double> a, std::span<const double> b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}
double norm(std::span<const double> a) { return std::sqrt(dot(a, a)); }

}  // namespace

std::vector<double> boundary_mask(const ImplicitOps& ops, const SimParams& params) {
  std::vector<double> mask;
  boundary_mask(ops, params, mask);
  return mask;
}

void boundary_mask(const ImplicitOps& ops, const SimParams& params, std::vector<double>& mask) {
  const std::span<const double> vstar = ops.node_velocity();
  const std::size_t na = vstar.size() / 3;
  if (mask.capacity() < 3 * na) mask.reserve(3 * na + 3 * na / 8 + 64);
  mask.assign(3 * na, 1.0);
  const Boundary b = params.effects.boundary;
  if (b == Boundary::none) return;
  const NodeRange dom = domain_nodes(params.domain, params.dx);
  for (std::size_t s = 0; s < na; ++s) {
    const std::array<int, 3> ijk = ops.node_index(s);
    bool lo[3], hi[3], any = false;
    for (int a = 0; a < 3; ++a) {
      lo[a] = ijk[a] - dom.lo[a] < kBoundaryCells;
      hi[a] = dom.hi[a] - ijk[a] < kBoundaryCells;
      any = any || lo[a] || hi[a];
    }
    if (b == Boundary::sticky) {
      if (any) mask[3 * s] = mask[3 * s + 1] = mask[3 * s + 2] = 0.0;
    } else {
      for (int a = 0; a < 3; ++a)
        if ((lo[a] && vstar[3 * s + a] < 0) || (hi[a] && vstar[3 * s + a] > 0)) mask[3 * s + a] = 0.0;
    }
  }
}

ImplicitStats implicit_step(ImplicitOps& ops, const SimParams& params, const ImplicitSettings& st) {
  ImplicitWorkspace ws;
  return implicit_step(ops, params, st, ws);
}

ImplicitStats implicit_step(ImplicitOps& ops, const SimParams& params, const ImplicitSettings& st, ImplicitWorkspace& ws) {
  ImplicitStats stats;
  const std::size_t na = ops.begin_step();
  stats.nodes = na;
  const std::size_t n = 3 * na;
  const std::span<const double> m = ops.node_mass();
  const std::span<const double> vstar = ops.node_velocity();
  const double dt = params.dt, dt2 = dt * dt;
  const double eps = ops.epsilon();
  // A float variant's Hessian action is accurate to about 1e-5 (its node sums cancel): CG's
  // tolerance is floored at 1024 eps (1.2e-4 in float, 2.3e-13 in double).
  const double cg_tol = std::max(st.cg_tol, 1024 * eps);
  // Likewise Newton's, at 4096 eps (4.9e-4 in float, 9e-13 in double).
  const double newton_tol = std::max(st.newton_tol, 4096 * eps);

  // Every element of these is written before it is read, so resizing within the capacity
  // costs nothing; the capacity gets an eighth of slack, since the active nodes change by a
  // few from one step to the next (a resize by one past the capacity would reallocate all).
  auto& [v, f, g, inert, diag, precond, x, r, z, p, Ap, Hp, vt, ft, gt, inert_t, mask] = ws;
  for (std::vector<double>* a : {&v, &f, &g, &inert, &diag, &precond, &x, &r, &z, &p, &Ap, &Hp, &vt, &ft, &gt, &inert_t}) {
    if (a->capacity() < n) a->reserve(n + n / 8 + 64);
    a->resize(n);
  }
  boundary_mask(ops, params, mask);
  for (std::size_t i = 0; i < n; ++i) v[i] = vstar[i] * mask[i];
  ops.diagonal(diag);
  for (std::size_t i = 0; i < n; ++i) {
    const double d = m[i / 3] + dt2 * diag[i];
    precond[i] = mask[i] != 0 && d > 0 ? 1.0 / d : 0.0;
  }
  // Phi's kinetic part and the residual g at (v, f): g = mask (M (v - v*) - dt f).
  const auto residual = [&](const std::vector<double>& vv, const std::vector<double>& ff, std::vector<double>& gg,
                            std::vector<double>& in, double* kinetic) {
    double kin = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double dv = vv[i] - vstar[i];
      in[i] = m[i / 3] * dv;
      kin += 0.5 * m[i / 3] * dv * dv;
      gg[i] = mask[i] * (in[i] - dt * ff[i]);
    }
    *kinetic = kin;
  };
  double momentum = 0;  // |M v*| over the free components
  for (std::size_t i = 0; i < n; ++i) momentum += std::pow(mask[i] * m[i / 3] * vstar[i], 2);
  momentum = std::sqrt(momentum);
  double velocity_floor = 0;  // set after the first force(): kVelocityFloor dt^2 |H dv|
  const auto rounding_floor = [&](const std::vector<double>& in, const std::vector<double>& ff) {
    return 4096 * eps * (norm(in) + momentum + dt * norm(ff)) + velocity_floor;
  };
  double kin = 0;
  double energy = ops.force(v, f);
  {
    // The force's sensitivity to the velocities at their rounding level (signs alternate
    // pseudo-randomly, so that a uniform v does not make dv a rigid motion, which H ignores).
    for (std::size_t i = 0; i < n; ++i)
      p[i] = mask[i] * eps * std::abs(vstar[i]) * (((i * 2654435761u) >> 7) & 1 ? 1.0 : -1.0);
    ops.hessian_action(p, Hp);
    velocity_floor = kVelocityFloor * dt2 * norm(Hp);
  }
  residual(v, f, g, inert, &kin);
  double phi = kin + energy;
  // The residual's scale: the initial residual, or the momentum the step starts from where
  // that is larger (a state at rest has g_0 = 0 to rounding).
  const double g0 = std::max(norm(g), momentum);
  for (int k = 0;; ++k) {
    const double gn = norm(g);
    stats.residual = g0 > 0 ? gn / g0 : 0.0;
    if (gn <= newton_tol * g0 || gn <= rounding_floor(inert, f)) break;
    if (k >= st.max_newton)
      throw SimulationError(fmt::format("implicit: Newton did not converge in max_newton = {} iterations: relative "
                                        "residual {:.3e} (newton_tol = {:g}, |g| = {:.3e})",
                                        st.max_newton, stats.residual, newton_tol, gn));
    // PCG on (M + dt^2 H) x = -g, in the free components.
    std::fill(x.begin(), x.end(), 0.0);
    for (std::size_t i = 0; i < n; ++i) r[i] = -g[i];
    for (std::size_t i = 0; i < n; ++i) z[i] = precond[i] * r[i];
    p = z;
    double rz = dot(r, z);
    const double bn = norm(r);
    bool done = false;
    int it = 0;
    for (; it < st.max_cg; ++it) {
      ops.hessian_action(p, Hp);
      for (std::size_t i = 0; i < n; ++i) Ap[i] = mask[i] * (m[i / 3] * p[i] + dt2 * Hp[i]);
      const double pAp = dot(p, Ap);
      if (!(pAp > 0)) {  // non-positive curvature: truncated Newton
        if (it == 0) x = z;
        done = true;
        break;
      }
      const double alpha = rz / pAp;
      for (std::size_t i = 0; i < n; ++i) {
        x[i] += alpha * p[i];
        r[i] -= alpha * Ap[i];
      }
      if (norm(r) <= cg_tol * bn) {
        ++it;
        done = true;
        break;
      }
      for (std::size_t i = 0; i < n; ++i) z[i] = precond[i] * r[i];
      const double rz_new = dot(r, z);
      const double beta = rz_new / rz;
      rz = rz_new;
      for (std::size_t i = 0; i < n; ++i) p[i] = z[i] + beta * p[i];
    }
    stats.cg += it;
    if (!done)
      throw SimulationError(fmt::format("implicit: Newton iteration {}: CG did not converge in max_cg = {} iterations: "
                                        "relative residual {:.3e} (cg_tol = {:g})",
                                        k + 1, st.max_cg, norm(r) / bn, cg_tol));
    ++stats.newton;
    // Line search on Phi along x.
    const double slope = dot(g, x);
    double a = 1.0;
    bool accepted = false;
    for (int cut = 0; cut <= 30; ++cut) {
      for (std::size_t i = 0; i < n; ++i) vt[i] = v[i] + a * x[i];
      double kin_t = 0;
      const double e_t = ops.force(vt, ft);
      residual(vt, ft, gt, inert_t, &kin_t);
      const double phi_t = kin_t + e_t;
      if (std::isfinite(phi_t) && (phi_t <= phi + 1e-4 * a * slope || norm(gt) < norm(g))) {
        std::swap(v, vt);
        std::swap(f, ft);
        std::swap(g, gt);
        std::swap(inert, inert_t);
        phi = phi_t;
        accepted = true;
        break;
      }
      a *= 0.5;
      ++stats.line_cuts;
    }
    if (!accepted)
      throw SimulationError(fmt::format("implicit: Newton iteration {}: the line search found no decrease of the "
                                        "incremental potential in 30 halvings (relative residual {:.3e})",
                                        k + 1, stats.residual));
  }
  ops.finish_step(v);
  return stats;
}

}  // namespace mpm
