// The baseline half of the blocked implicit ops: mpm/implicit/implicit_blocked.hpp.
#include "mpm/implicit/implicit_blocked.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include "mpm/physics/materials/model.hpp"
#include "mpm/physics/transfer_kernels.hpp"

namespace mpm {

namespace {

constexpr int kOrder = 2;

template <class Fn>
void for_each_index(std::size_t n, Fn&& f) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
    for (std::size_t s = r.begin(); s < r.end(); ++s) f(s);
  });
}

}  // namespace

void ImplicitBlocked::set_up(const SimParams& params, const Particles<double>& initial) {
  params_ = params;
  n_ = initial.size();
  st_.set_up(params, initial);  // bins the particles
  const std::size_t nodes = st_.grid().nodes();
  in4_.assign(4 * nodes, 0.0f);
  out4_.assign(4 * nodes, 0.0f);
  touched_.assign(nodes, 0);
  active_.clear();
}

std::size_t ImplicitBlocked::begin_step() {
  st_.sort();
  const std::span<const std::uint32_t> blocks = st_.active_blocks();
  std::uint32_t last = 0;
  for (std::uint32_t b : blocks) last = std::max(last, b);
  batch0_.assign(std::size_t(last) + 1, 0);
  block_energy_.assign(batch0_.size(), 0.0);
  batches_ = 0;
  for (std::uint32_t b : blocks) {
    batch0_[b] = std::uint32_t(batches_);
    batches_ += (st_.end_particle(b) - st_.first_particle(b) + 7) / 8;
  }
  const DenseGrid<float>& g0 = st_.grid();
  const Particles<float>& ps = st_.particles();
  const float inv_dx = float(params_.inv_dx());
  // Every block marks its particles' stencils in its arena, then ORs the arena into
  // touched_, one colour at a time (the blocks of a colour share no node).
  for (int c = 0; c < 8; ++c)
    BlockedState::for_each_block(st_.colour(c), [&](std::uint32_t b) {
      std::uint8_t mark[kArenaValues / 4] = {};
      const auto o = st_.block_origin(b);
      for (std::uint32_t p = st_.first_particle(b); p < st_.end_particle(b); ++p) {
        const float x[3] = {ps.x(0)[p], ps.x(1)[p], ps.x(2)[p]};
        const Stencil<float, kOrder> s = stencil_at<kOrder>(x, inv_dx);
        const int a0 = arena_node(s.base[0] - o[0], s.base[1] - o[1], s.base[2] - o[2]);
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) mark[a0 + arena_node(i, j, k)] = 1;
      }
      for (int i = 0; i < kArena[0]; ++i)
        for (int j = 0; j < kArena[1]; ++j) {
          const std::size_t id = std::size_t(g0.id(o[0] + i, o[1] + j, o[2]));
          for (int k = 0; k < kArena[2]; ++k) touched_[id + std::size_t(k)] |= mark[arena_node(i, j, k)];
        }
    });
  // Numbered in grid order; touched_ is left zeroed for the next step.
  active_.clear();
  for (std::size_t id = 0; id < touched_.size(); ++id)
    if (touched_[id]) {
      touched_[id] = 0;
      active_.push_back(std::uint32_t(id));
    }
  const std::size_t na = active_.size();
  // Mass and momentum (P2G without stress) in float into the bins' grid.
  DenseGrid<float>& g = st_.grid();
  g.clear();
  p2g_mass();
  if (mass_.capacity() < na) {  // slack: the active nodes change by a few from step to step
    mass_.reserve(na + na / 8 + 64);
    vstar_.reserve(3 * (na + na / 8 + 64));
  }
  mass_.resize(na);
  vstar_.resize(3 * na);
  for_each_index(na, [&](std::size_t s) {
    const float* nd = g.node(std::ptrdiff_t(active_[s]));
    const float m = nd[3];
    mass_[s] = m;
    for (int r = 0; r < 3; ++r) vstar_[3 * s + r] = m > 0 ? double(nd[r] / m) + params_.dt * params_.gravity[r] : 0.0;
  });
  return na;
}

std::array<int, 3> ImplicitBlocked::node_index(std::size_t slot) const {
  const DenseGrid<float>& g = st_.grid();
  std::size_t id = active_[slot];
  std::array<int, 3> ijk;
  ijk[2] = int(id % std::size_t(g.n()[2])) + g.lo()[2];
  id /= std::size_t(g.n()[2]);
  ijk[1] = int(id % std::size_t(g.n()[1])) + g.lo()[1];
  ijk[0] = int(id / std::size_t(g.n()[1])) + g.lo()[0];
  return ijk;
}

void* ImplicitBlocked::batch_storage(std::size_t bytes) {
  const std::size_t need = batches_ * bytes + 32;
  if (storage_.size() < need) storage_.resize(need);
  const auto addr = reinterpret_cast<std::uintptr_t>(storage_.data());
  return reinterpret_cast<void*>((addr + 31) & ~std::uintptr_t(31));
}

void ImplicitBlocked::to_node4(std::span<const double> a) {
  for_each_index(active_.size(), [&](std::size_t s) {
    float* n = &in4_[4 * std::size_t(active_[s])];
    for (int r = 0; r < 3; ++r) n[r] = float(a[3 * s + r]);
  });
}

void ImplicitBlocked::from_node4(std::span<double> a) {
  for_each_index(active_.size(), [&](std::size_t s) {
    float* n = &out4_[4 * std::size_t(active_[s])];
    for (int r = 0; r < 3; ++r) a[3 * s + r] = n[r];
    n[0] = n[1] = n[2] = n[3] = 0.0f;
  });
}

double ImplicitBlocked::total_energy() const {
  double e = 0;
  for (std::uint32_t b : st_.active_blocks()) e += block_energy_[b];
  return e;
}

}  // namespace mpm
