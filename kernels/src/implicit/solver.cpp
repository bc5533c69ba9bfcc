// The Newton / Jacobi-PCG / line-search solver of mpm/implicit/solver.hpp.
#include "mpm/implicit/solver.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string_view>

#include "mpm/harness/errors.hpp"

namespace mpm {

namespace {

// The rounding floor's factors (solver.hpp): kForceFloor eps times the magnitude of g's
// terms, and kVelocityFloor times dt^2 |H dv| for a velocity perturbation dv_i = +-(eps
// |v*_i - v_ref| + eps_double |v*_i|) at the rounding level of the velocities (a float
// force's 27-node gathers round v - v_ref by about eps; the solver's v rounds in double).
constexpr double kForceFloor = 64;
constexpr double kVelocityFloor = 32;
// CG's tolerance is floored at kCgFloor eps (a float Hessian action is accurate to ~1e-5).
constexpr double kCgFloor = 1024;
// The solver keeps v in double: its own rounding, eps_double |v|, adds to the ops' (which
// round v - v_ref).
constexpr double kDoubleEps = std::numeric_limits<double>::epsilon();

double dot(std::span<const double> a, std::span<const double> b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}
double norm(std::span<const double> a) { return std::sqrt(dot(a, a)); }

// The inverse of the symmetric 3x3 block (xx, yy, zz, xy, yz, xz) with the fixed components
// (mask 0) replaced by identity rows and columns, as 6 values in the same order; false when
// it is not positive definite (the node then falls back to Jacobi).
bool invert_block(const double a[6], const double mask[3], double out[6]) {
  double b[3][3] = {{a[0], a[3], a[5]}, {a[3], a[1], a[4]}, {a[5], a[4], a[2]}};
  for (int i = 0; i < 3; ++i)
    if (mask[i] == 0)
      for (int j = 0; j < 3; ++j) b[i][j] = b[j][i] = i == j ? 1.0 : 0.0;
  const double c00 = b[1][1] * b[2][2] - b[1][2] * b[2][1];
  const double c01 = b[1][2] * b[2][0] - b[1][0] * b[2][2];
  const double c02 = b[1][0] * b[2][1] - b[1][1] * b[2][0];
  const double det = b[0][0] * c00 + b[0][1] * c01 + b[0][2] * c02;
  if (!(b[0][0] > 0 && b[0][0] * b[1][1] - b[0][1] * b[1][0] > 0 && det > 0)) return false;  // Sylvester
  const double inv = 1.0 / det;
  out[0] = c00 * inv;
  out[1] = (b[0][0] * b[2][2] - b[0][2] * b[2][0]) * inv;
  out[2] = (b[0][0] * b[1][1] - b[0][1] * b[1][0]) * inv;
  out[3] = c01 * inv;                                           // (0, 1) = (1, 0)
  out[4] = (b[0][2] * b[1][0] - b[0][0] * b[1][2]) * inv;        // (1, 2)
  out[5] = c02 * inv;                                           // (0, 2)
  return true;
}

}  // namespace

const char* to_string(Preconditioner p) {
  return p == Preconditioner::jacobi ? "jacobi" : p == Preconditioner::block_jacobi ? "block-jacobi" : "two-level";
}
const char* to_string(NewtonStop s) {
  return s == NewtonStop::tolerance ? "tolerance" : s == NewtonStop::rounding_floor ? "rounding_floor" : "force_below_floor";
}

ImplicitSettings with_test_control(ImplicitSettings s) {
  const char* c = std::getenv("MPM_TEST_IMPLICIT_RETURN_VSTAR");
  if (c && std::string_view(c) == "1") s.return_vstar = true;
  return s;
}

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
  const double cg_tol = std::max(st.cg_tol, kCgFloor * eps);
  const double newton_tol = st.newton_tol;
  stats.newton_tol = newton_tol;
  stats.cg_tol = cg_tol;

