// hessian_check: the checks of implicit MLS-MPM's force differential (docs/design.md §10) on a
// particle file.
//
//   hessian_check PARTICLES.csv [--variant=ref-mls] [--model=linear|corotated|neohookean]
//                 [--E=1e4] [--nu=0.3] [--dx=0.008] [--dt=1e-3] [--strain=0.05] [--seed=1]
//
// The particles (positions, F, mass, volume; their v and C are used only to make v*) are
// set up in the unit domain; the grid velocities v_0 are random with dt |C_p(v_0)| about
// --strain, the increments du random with |D^-1 N du d^T| about 1. Printed:
//   1. for h = 0.1, 0.05, ..., 0.1 / 2^9: the relative error |FD_h - H du| / |H du| of the
//      central difference FD_h = -(f(x + h du) - f(x - h du)) / (2 h), and the slope of
//      log(error) over log(h) fitted over the h where the error is above 100 times the
//      rounding of the difference (O(h^2): slope 2; linear is exactly linear in v, so its
//      error is rounding at every h and no slope is fitted);
//   2. the symmetry error |<a, H b> - <H a, b>| / (|a| |H b|) for random a, b;
//   3. the minimum Rayleigh quotient <a, H a> / <a, a> over random directions and single
//      node displacements, relative to the largest (H is positive semi-definite where the
//      energy is convex: translations are its null space);
//   4. linear only: |H (a + 3 b) - H a - 3 H b| / |H (a + 3 b)| (exact linearity).
// Exit status 0 when every check passes (slope >= 1.8 or, linear, every error <= 1e-8 in
// double; symmetry <= 1e-10; min Rayleigh quotient >= -1e-10), 1 when one fails, 2 for bad
// input; a float variant's differences show no slope (rounding / h everywhere): its best
// error must be <= 1e-3. A float variant's bounds are 1e5 times looser (linearity: 1e-5).
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <cmath>
#include <random>
#include <vector>

#include "mpm/harness/errors.hpp"
#include "mpm/harness/particle_io.hpp"
#include "mpm/implicit/ops.hpp"
#include "mpm/physics/materials/model.hpp"

