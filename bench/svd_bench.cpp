// svd_bench: the 3x3 kernels of the materials alone (matrix_kernels.hpp), in ns per matrix,
// useful FLOPs per matrix and utilization of the measured FMA peak, next to Eigen's
// JacobiSVD<Matrix3f>. Each kernel is checked against the double-precision SVD before it is
// timed (a failure is exit 1); kernels are timed in interleaved rounds (one sample of each
// per round), and each median comes with its 95 % interval (order statistics, stats.hpp).
// Subnormals are flushed (FTZ and DAZ), as in the variants.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "matrix_kernels.hpp"
#include "mpm/fp_env.hpp"
#include "mpm/harness/peak.hpp"
#include "mpm/harness/random_matrices.hpp"
#include "mpm/harness/stats.hpp"
#include "mpm/harness/sysinfo.hpp"
#include "mpm/math.hpp"
#include "mpm/physics/materials/svd3.hpp"
#include "mpm/transfer.hpp"

namespace {

using bench::MatrixKernel;
using bench::MatrixOp;
using bench::MatrixOut;
using bench::MatrixSet;
using mpm::Mat3;

const std::map<std::string, std::pair<double, double>> kInputs = {
    {"elastic", {0.7, 1.4}},   // singular values of an elastic body: the corotated scenes
    {"deformed", {0.3, 3.0}},  // strongly deformed (snow and sand past yield, a squashed jelly)
    {"random", {0, 0}},        // entries uniform in [-1, 1]: half of them inverted (det < 0)
    // One step after an SVD, with its V as the warm start's guess: F = (I + E) U Sigma V^T,
    // E's entries uniform in [-kStepStrain, kStepStrain] (dt |grad v|).
    {"step", {0.7, 1.4}},         // an elastic body's next step
    {"sand-step", {0.98, 1.02}},  // a sand bed's: elastic strains of a few per mille, nearly repeated sigma
};
double kStepStrain = 1e-3;  // --step-strain

MatrixSet make_inputs(const std::string& kind, std::size_t n) {
  std::mt19937_64 g(2018);
  std::uniform_real_distribution<double> u(0, 1);
  const auto [lo, hi] = kInputs.at(kind);
  MatrixSet m;
  m.n = n;
  for (int e = 0; e < 9; ++e) m.f[e].resize(n), m.d[e].resize(n);
  for (int e = 0; e < 4; ++e) {
    m.qf[e].assign(n, e == 0 ? 1.0f : 0.0f), m.qd[e].assign(n, e == 0 ? 1.0 : 0.0);
    m.rf[e] = m.qf[e], m.rd[e] = m.qd[e];
  }
  const bool step = kind == "step" || kind == "sand-step";
  for (std::size_t i = 0; i < n; ++i) {
    Mat3<double> F;
    if (kind == "random") {
      for (int e = 0; e < 9; ++e) F(e / 3, e % 3) = 2 * u(g) - 1;
    } else if (step) {
      double s[3];
      for (double& x : s) x = lo * std::pow(hi / lo, u(g));
      const std::array<double, 4> q = mpm::random_unit_quaternion(g);
      const Mat3<double> V = mpm::rotation_of_quaternion(q[0], q[1], q[2], q[3]);
      Mat3<double> E = Mat3<double>::identity();
      for (int e = 0; e < 9; ++e) E(e / 3, e % 3) += kStepStrain * (2 * u(g) - 1);
      const std::array<double, 4> qu = mpm::random_unit_quaternion(g);  // random_rotation's draw
      F = mpm::matmul(E, mpm::mul_udvt(mpm::rotation_of_quaternion(qu[0], qu[1], qu[2], qu[3]), s, V));
      // The last step's polar rotation U V^T: the quaternion qu (x) conj(q).
      const double r[4] = {qu[0] * q[0] + qu[1] * q[1] + qu[2] * q[2] + qu[3] * q[3],
                           -qu[0] * q[1] + qu[1] * q[0] - (qu[2] * q[3] - qu[3] * q[2]),
                           -qu[0] * q[2] + qu[2] * q[0] - (qu[3] * q[1] - qu[1] * q[3]),
                           -qu[0] * q[3] + qu[3] * q[0] - (qu[1] * q[2] - qu[2] * q[1])};
      for (int e = 0; e < 4; ++e) {
        m.qd[e][i] = double(m.qf[e][i] = float(q[e]));
        m.rd[e][i] = double(m.rf[e][i] = float(r[e]));
      }
    } else {
      double s[3];
      for (double& x : s) x = lo * std::pow(hi / lo, u(g));
      F = mpm::with_singular_values(g, s[0], s[1], s[2]);
    }
    for (int e = 0; e < 9; ++e) {
      m.f[e][i] = float(F(e / 3, e % 3));
      m.d[e][i] = double(m.f[e][i]);  // the same matrices in both precisions
    }
  }
  return m;
}

template <class S>
Mat3<double> at(const std::vector<S> (&a)[21], std::size_t i, int first) {
  Mat3<double> M;
  for (int e = 0; e < 9; ++e) M(e / 3, e % 3) = double(a[first + e][i]);
  return M;
}

// The kernel's largest error on the inputs: reconstruction |U Sigma V^T - F| / max|F| (and
// |sigma - sigma_ref| / sigma_0 but for Eigen) for an SVD, |R - R_ref| for a rotation, against
// the double SVD of the same (float-rounded) matrices.
template <class S>
double max_error(const MatrixKernel& k, const MatrixSet& m, const std::vector<S> (&o)[21]) {
  double worst = 0;
  for (std::size_t i = 0; i < m.n; ++i) {
    Mat3<double> F;
    double scale = 0;
    for (int e = 0; e < 9; ++e) scale = std::max(scale, std::fabs(F(e / 3, e % 3) = m.d[e][i]));
    const mpm::Svd3<double> ref = mpm::svd3(F);
    if (k.op == MatrixOp::svd || k.op == MatrixOp::svd_warm) {
      const double s[3] = {double(o[18][i]), double(o[19][i]), double(o[20][i])};
      const Mat3<double> back = mpm::mul_udvt(at(o, i, 0), s, at(o, i, 9));
      for (int e = 0; e < 9; ++e) worst = std::max(worst, std::fabs(back(e / 3, e % 3) - F(e / 3, e % 3)) / scale);
      if (k.type != "eigen-f32")
        for (int c = 0; c < 3; ++c) worst = std::max(worst, std::fabs(s[c] - ref.sigma[c]) / ref.sigma[0]);
    } else {
      const Mat3<double> R = at(o, i, 0), Rr = mpm::mul_abt(ref.U, ref.V);
      for (int e = 0; e < 9; ++e) worst = std::max(worst, std::fabs(R(e / 3, e % 3) - Rr(e / 3, e % 3)));
    }
  }
  return worst;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Row {
  const MatrixKernel* k;
  std::vector<double> ns;  // per matrix, one per round
  int reps = 1;
  double error = 0, flops = 0;
  double sweeps = 0;  // svd_warm: Jacobi sweeps per batch, on average; rotation_warm: Newton iterations
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "svd_bench: the materials' 3x3 SVD and polar rotation on every number type (float, double, F8, F16, D4,\n"
      "and two batches in flight: f8x2, f16x2, d4x2), in ns per matrix with 95 % intervals, useful FLOPs per\n"
      "matrix (the FLOP counter's convention) and the share of this machine's measured FMA peak, next to Eigen's\n"
      "JacobiSVD<Matrix3f>. Every kernel is checked against the double SVD first. One thread."};
  std::vector<std::string> kernel_names = {"all"};
  std::string input = "elastic", csv;
  std::size_t matrices = 8192;
  int rounds = 21;
  double sample_ms = 20;
  bool list = false;
  app.add_option("--kernels", kernel_names, "comma-separated kernel names, or 'all' (see --list)")->delimiter(',');
  app.add_option("--input", input, "the matrices: elastic (singular values in [0.7, 1.4]), deformed ([0.3, 3]), "
                                   "random (entries in [-1, 1], half inverted); step and sand-step: one step "
                                   "(I + E) F after an SVD of F, E's entries in [-1e-3, 1e-3], F's singular values "
                                   "in [0.7, 1.4] and [0.98, 1.02], the SVD's V the guess of the svd3-warm kernels "
                                   "and its U V^T that of the rotation-warm kernels (on the other inputs their guess "
                                   "is the identity: the cold start)")
      ->check(CLI::IsMember({"elastic", "deformed", "random", "step", "sand-step"}));
  app.add_option("--step-strain", kStepStrain, "the step inputs' |E_ij| bound (dt |grad v|)")->check(CLI::Range(0.0, 0.5));
  app.add_option("--matrices", matrices, "matrices per pass (rounded up to a multiple of 64; 8192 stay in L2)")
      ->check(CLI::Range(64, 1 << 22));
  app.add_option("--rounds", rounds, "interleaved rounds: samples per kernel")->check(CLI::Range(5, 1000));
  app.add_option("--sample-ms", sample_ms, "length of one sample in ms")->check(CLI::Range(1.0, 1000.0));
  app.add_option("--csv", csv, "write the rows to this CSV file (atomically)");
  app.add_flag("--list", list, "list the kernels this processor runs and exit");
  CLI11_PARSE(app, argc, argv);
  matrices = (matrices + 63) / 64 * 64;

  std::vector<MatrixKernel> all = bench::matrix_kernels_scalar();
  if (mpm::isa_available(mpm::Isa::avx2))
    for (auto& k : bench::matrix_kernels_avx2()) all.push_back(k);
  if (mpm::isa_available(mpm::Isa::avx512))
    for (auto& k : bench::matrix_kernels_avx512()) all.push_back(k);
  if (list) {
    for (const auto& k : all) fmt::print("{:<26} {:<16} {:<10} {:<7} lanes {}\n", k.name, mpm::to_string(k.op), k.type,
                                         mpm::to_string(k.isa), k.lanes);
    return 0;
  }
  std::vector<Row> rows;
  if (kernel_names == std::vector<std::string>{"all"}) {
    for (const auto& k : all) rows.push_back(Row{&k, {}});
  } else {
    for (const std::string& name : kernel_names) {
      const auto it = std::find_if(all.begin(), all.end(), [&](const MatrixKernel& k) { return k.name == name; });
      if (it == all.end()) {
        std::string names;
        for (const auto& k : all) names += (names.empty() ? "" : ", ") + k.name;
        fmt::print(stderr, "svd_bench: unknown kernel '{}' in --kernels (this processor runs: {})\n", name, names);
        return 2;
      }
      rows.push_back(Row{&*it, {}});
    }
  }

  // As in every variant's P2G and G2P (fp_env.hpp): the SVD's converged Jacobi terms are
  // subnormal, and each operation on one costs a microcode assist on Intel processors.
  const mpm::FlushSubnormals ftz;
  const MatrixSet in = make_inputs(input, matrices);
  MatrixOut out;
  out.resize(matrices);
  fmt::print("svd_bench: {} ({} threads), {} {} matrices per pass, {} rounds of {} ms samples\n", mpm::cpu_model(),
             mpm::hardware_threads(), matrices, input, rounds, sample_ms);

  // Check, count (useful FLOPs per matrix, averaged over the inputs), calibrate.
  int failed = 0;
  const auto flops_of = [&](MatrixOp op, int sweeps) {
    double sum = 0;
    for (std::size_t i = 0; i < matrices; ++i) {
      double F[9], q[4];
      for (int e = 0; e < 9; ++e) F[e] = in.d[e][i];
      for (int e = 0; e < 4; ++e) q[e] = op == MatrixOp::rotation_warm ? in.rd[e][i] : in.qd[e][i];
      sum += mpm::count_matrix_flops(op, F, sweeps, q);
    }
    return sum / double(matrices);
  };
  for (Row& r : rows) {
    bench::g_warm_sweeps = {};
    r.k->run(in, out);
    r.error = r.k->is_double ? max_error(*r.k, in, out.d) : max_error(*r.k, in, out.f);
    const bool is_svd = r.k->op == MatrixOp::svd || r.k->op == MatrixOp::svd_warm;
    const double tol = (r.k->is_double ? 1e-12 : 1e-5) * (is_svd ? 1 : 20);
    if (r.k->judged && !(r.error <= tol)) {
      fmt::print(stderr, "svd_bench: FAIL {}: error {:.2e} on {} matrices, tolerance {:.0e}\n", r.k->name, r.error, input,
                 tol);
      ++failed;
    }
    if (r.k->op == MatrixOp::svd_warm || r.k->op == MatrixOp::rotation_warm) {
      // The sweeps (iterations) its batches ran, on average: FLOPs are linear in them.
      r.sweeps = double(bench::g_warm_sweeps.sweeps) / double(std::max(1L, bench::g_warm_sweeps.batches));
      const int k0 = std::max(r.k->op == MatrixOp::rotation_warm ? 1 : 0, int(r.sweeps));
      const double f0 = flops_of(r.k->op, k0);
      r.flops = f0 + (r.sweeps - k0) * (flops_of(r.k->op, k0 + 1) - f0);
    } else {
      r.flops = r.k->type == "eigen-f32" ? 0 : flops_of(r.k->op, r.k->sweeps);
    }
    const double t0 = now_s();
    r.k->run(in, out);
    r.reps = std::max(1, int(std::ceil(sample_ms * 1e-3 / std::max(now_s() - t0, 1e-7))));
  }
  if (failed) return 1;

  const double t_start = now_s();
  for (int round = 0; round < rounds; ++round) {
    for (Row& r : rows) {
      const double t0 = now_s();
      for (int rep = 0; rep < r.reps; ++rep) r.k->run(in, out);
      r.ns.push_back((now_s() - t0) * 1e9 / (double(r.reps) * double(matrices)));
    }
    fmt::print(stderr, "\rsvd_bench: round {}/{} ({:.0f} s)", round + 1, rounds, now_s() - t_start);
  }
  fmt::print(stderr, "\n");

  std::map<mpm::Isa, mpm::Peak> peaks;
  for (const Row& r : rows)
    if (!peaks.count(r.k->isa)) peaks[r.k->isa] = mpm::measure_peak(r.k->isa, 1);
  double eigen_ns = 0;
  for (const Row& r : rows)
    if (r.k->type == "eigen-f32") eigen_ns = mpm::median(r.ns);

  fmt::print("\n{:<26} {:>9} {:>19} {:>8} {:>8} {:>8} {:>9} {:>9}\n", "kernel", "ns/matrix", "95 % interval",
             "FLOPs", "GFLOP/s", "of peak", "vs Eigen", "max error");
  const std::string rev = mpm::git_revision(), cpu = mpm::cpu_model(), date = mpm::utc_now();
  std::string body =
      "kernel,op,type,isa,lanes,input,matrices,samples,ns_per_matrix,ci_low,ci_high,flops_per_matrix,gflops,"
      "peak_gflops,peak_source,utilization,speedup_vs_eigen,max_error,judged,sweeps,iterations,git_revision,cpu,date\n";
  for (const Row& r : rows) {
    const double med = mpm::median(r.ns);
    const mpm::MedianInterval ci = mpm::median_interval(r.ns);
    const mpm::Peak& pk = peaks[r.k->isa];
    const double gflops = r.flops / med;
    const double util = r.flops > 0 ? gflops / pk.gflops : 0;
    const double speedup = eigen_ns > 0 ? eigen_ns / med : 0;
    // Jacobi sweeps a batch ran: the warm start's average, the fixed count of the others that
    // take an SVD (polar-svd; rotation-newton only for its inverted lanes: none given).
    const bool warm_rotation = r.k->op == MatrixOp::rotation_warm;
    const bool takes_svd = r.k->op != MatrixOp::rotation_newton && !warm_rotation && r.k->type != "eigen-f32";
    const double sweeps = r.k->op == MatrixOp::svd_warm ? r.sweeps : r.k->sweeps > 0 ? r.k->sweeps : mpm::kSvdSweeps;
    fmt::print("{:<26} {:>9.2f} {:>19} {:>8.0f} {:>8.2f} {:>7.1f}% {:>8.2f}x {:>9.1e}{}{}\n", r.k->name, med,
               ci.exists ? fmt::format("[{:.2f}, {:.2f}]", ci.low, ci.high) : "-", r.flops, gflops, 100 * util, speedup,
               r.error, r.k->judged ? "" : " (not judged)",
               r.k->op == MatrixOp::svd_warm ? fmt::format(" ({:.2f} sweeps)", sweeps)
               : warm_rotation              ? fmt::format(" ({:.2f} iterations)", r.sweeps)
                                            : "");
    body += fmt::format("{},{},{},{},{},{},{},{},{:.4f},{:.4f},{:.4f},{:.1f},{:.3f},{:.2f},{},{:.4f},{:.3f},{:.2e},{},{},{},{},\"{}\",{}\n",
                        r.k->name, mpm::to_string(r.k->op), r.k->type, mpm::to_string(r.k->isa), r.k->lanes, input,
                        matrices, r.ns.size(), med, ci.low, ci.high, r.flops, gflops, pk.gflops, pk.source, util, speedup,
                        r.error, r.k->judged ? "yes" : "no", takes_svd ? fmt::format("{:.2f}", sweeps) : "",
                        warm_rotation ? fmt::format("{:.2f}", r.sweeps) : "", rev, cpu, date);
  }
  for (const auto& [isa, pk] : peaks)
    fmt::print("peak {}: {:.1f} GFLOP/s ({}, {})\n", mpm::to_string(isa), pk.gflops, pk.kernel, pk.source);
  fmt::print("FLOPs: {}\n", mpm::flop_convention());
  if (!csv.empty()) {
    const std::string tmp = csv + ".tmp";
    std::ofstream(tmp) << body;
    std::filesystem::rename(tmp, csv);
    fmt::print("wrote {}\n", csv);
  }
  return 0;
}
