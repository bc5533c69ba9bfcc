// baseline-apic: the conventional MPM code that stands in for Tampubolon et al. 2017 in
// the paper's Table 2 (docs/design.md §4).
//
// APIC + gradN (docs/design.md §2): the momentum transfer m_i v_i += N_i m_p (v_p + C_p (x_i - x_p)),
// the force f_i = -V_p tau_p gradN_i, and F_p = (I + dt sum_i v_i gradN_i^T) F_p. Written
// the way such codes usually are: particles as an array of structs of Eigen fixed-size
// types, Eigen matrix-vector products in the 27-node loop, a dense grid of 4-float nodes,
// and no hand SIMD: the compiler's own optimization with AVX2 + FMA enabled, the same
// instruction set as the optimized variants it is compared with. The weights, the stress
// formula and the walk over the 27 nodes come from kernels/mpm; the algebra per node is
// Eigen's.
#include <Eigen/Dense>
#include <vector>

#include "mpm/grid.hpp"
#include "mpm/physics/grid_update.hpp"
#include "mpm/transfer.hpp"
#include "mpm/physics/transfer_kernels.hpp"
#include "mpm/target.hpp"

// The code of this file is compiled for AVX2 + FMA (a region of kernels/mpm/target.hpp);
// Eigen's own templates, included above, stay baseline code and are inlined into it.
namespace mpm {
MPM_TARGET_BEGIN
namespace baseline_apic {

using Vec3 = Eigen::Vector3f;
using Mat3 = Eigen::Matrix3f;

struct Particle {
  Vec3 x, v;
  Mat3 C, F;
  float mass, volume;
  float jp = 1.0f;
};

// The shared material code (kernels/mpm/physics/materials) on Eigen's matrices, through
// mpm::Mat3.
mpm::Mat3<float> to_mpm(const Mat3& m) {
  mpm::Mat3<float> r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = m(i, j);
  return r;
}
Mat3 to_eigen(const mpm::Mat3<float>& m) {
  Mat3 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = m(i, j);
  return r;
}

class BaselineApic final : public mpm::Transfer {
 public:
  void set_up(const mpm::SimParams& params, const mpm::Particles<double>& in) override {
    params_ = params;
    particles_.resize(in.size());
    for (std::size_t i = 0; i < in.size(); ++i) {
      Particle& p = particles_[i];
      for (int d = 0; d < 3; ++d) {
        p.x(d) = float(in.x(d)[i]);
        p.v(d) = float(in.v(d)[i]);
      }
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          p.C(r, c) = float(in.C(r, c)[i]);
          p.F(r, c) = float(in.F(r, c)[i]);
        }
      p.mass = float(in.mass()[i]);
      p.volume = float(in.volume()[i]);
      p.jp = float(in.jp()[i]);
    }
    grid_.allocate(params.domain, params.dx);
    time_ = 0.0;
  }

  void p2g() override {
    mpm::with_model(params_.material.model, [&]<mpm::Model Md>() { p2g_with<Md>(); });
  }
  void g2p() override {
    mpm::with_model(params_.material.model, [&]<mpm::Model Md>() { g2p_with<Md>(); });
  }

  template <mpm::Model Md>
  void p2g_with() {
    grid_.clear();
    const mpm::StepConstants<float, 2, Md> k(params_);
    for (const Particle& p : particles_) {
      const mpm::Stencil<float, 2> s = mpm::stencil_at<2>(p.x.data(), k.inv_dx);
      const Mat3 tau = [&] {  // linear on Eigen's matrices as before; the other models through mpm::Mat3
        if constexpr (Md == mpm::Model::linear)
          return Mat3(mpm::linear_kirchhoff(p.F, k.mu, k.lambda));
        else
          return to_eigen(mpm::kirchhoff<Md>(k.mat, to_mpm(p.F), p.jp));
      }();
      const Mat3 affine = p.mass * p.C;
      const Mat3 stress = -k.dt * p.volume * tau;
      const Vec3 mv = p.mass * p.v;
      mpm::for_each_node<true>(s, k, [&](const mpm::StencilNode<float>& n) {
        const Vec3 dmv = n.N * (mv + affine * Eigen::Map<const Vec3>(n.dpos)) + stress * Eigen::Map<const Vec3>(n.gN);
        Eigen::Map<Eigen::Vector4f> node(grid_.node(grid_.id(n.i, n.j, n.k)));
        node += Eigen::Vector4f(dmv(0), dmv(1), dmv(2), n.N * p.mass);
      });
    }
  }