namespace {

double dot(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
  return s;
}
double norm(const std::vector<double>& a) { return std::sqrt(dot(a, a)); }

struct Options {
  std::string file, variant = "ref-mls", model = "linear";
  double E = 1e4, nu = 0.3, dx = 0.008, dt = 1e-3, strain = 0.05;
  unsigned seed = 1;
};

int run(const Options& o) {
  mpm::SimParams p;
  p.dx = o.dx;
  p.dt = o.dt;
  p.E = o.E;
  p.nu = o.nu;
  p.gravity = {0, 0, 0};
  p.effects = mpm::EffectSet{};
  p.effects.gravity = false;
  bool found = false;
  for (int i = 0; i < mpm::kNumModels; ++i)
    if (o.model == mpm::to_string(mpm::Model(i))) {
      p.material.model = mpm::Model(i);
      found = true;
    }
  if (!found || !(o.model == "linear" || o.model == "corotated" || o.model == "neohookean"))
    throw mpm::UsageError(fmt::format("--model: '{}' has no stress differential; valid: {}", o.model, mpm::kImplicitModels));
  if (!mpm::model_built(p.material.model)) throw mpm::ModelNotBuilt(p.material.model);
  if (!(o.dx > 0) || !(o.dt > 0) || !(o.E > 0) || !(o.nu >= 0 && o.nu < 0.5) || !(o.strain > 0))
    throw mpm::UsageError("--dx, --dt, --E and --strain must be positive, --nu in [0, 0.5)");
  const mpm::Particles<double> ps = mpm::read_particle_csv(o.file);
  if (ps.size() == 0) throw mpm::UsageError(o.file + ": no particles");
  if (auto bad = mpm::find_bad_particle(ps, p.domain))
    throw mpm::UsageError(fmt::format("{}: particle {} (data row {}): {}", o.file, bad->index, bad->index + 1, bad->what));
  const mpm::ImplicitInfo* info = mpm::find_implicit(o.variant);
  auto ops = mpm::make_implicit(o.variant);
  const bool f32 = info->precision == mpm::Precision::f32;
  ops->set_up(p, ps);
  const std::size_t na = ops->begin_step(), n = 3 * na;
  fmt::print("hessian_check: {} particles, {} active nodes, variant {}, model {}, E = {:g}, nu = {:g}, dx = {:g}, dt = {:g}\n",
             ps.size(), na, o.variant, o.model, o.E, o.nu, o.dx, o.dt);

  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const auto random_vec = [&](double scale) {
    std::vector<double> a(n);
    for (double& x : a) x = scale * U(rng);
    return a;
  };
  // dt |C| = dt 4/dx^2 |sum N v d^T| ~ dt 4/dx^2 (dx/2) |v|: |v| ~ strain dx / (2 dt).
  const std::vector<double> v0 = random_vec(o.strain * o.dx / (2 * o.dt));
  const std::vector<double> du = random_vec(o.dx / 2);
  std::vector<double> f0(n), Hdu(n), fp(n), fm(n), vp(n), vm(n);
  ops->force(v0, f0);
  ops->hessian_action(du, Hdu);
  const double hn = norm(Hdu);
  // Symmetry, Rayleigh quotients, linearity: all at v0 (the point force() linearized at).
  const std::vector<double> a = random_vec(1.0), b = random_vec(1.0);
  std::vector<double> Ha(n), Hb(n), Hab(n), ab(n);
  ops->hessian_action(a, Ha);
  ops->hessian_action(b, Hb);
  const double sym = std::abs(dot(a, Hb) - dot(Ha, b)) / (norm(a) * norm(Hb));
  double qmin = INFINITY, qmax = 0;
  std::vector<double> d(n), Hd(n);
  for (int t = 0; t < 24; ++t) {
    if (t < 12) {
      d = random_vec(1.0);
    } else {  // one node moved along one axis
      std::fill(d.begin(), d.end(), 0.0);
      d[std::size_t(rng() % n)] = 1.0;
    }
    ops->hessian_action(d, Hd);
    const double q = dot(d, Hd) / dot(d, d);
    qmin = std::min(qmin, q);
    qmax = std::max(qmax, q);
  }
  for (std::size_t i = 0; i < n; ++i) ab[i] = a[i] + 3 * b[i];
  ops->hessian_action(ab, Hab);
  double lin_err = 0;
  for (std::size_t i = 0; i < n; ++i) lin_err += std::pow(Hab[i] - Ha[i] - 3 * Hb[i], 2);
  lin_err = std::sqrt(lin_err) / norm(Hab);

  // Finite differences (each force() call re-linearizes, so they come last).
  const bool linear = o.model == "linear";
  const double eps = f32 ? 6e-8 : 1.1e-16;
  fmt::print("\n  {:>10}  {:>12}  {:>12}\n", "h", "rel. error", "rounding");
  std::vector<double> lh, le;
  double max_err = 0, min_err = INFINITY;
  double h = 0.1;
  for (int k = 0; k < 10; ++k, h *= 0.5) {
    for (std::size_t i = 0; i < n; ++i) {
      vp[i] = v0[i] + h * du[i] / o.dt;
      vm[i] = v0[i] - h * du[i] / o.dt;
    }
    ops->force(vp, fp);
    ops->force(vm, fm);
    double e2 = 0, fscale = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double fd = -(fp[i] - fm[i]) / (2 * h);
      e2 += (fd - Hdu[i]) * (fd - Hdu[i]);
      fscale += fp[i] * fp[i];
    }
    const double err = std::sqrt(e2) / hn;
    const double rounding = eps * std::sqrt(fscale) / (h * hn);
    fmt::print("  {:>10.4e}  {:>12.4e}  {:>12.4e}\n", h, err, rounding);
    max_err = std::max(max_err, err);
    min_err = std::min(min_err, err);
    if (err > 100 * rounding) {
      lh.push_back(std::log(h));
      le.push_back(std::log(err));
    }
  }
  double slope = NAN;
  if (lh.size() >= 3) {
    double mx = 0, my = 0;
    for (std::size_t i = 0; i < lh.size(); ++i) {
      mx += lh[i];
      my += le[i];
    }
    mx /= double(lh.size());
    my /= double(lh.size());
    double sxy = 0, sxx = 0;
    for (std::size_t i = 0; i < lh.size(); ++i) {
      sxy += (lh[i] - mx) * (le[i] - my);
      sxx += (lh[i] - mx) * (lh[i] - mx);
    }
    slope = sxy / sxx;
  }
  const double loose = f32 ? 1e5 : 1.0;
  bool ok = true;
  fmt::print("\n");
  if (linear) {
    const bool pass = max_err <= 1e-8 * loose;
    ok = ok && pass;
    fmt::print("fd: linear material: the force is linear in v, the error is rounding at every h: max {:.3e} [{}]\n",
               max_err, pass ? "PASS" : "FAIL");
  } else {
    // A float variant's central differences are float rounding / h at every h (its force's
    // node sums cancel): no slope shows; its best h must still agree to 1e-3.
    const bool pass = std::isfinite(slope) ? slope >= 1.8 : f32 ? min_err <= 1e-3 : max_err <= 1e-8;
    ok = ok && pass;
    if (std::isfinite(slope))
      fmt::print("fd: slope of log(error) over log(h): {:.3f} over {} values of h (O(h^2): 2) [{}]\n", slope, lh.size(),
                 pass ? "PASS" : "FAIL");
    else
      fmt::print("fd: the error is at rounding for every h (min {:.3e}, max {:.3e}): no slope{} [{}]\n", min_err, max_err,
                 f32 ? " (float: check the slope with --variant=ref-mls)" : "", pass ? "PASS" : "FAIL");
  }
  {
    const bool pass = sym <= 1e-10 * loose;
    ok = ok && pass;
    fmt::print("symmetry: |<a,Hb> - <Ha,b>| / (|a| |Hb|) = {:.3e} [{}]\n", sym, pass ? "PASS" : "FAIL");
  }
  {
    const bool pass = qmin >= -1e-10 * loose * qmax;
    ok = ok && pass;
    fmt::print("rayleigh: min <d,Hd>/<d,d> = {:.6e}, max {:.6e}, min/max = {:.3e} over 24 directions [{}]\n", qmin, qmax,
               qmin / qmax, pass ? "PASS" : "FAIL");
  }
  if (linear) {
    const bool pass = lin_err <= (f32 ? 1e-5 : 1e-12);
    ok = ok && pass;
    fmt::print("linearity: |H(a+3b) - Ha - 3Hb| / |H(a+3b)| = {:.3e} [{}]\n", lin_err, pass ? "PASS" : "FAIL");
  }
  fmt::print("hessian_check: {}\n", ok ? "all checks pass" : "a check FAILED");
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Checks implicit MLS-MPM's force differential (Hessian action) on a particle file."};
  Options o;
  app.add_option("particles", o.file, "particle CSV (docs/design.md §6 columns)")->required();
  app.add_option("--variant", o.variant, "variant whose implicit ops to check")->capture_default_str();
  app.add_option("--model", o.model, "linear, corotated or neohookean")->capture_default_str();
  app.add_option("--E", o.E, "Young's modulus")->capture_default_str();
  app.add_option("--nu", o.nu, "Poisson's ratio")->capture_default_str();
  app.add_option("--dx", o.dx, "grid spacing (the domain is the unit cube)")->capture_default_str();
  app.add_option("--dt", o.dt, "time step")->capture_default_str();
  app.add_option("--strain", o.strain, "size of dt C_p at the linearization point")->capture_default_str();
  app.add_option("--seed", o.seed, "random seed")->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return 2;
  }
  try {
    return run(o);
  } catch (const mpm::UsageError& e) {
    fmt::print(stderr, "hessian_check: error: {}\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    fmt::print(stderr, "hessian_check: error: {}\n", e.what());
    return 2;
  }
}
