// The bookkeeping of the blocked implicit ops (implicit_f8.hpp), compiled for baseline
// x86-64 (kernels/src/implicit/implicit_blocked.cpp) like BlockedState, so that the
// ISA-specific variant file holds only the SIMD kernels.
//
// Particles: avx2-mls's bins (BlockedState, layouts/blocked.hpp), kept across steps. Each
// block's particles form batches of 8 (the last one partial), numbered block after block
// (first_batch), for the per-batch linearization the Hessian action reuses.
// Active nodes: the nodes of some particle's stencil, numbered in grid order (z fastest), as
// the reference (implicit_dense.hpp) numbers them. The solver's vectors (3 values per active
// node) cross into and out of dense 4-float node arrays of the bins' grid shape (in4, out4),
// which the kernels read and write through block arenas.
// begin_step: the bins' sort (a no-op unless the last finish_step moved the particles), the
// batches, the active nodes, and P2G of mass and momentum (no stress, the subclass's
// p2g_mass) in float.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "mpm/implicit/ops.hpp"
#include "mpm/layouts/blocked.hpp"

namespace mpm {

class ImplicitBlocked : public ImplicitOps {
 public:
  void set_up(const SimParams& params, const Particles<double>& initial) override;
  std::size_t begin_step() override;
  std::span<const double> node_mass() const override { return mass_; }
  std::span<const double> node_velocity() const override { return vstar_; }
  std::array<int, 3> node_index(std::size_t slot) const override;
  std::size_t particles() const override { return n_; }
  void read_particles(Particles<double>& out) const override { st_.read_particles(out); }

 protected:
  // The first batch of block b (batches of 8 particles from st_.first_particle(b) on).
  std::size_t first_batch(std::uint32_t b) const { return batch0_[b]; }
  std::size_t batches() const { return batches_; }
  // 32-byte aligned storage for one `bytes`-sized record per batch.
  void* batch_storage(std::size_t bytes);
  const float* in4() const { return in4_.data(); }
  float* out4() { return out4_.data(); }
  void to_node4(std::span<const double> a);  // the solver's vector into in4 (active nodes)
  void from_node4(std::span<double> a);      // out4 into the solver's vector; out4 zeroed again
  double& block_energy(std::uint32_t b) { return block_energy_[b]; }
  double total_energy() const;  // sum of block_energy over the blocks, in a fixed order
  // begin_step's P2G of mass and momentum (no stress) into st_.grid(), which it has zeroed:
  // node i receives N_i m_p (v_p + C_p d_i) (x, y, z) and N_i m_p (w); the subclass's SIMD.
  virtual void p2g_mass() = 0;

  SimParams params_;
  BlockedState st_;

 private:
  std::size_t n_ = 0;
  std::vector<std::uint32_t> active_;  // slot -> dense node id of the bins' grid
  std::vector<std::uint8_t> touched_;  // per dense node (begin_step's scratch, zero between steps)
  std::vector<std::uint32_t> batch0_;  // per block
  std::vector<double> block_energy_;   // per block
  std::size_t batches_ = 0;
  std::vector<double> mass_, vstar_;
  std::vector<float> in4_, out4_;
  std::vector<unsigned char> storage_;
};

}  // namespace mpm
