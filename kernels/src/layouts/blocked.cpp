#include "mpm/layouts/blocked.hpp"

#include "mpm/fp_env.hpp"

#include "mpm/math.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace mpm {

template <class T>
void BlockedStateT<T>::set_up(const SimParams& params, const Particles<double>& initial) {
  params_ = params;
  // Blocks cover the padded node box of the domain; the array gets 2 more nodes per axis
  // for the arenas of the last blocks.
  DenseGrid<T> shape;
  shape.allocate(params.domain, params.dx);
  std::array<int, 3> n;
  for (int a = 0; a < 3; ++a) {
    nblocks_[a] = (shape.n()[a] + kBlock[a] - 1) / kBlock[a];
    n[a] = nblocks_[a] * kBlock[a] + 2;
  }
  grid_.allocate(shape.lo(), n);
  cur_ = 0;
  parts_[0].assign_from(initial);
  parts_[1].resize(initial.size());  // jp = 1
  // The sort moves jp only for the plastic models (sort()); for the others jp is unused, and
  // 1 in both buffers keeps read_particles' "input order" true for it as well.
  if (!is_plastic(params.material.model)) std::fill_n(parts_[0].jp(), initial.size(), T(1));
  for (auto& o : order_) o.resize(initial.size());
  std::iota(order_[0].begin(), order_[0].end(), 0u);
  key_.resize(initial.size());
  start_.assign(std::size_t(nblocks_[0]) * nblocks_[1] * nblocks_[2] + 1, 0);
  binned_ = false;
}

template <class T>
std::array<int, 3> BlockedStateT<T>::block_origin(std::uint32_t b) const {
  const int bz = int(b % nblocks_[2]);
  const int by = int((b / nblocks_[2]) % nblocks_[1]);
  const int bx = int(b / (std::uint32_t(nblocks_[2]) * nblocks_[1]));
  return {grid_.lo()[0] + bx * kBlock[0], grid_.lo()[1] + by * kBlock[1], grid_.lo()[2] + bz * kBlock[2]};
}

template <class T>
void BlockedStateT<T>::sort() {
  if (binned_) return;
  const Particles<T>& in = parts_[cur_];
  const std::size_t n = in.size();
  const T inv_dx = T(1.0 / params_.dx);
  const auto lo = grid_.lo();
  // A parallel, stable counting sort: the particles are split into chunks; each chunk
  // computes its keys and its own histogram, an exclusive scan over (block, chunk) gives
  // each chunk its first slot in every block, and each chunk then places its particles in
  // input order. Only the scan, over blocks x chunks (not particles), is serial.
  const std::size_t nb = start_.size() - 1;
  const std::size_t chunks = std::max<std::size_t>(1, std::min<std::size_t>(64, n / (1 << 16)));
  const std::size_t per = (n + chunks - 1) / chunks;
  hist_.assign(chunks * nb, 0u);
  std::vector<char> chunk_sorted(chunks, 1);
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
    std::uint32_t* h = hist_.data() + c * nb;
    const std::size_t end = std::min(n, (c + 1) * per);
    for (std::size_t i = c * per; i < end; ++i) {
      // Block of the particle's base node, floor(x inv_dx - 0.5) as in the kernels. Clamped
      // into the grid so that binning never writes out of bounds; a particle outside the
      // domain would be wrong anyway, and simulate stops before one reaches a step.
      int bc[3];
      for (int a = 0; a < 3; ++a) {
        const T X = rounded(in.x(a)[i] * inv_dx) - T(0.5);  // exactly as stencil_at: math.hpp
        const T rel = std::floor(X) - T(lo[a]);
        const T cl = std::clamp(rel, T(0), T(nblocks_[a] * kBlock[a] - 1));
        bc[a] = (cl == cl ? int(cl) : 0) / kBlock[a];
      }
      key_[i] = (std::uint32_t(bc[0]) * nblocks_[1] + bc[1]) * nblocks_[2] + bc[2];
      ++h[key_[i]];
      if (i > c * per && key_[i] < key_[i - 1]) chunk_sorted[c] = 0;
    }
  });
  bool in_order = std::all_of(chunk_sorted.begin(), chunk_sorted.end(), [](char ok) { return ok; });
  for (std::size_t c = 1; c < chunks && in_order; ++c)
    if (c * per < n && key_[c * per] < key_[c * per - 1]) in_order = false;
  std::uint32_t running = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    start_[b] = running;
    for (std::size_t c = 0; c < chunks; ++c) {
      const std::uint32_t count = hist_[c * nb + b];
      hist_[c * nb + b] = running;  // now: the chunk's first slot in block b
      running += count;
    }
  }
  start_[nb] = running;
  if (!in_order) {
    std::vector<std::uint32_t>& dest = key_;  // each key is read once, then replaced by its destination
    tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
      std::uint32_t* next = hist_.data() + c * nb;
      const std::size_t end = std::min(n, (c + 1) * per);
      for (std::size_t i = c * per; i < end; ++i) dest[i] = next[key_[i]]++;
    });
    Particles<T>& out = parts_[1 - cur_];
    // One field at a time (streaming reads, scattered writes), fields in parallel. jp moves
    // only for the plastic models; elsewhere it is 1 in both buffers and never read.
    const int nf = is_plastic(params_.material.model) ? kNumFields : kCsvFields;
    tbb::parallel_for(0, nf + 1, [&](int f) {
      if (f == nf) {
        for (std::size_t i = 0; i < n; ++i) order_[1 - cur_][dest[i]] = order_[cur_][i];
        return;
      }
      const T* src = in.field(f);
      T* dst = out.field(f);
      for (std::size_t i = 0; i < n; ++i) dst[dest[i]] = src[i];
    });
    cur_ = 1 - cur_;
  }
  active_.clear();
  for (auto& c : colour_) c.clear();
  for (std::uint32_t b = 0; b < std::uint32_t(nb); ++b) {
    if (start_[b + 1] == start_[b]) continue;
    active_.push_back(b);
    const auto o = block_origin(b);
    const int c = (((o[0] - lo[0]) / kBlock[0]) & 1) << 2 | (((o[1] - lo[1]) / kBlock[1]) & 1) << 1 |
                  (((o[2] - lo[2]) / kBlock[2]) & 1);
    colour_[c].push_back(b);
  }
  binned_ = true;
}