  void grid_update() override {
    mpm::update_grid(grid_, params_, time_, &paths_, &bodies_);
    time_ += params_.dt;
  }

  template <mpm::Model Md>
  void g2p_with() {
    const mpm::StepConstants<float, 2, Md> k(params_);
    for (Particle& p : particles_) {
      const mpm::Stencil<float, 2> s = mpm::stencil_at<2>(p.x.data(), k.inv_dx);
      Vec3 v = Vec3::Zero();
      Mat3 B = Mat3::Zero(), G = Mat3::Zero();
      mpm::for_each_node<true>(s, k, [&](const mpm::StencilNode<float>& n) {
        const Eigen::Map<const Vec3> vi(grid_.node(grid_.id(n.i, n.j, n.k)));
        v += n.N * vi;
        B += n.N * vi * Eigen::Map<const Vec3>(n.dpos).transpose();
        G += vi * Eigen::Map<const Vec3>(n.gN).transpose();
      });
      p.v = v;
      p.C = k.m_inv * B;
      p.F = (Mat3::Identity() + k.dt * G) * p.F;
      if constexpr (mpm::projects(Md)) {
        mpm::Mat3<float> F = to_mpm(p.F);
        mpm::plastic_project<Md>(k.mat, F, p.jp);
        p.F = to_eigen(F);
      }
      p.x += k.dt * v;
    }
  }

  void read_particles(mpm::Particles<double>& out) const override {
    if (out.size() != particles_.size()) out.resize(particles_.size());
    for (std::size_t i = 0; i < particles_.size(); ++i) {
      const Particle& p = particles_[i];
      for (int d = 0; d < 3; ++d) {
        out.x(d)[i] = p.x(d);
        out.v(d)[i] = p.v(d);
      }
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          out.C(r, c)[i] = p.C(r, c);
          out.F(r, c)[i] = p.F(r, c);
        }
      out.mass()[i] = p.mass;
      out.volume()[i] = p.volume;
      out.jp()[i] = p.jp;
    }
  }
  void read_grid(mpm::DenseGrid<double>& out) const override { out.assign_from(grid_); }
  void write_grid(const mpm::DenseGrid<double>& in) override { grid_.assign_from(in); }
  std::size_t state_bytes() const override { return particles_.capacity() * sizeof(Particle) + grid_.bytes(); }
  // As the SoA variants' (mpm/traffic.hpp), but a particle is one struct: P2G reads all of
  // its lines, G2P reads and writes them all back.
  mpm::Traffic traffic() const override {
    mpm::Traffic t = mpm::soa_traffic(sizeof(float), 0, 0, grid_.nodes());
    t.p2g.per_particle = sizeof(Particle);
    t.g2p.per_particle = 2 * sizeof(Particle);
    return t;
  }

 private:
  mpm::SimParams params_;
  std::vector<Particle> particles_;
  mpm::DenseGrid<float> grid_;
};

std::unique_ptr<mpm::Transfer> make() { return std::make_unique<BaselineApic>(); }

}  // namespace baseline_apic
MPM_TARGET_END
}  // namespace mpm

namespace {
constexpr mpm::VariantInfo kInfo{
    "baseline-apic", mpm::Scheme::apic, "baseline", mpm::Layout::dense, mpm::Precision::f32, mpm::Isa::avx2,
    mpm::Threading::serial, "conventional APIC + gradN: AoS of Eigen types, dense grid, compiler SIMD only",
    &mpm::baseline_apic::make};
MPM_REGISTER_VARIANT(kInfo);
}  // namespace