  // Every element of these is written before it is read, so resizing within the capacity
  // costs nothing; the capacity gets an eighth of slack, since the active nodes change by a
  // few from one step to the next (a resize by one past the capacity would reallocate all).
  auto& [v, f, g, inert, diag, precond, x, r, z, p, Ap, Hp, vt, ft, gt, inert_t, vrel, off, block, mask, two_level] = ws;
  const bool blocks = st.preconditioner == Preconditioner::block_jacobi;
  for (std::vector<double>* a : {&v, &f, &g, &inert, &diag, &precond, &x, &r, &z, &p, &Ap, &Hp, &vt, &ft, &gt, &inert_t, &vrel}) {
    if (a->capacity() < n) a->reserve(n + n / 8 + 64);
    a->resize(n);
  }
  if (blocks) {
    off.resize(n);
    block.resize(2 * n);
  }
  boundary_mask(ops, params, mask);
  for (std::size_t i = 0; i < n; ++i) v[i] = vstar[i] * mask[i];
  const bool coarse = st.preconditioner == Preconditioner::two_level;
  if (coarse) {
    two_level.build(ops, params, m, mask);
  } else {  // Jacobi's diagonal (block-Jacobi's fallback too)
    ops.diagonal(diag);
    for (std::size_t i = 0; i < n; ++i) {
      const double d = m[i / 3] + dt2 * diag[i];
      precond[i] = mask[i] != 0 && d > 0 ? 1.0 / d : 0.0;
    }
  }
  if (blocks) {
    ops.off_diagonal(off);
    for (std::size_t s = 0; s < na; ++s) {
      const double a[6] = {m[s] + dt2 * diag[3 * s], m[s] + dt2 * diag[3 * s + 1], m[s] + dt2 * diag[3 * s + 2],
                           dt2 * off[3 * s], dt2 * off[3 * s + 1], dt2 * off[3 * s + 2]};
      double* b = &block[6 * s];
      if (!invert_block(a, &mask[3 * s], b)) {  // Jacobi for this node
        for (int c = 0; c < 3; ++c) b[c] = precond[3 * s + c];
        b[3] = b[4] = b[5] = 0;
      }
    }
  }
  // z = the preconditioner applied to r, in the free components.
  const auto precondition = [&](const std::vector<double>& rr, std::vector<double>& zz) {
    if (coarse) {
      two_level.apply(rr, zz);
      return;
    }
    if (!blocks) {
      for (std::size_t i = 0; i < n; ++i) zz[i] = precond[i] * rr[i];
      return;
    }
    for (std::size_t s = 0; s < na; ++s) {
      const double* b = &block[6 * s];
      const double r0 = rr[3 * s], r1 = rr[3 * s + 1], r2 = rr[3 * s + 2];
      zz[3 * s] = mask[3 * s] * (b[0] * r0 + b[3] * r1 + b[5] * r2);
      zz[3 * s + 1] = mask[3 * s + 1] * (b[3] * r0 + b[1] * r1 + b[4] * r2);
      zz[3 * s + 2] = mask[3 * s + 2] * (b[5] * r0 + b[4] * r1 + b[2] * r2);
    }
  };
  // The force depends on the velocities' differences only (sum_i N_i d_i = 0, Eq. 7), so it
  // is evaluated at v - v_ref, v_ref the mass-weighted mean of v*: a float variant's gathers
  // then round the body's motion relative to its drift, not the drift itself.
  double vref[3] = {0, 0, 0}, mass = 0;
  for (std::size_t s = 0; s < na; ++s) {
    mass += m[s];
    for (int a = 0; a < 3; ++a) vref[a] += m[s] * vstar[3 * s + a];
  }
  for (int a = 0; a < 3; ++a) vref[a] = mass > 0 ? vref[a] / mass : 0.0;
  const auto force = [&](const std::vector<double>& vv, std::vector<double>& ff) {
    for (std::size_t i = 0; i < n; ++i) vrel[i] = vv[i] - vref[i % 3];
    return ops.force(vrel, ff);
  };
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
  double velocity_floor = 0;  // set after the first force(): kVelocityFloor dt^2 |H dv|
  const auto rounding_floor = [&](const std::vector<double>& in, const std::vector<double>& ff) {
    return kForceFloor * eps * (norm(in) + dt * norm(ff)) + velocity_floor;
  };
  double kin = 0;
  double energy = force(v, f);
  {
    // The force's sensitivity to the velocities at their rounding level (signs alternate
    // pseudo-randomly, so that a uniform dv is not a rigid motion, which H ignores).
    for (std::size_t i = 0; i < n; ++i)
      p[i] = mask[i] * (eps * std::abs(vstar[i] - vref[i % 3]) + kDoubleEps * std::abs(vstar[i])) *
             (((i * 2654435761u) >> 7) & 1 ? 1.0 : -1.0);
    ops.hessian_action(p, Hp);
    velocity_floor = kVelocityFloor * dt2 * norm(Hp);
  }
  residual(v, f, g, inert, &kin);
  double phi = kin + energy;
  const double g0 = norm(g);  // |g(v*)| = dt |f(v*)| in the free components
  for (int k = 0; !st.return_vstar; ++k) {
    const double gn = norm(g), floor = rounding_floor(inert, f);
    stats.residual = g0 > 0 ? gn / g0 : 0.0;
    stats.floor = g0 > 0 ? floor / g0 : 0.0;
    if (gn <= newton_tol * g0) {
      stats.stop = NewtonStop::tolerance;
      break;
    }
    if (gn <= floor) {
      stats.stop = k == 0 ? NewtonStop::force_below_floor : NewtonStop::rounding_floor;
      break;
    }
    if (k >= st.max_newton)
      throw SimulationError(fmt::format("implicit: Newton did not converge in max_newton = {} iterations: relative "
                                        "residual {:.3e} (newton_tol = {:g}; the rounding floor is {:.3e}; |g| = {:.3e})",
                                        st.max_newton, stats.residual, newton_tol, stats.floor, gn));
    // PCG on (M + dt^2 H) x = -g, in the free components.
    std::fill(x.begin(), x.end(), 0.0);
    for (std::size_t i = 0; i < n; ++i) r[i] = -g[i];
    precondition(r, z);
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
      precondition(r, z);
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
      const double e_t = force(vt, ft);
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