template <class T>
void BlockedStateT<T>::load_arena(std::uint32_t b, T* arena) const {
  const auto o = block_origin(b);
  for (int i = 0; i < kArena[0]; ++i)
    for (int j = 0; j < kArena[1]; ++j) {
      const T* src = grid_.node(grid_.id(o[0] + i, o[1] + j, o[2]));
      T* dst = arena + (i * kArena[1] + j) * kArena[2] * 4;
      std::copy(src, src + kArena[2] * 4, dst);
    }
}

template <class T>
void BlockedStateT<T>::add_arena(std::uint32_t b, const T* arena) {
  const auto o = block_origin(b);
  for (int i = 0; i < kArena[0]; ++i)
    for (int j = 0; j < kArena[1]; ++j) {
      T* dst = grid_.node(grid_.id(o[0] + i, o[1] + j, o[2]));
      const T* src = arena + (i * kArena[1] + j) * kArena[2] * 4;
      for (int k = 0; k < kArena[2] * 4; ++k) dst[k] += src[k];
    }
}

template <class T>
void BlockedStateT<T>::for_each_block(std::span<const std::uint32_t> blocks, const std::function<void(std::uint32_t)>& f) {
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size()), [&](const auto& r) {
    const FlushSubnormals ftz;  // in each worker, as with_model does for the caller (fp_env.hpp)
    for (std::size_t i = r.begin(); i < r.end(); ++i) f(blocks[i]);
  });
}

template <class T>
void BlockedStateT<T>::read_particles(Particles<double>& out) const {
  const Particles<T>& in = parts_[cur_];
  if (out.size() != in.size()) out.resize(in.size());
  const auto& order = order_[cur_];
  for (int f = 0; f < kNumFields; ++f)
    for (std::size_t i = 0; i < in.size(); ++i) out.field(f)[order[i]] = in.field(f)[i];
}

template <class T>
void BlockedStateT<T>::read_grid(DenseGrid<double>& out) const {
  out.allocate(params_.domain, params_.dx);
  for (int i = out.lo()[0]; i < out.lo()[0] + out.n()[0]; ++i)
    for (int j = out.lo()[1]; j < out.lo()[1] + out.n()[1]; ++j)
      for (int k = out.lo()[2]; k < out.lo()[2] + out.n()[2]; ++k)
        for (int c = 0; c < 4; ++c) out.node(out.id(i, j, k))[c] = grid_.node(grid_.id(i, j, k))[c];
}

template <class T>
void BlockedStateT<T>::write_grid(const DenseGrid<double>& in) {
  grid_.clear();
  for (int i = in.lo()[0]; i < in.lo()[0] + in.n()[0]; ++i)
    for (int j = in.lo()[1]; j < in.lo()[1] + in.n()[1]; ++j)
      for (int k = in.lo()[2]; k < in.lo()[2] + in.n()[2]; ++k)
        if (grid_.in_range(i, j, k))
          for (int c = 0; c < 4; ++c) grid_.node(grid_.id(i, j, k))[c] = T(in.node(in.id(i, j, k))[c]);
}

template <class T>
std::size_t BlockedStateT<T>::bytes() const {
  return parts_[0].bytes() + parts_[1].bytes() + grid_.bytes() +
         sizeof(std::uint32_t) * (order_[0].size() + order_[1].size() + key_.size() + start_.size() + hist_.size());
}

template class BlockedStateT<float>;
template class BlockedStateT<double>;

}  // namespace mpm
