#include "mpm/layouts/blocked.hpp"

#include "mpm/fp_env.hpp"

#include "mpm/math.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>

namespace mpm {

namespace {
constexpr std::uint32_t kBlockVolume = std::uint32_t(kBlock[0] * kBlock[1] * kBlock[2]);
constexpr std::uint32_t kSlotAlign = 16;  // block ranges start on 64 bytes (float)
std::uint32_t round_slots(std::size_t v) { return std::uint32_t((v + kSlotAlign - 1) / kSlotAlign * kSlotAlign); }
// Slots a block gets at a rebuild (or when it moves to the reserve) for `count` particles:
// an eighth more, at least 16, so that a step's arrivals usually fit.
std::uint32_t slots_for(std::size_t count) { return count == 0 ? 0 : round_slots(count + count / 8 + kSlotAlign); }
// Slots a block gets when it outgrows its own and moves to the reserve: half as many again
// and at least 64 more, so that a block a body is moving into moves a few times, not every step.
std::uint32_t grown_slots_for(std::size_t count) { return round_slots(count + count / 2 + 4 * kSlotAlign); }
// The parallel passes split the particles into this many chunks: a function of n only, so
// that the layout (and every sum over it) does not depend on the thread count.
std::size_t chunks_for(std::size_t n) { return std::max<std::size_t>(1, std::min<std::size_t>(64, n / (1 << 16))); }
}  // namespace

template <class T>
void BlockedStateT<T>::set_up(const SimParams& params, const Particles<double>& initial, bool carry_stress) {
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
  const std::size_t nb = std::size_t(nblocks_[0]) * nblocks_[1] * nblocks_[2];
  n_ = initial.size();
  // Slots: every block's particles with their slack (slots_for: at most c + c/8 + 31 for c
  // particles), and a reserve of an eighth of the particles (at least four grown blocks of
  // 8 particles per base node) for blocks that outgrow theirs.
  // Occupied blocks are at most n and at most nb.
  const std::size_t reserve = std::max<std::size_t>(n_ / 8, 4 * grown_slots_for(std::min<std::size_t>(n_, 8 * kBlockVolume)));
  const std::size_t slots = round_slots(n_ + n_ / 8 + 2 * kSlotAlign * std::min(nb, n_) + reserve);
  parts_.resize(slots, carry_stress && carries_stress(params.material.model) ? kMaxFields : kNumFields);  // zeros, jp = 1
  for (int f = 0; f < kNumFields; ++f) std::copy_n(initial.field(f), n_, parts_.field(f));
  // The sort moves jp only for the plastic models (moved_fields); for the others jp is 1 in
  // every slot, as read_particles reports it.
  if (!is_plastic(params.material.model)) std::fill_n(parts_.jp(), slots, T(1));
  order_.resize(slots);
  std::iota(order_.begin(), order_.begin() + n_, 0u);
  slot_block_.resize(slots);
  begin_.assign(nb, 0);
  count_.assign(nb, 0);
  cap_.assign(nb, 0);
  reserve_ = 0;
  stats_ = {};
  // Until the first sort, the particles sit in slots 0 .. n-1 in input order, outside any
  // block: rebuild() reads them from there.
  seq_.resize(n_);
  std::iota(seq_.begin(), seq_.end(), 0u);
  rebuild();
  binned_ = true;  // the first binning is part of set-up, not of a step
}

template <class T>
std::array<int, 3> BlockedStateT<T>::block_origin(std::uint32_t b) const {
  const int bz = int(b % nblocks_[2]);
  const int by = int((b / nblocks_[2]) % nblocks_[1]);
  const int bx = int(b / (std::uint32_t(nblocks_[2]) * nblocks_[1]));
  return {grid_.lo()[0] + bx * kBlock[0], grid_.lo()[1] + by * kBlock[1], grid_.lo()[2] + bz * kBlock[2]};
}

template <class T>
int BlockedStateT<T>::moved_fields() const {
  return is_plastic(params_.material.model) ? parts_.fields() : kCsvFields;
}

// The block of the particle's base node, floor(x inv_dx - 0.5) as in the kernels, and the
// base node's place in the block. Clamped into the grid so that binning never writes out of
// bounds; a particle outside the domain would be wrong anyway, and simulate stops before one
// reaches a step. Branch-free integer floor (no libm call in baseline x86-64 code), so the
// passes over all particles vectorize.
template <class T>
inline int base_cell(T x, T inv_dx, int lo, int last) {
  T X = rounded(x * inv_dx) - T(0.5);  // exactly as stencil_at: math.hpp
  X = X > T(-1e9) && X < T(1e9) ? X : T(lo);  // NaN and huge values: clamped below like any other
  int i = int(X);
  i -= T(i) > X;  // floor
  return std::clamp(i - lo, 0, last);
}

template <class T>
typename BlockedStateT<T>::Key BlockedStateT<T>::key_of(std::size_t s) const {
  const T inv_dx = T(1.0 / params_.dx);
  const auto lo = grid_.lo();
  int bc[3], lc[3];
  for (int a = 0; a < 3; ++a) {
    const int c = base_cell(parts_.x(a)[s], inv_dx, lo[a], nblocks_[a] * kBlock[a] - 1);
    bc[a] = c / kBlock[a];
    lc[a] = c % kBlock[a];
  }
  return {(std::uint32_t(bc[0]) * nblocks_[1] + bc[1]) * nblocks_[2] + bc[2],
          std::uint32_t((lc[0] * kBlock[1] + lc[1]) * kBlock[2] + lc[2])};
}

template <class T>
void BlockedStateT<T>::block_keys(std::uint32_t s0, std::uint32_t s1, std::uint32_t* out) const {
  const T inv_dx = T(1.0 / params_.dx);
  const auto lo = grid_.lo();
  const T* x = parts_.x(0);
  const T* y = parts_.x(1);
  const T* z = parts_.x(2);
  const int l0 = nblocks_[0] * kBlock[0] - 1, l1 = nblocks_[1] * kBlock[1] - 1, l2 = nblocks_[2] * kBlock[2] - 1;
  const std::uint32_t n1 = std::uint32_t(nblocks_[1]), n2 = std::uint32_t(nblocks_[2]);
  for (std::uint32_t s = s0; s < s1; ++s) {
    const std::uint32_t bx = std::uint32_t(base_cell(x[s], inv_dx, lo[0], l0)) / kBlock[0];
    const std::uint32_t by = std::uint32_t(base_cell(y[s], inv_dx, lo[1], l1)) / kBlock[1];
    const std::uint32_t bz = std::uint32_t(base_cell(z[s], inv_dx, lo[2], l2)) / kBlock[2];
    out[s - s0] = (bx * n1 + by) * n2 + bz;
  }
}

template <class T>
void BlockedStateT<T>::sort() {
  if (binned_) return;
  ++stats_.sorts;
  if (policy_ == Rebin::every_step || !move_incrementally()) {
    // The particles in block order, the current layout's order (stable).
    seq_.resize(n_);
    std::size_t k = 0;
    for (std::size_t b = 0; b < begin_.size(); ++b)
      for (std::uint32_t s = begin_[b]; s < begin_[b] + count_[b]; ++s) seq_[k++] = s;
    rebuild();
    ++stats_.rebuilds;
  }
  binned_ = true;
}

// A full, stable counting sort of the particles in seq_ (slots, in the order that breaks
// ties) by block, then within each block by base node: the particles are split into chunks;
// each chunk computes its keys and its own histogram, an exclusive scan over (block, chunk)
// gives each chunk its first place in every block, each chunk places its particles, and
// each block then orders its own by base node (a counting sort over the block's 128 base
// nodes). Every block gets slots_for(count) slots; the fields then move once, each gathered
// into a scratch array and copied back.
template <class T>
void BlockedStateT<T>::rebuild() {
  const std::size_t n = seq_.size();
  const std::size_t nb = begin_.size();
  const std::size_t chunks = chunks_for(n);
  const std::size_t per = (n + chunks - 1) / chunks;
  hist_.assign(chunks * nb, 0u);
  local_.resize(n);
  tmp_idx_.resize(n);  // block of each particle of seq_, then its place in block order
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
    std::uint32_t* h = hist_.data() + c * nb;
    const std::size_t end = std::min(n, (c + 1) * per);
    for (std::size_t i = c * per; i < end; ++i) {
      const Key key = key_of(seq_[i]);
      tmp_idx_[i] = key.block;
      local_[i] = std::uint16_t(key.local);
      ++h[key.block];
    }
  });
  // Block counts, each block's slots, and each chunk's first place in each block (places
  // count particles in block order, 0 .. n-1, without the slack).
  std::uint32_t place = 0, slot = 0;
  std::vector<std::uint32_t> place_begin(nb + 1);
  for (std::size_t b = 0; b < nb; ++b) {
    place_begin[b] = place;
    for (std::size_t c = 0; c < chunks; ++c) {
      const std::uint32_t count = hist_[c * nb + b];
      hist_[c * nb + b] = place;
      place += count;
    }
    count_[b] = place - place_begin[b];
    begin_[b] = slot;
    cap_[b] = slots_for(count_[b]);
    slot += cap_[b];
  }
  place_begin[nb] = place;
  reserve_ = slot;
  // by_place[p]: index into seq_ of the particle at place p (block order, stable).
  std::vector<std::uint32_t>& by_place = src_;
  by_place.resize(n);
  tbb::parallel_for(std::size_t(0), chunks, [&](std::size_t c) {
    std::uint32_t* next = hist_.data() + c * nb;
    const std::size_t end = std::min(n, (c + 1) * per);
    for (std::size_t i = c * per; i < end; ++i) by_place[next[tmp_idx_[i]]++] = std::uint32_t(i);
  });
  // Within each block by base node (stable): source slot of each new slot, in tmp_idx_.
  const std::size_t slots = parts_.size();
  if (tmp_idx_.size() < slots) tmp_idx_.resize(slots);
  std::vector<std::uint32_t>& from = tmp_idx_;  // from[slot] = the slot its particle comes from
  tbb::parallel_for(std::size_t(0), nb, [&](std::size_t b) {
    const std::uint32_t p0 = place_begin[b], p1 = place_begin[b + 1];
    if (p0 == p1) return;
    std::uint32_t cnt[kBlockVolume + 1] = {};
    for (std::uint32_t p = p0; p < p1; ++p) ++cnt[local_[by_place[p]] + 1];
    for (std::uint32_t l = 0; l < kBlockVolume; ++l) cnt[l + 1] += cnt[l];
    for (std::uint32_t p = p0; p < p1; ++p) {
      const std::uint32_t i = by_place[p];
      from[begin_[b] + cnt[local_[i]]++] = seq_[i];
    }
  });
  bool in_place = true;
  for (std::size_t b = 0; b < nb && in_place; ++b)
    for (std::uint32_t s = begin_[b]; s < begin_[b] + count_[b]; ++s)
      if (from[s] != s) {
        in_place = false;
        break;
      }
  if (!in_place) {
    // Each field gathered into tmp_ by new slot, then copied back; blocks in parallel.
    tmp_.resize(slots);
    // The input order's scratch: src_ (by_place), whose work is done; grown once, not
    // allocated and zeroed (36 MB at 8M particles) inside every timed rebuild.
    std::vector<std::uint32_t>& order_tmp = src_;
    if (order_tmp.size() < slots) order_tmp.resize(slots);
    auto over_blocks = [&](auto&& f) {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nb, 64), [&](const auto& r) {
        for (std::size_t b = r.begin(); b < r.end(); ++b) f(begin_[b], begin_[b] + count_[b]);
      });
    };
    over_blocks([&](std::uint32_t s0, std::uint32_t s1) {
      for (std::uint32_t s = s0; s < s1; ++s) order_tmp[s] = order_[from[s]];
    });
    over_blocks([&](std::uint32_t s0, std::uint32_t s1) { std::copy(order_tmp.begin() + s0, order_tmp.begin() + s1, order_.begin() + s0); });
    for (int f = 0; f < moved_fields(); ++f) {
      T* field = parts_.field(f);
      over_blocks([&](std::uint32_t s0, std::uint32_t s1) {
        for (std::uint32_t s = s0; s < s1; ++s) tmp_[s] = field[from[s]];
      });
      over_blocks([&](std::uint32_t s0, std::uint32_t s1) { std::copy(tmp_.begin() + s0, tmp_.begin() + s1, field + s0); });
    }
  }
  update_lists();
}

// The incremental path. 1. Every block finds the particles whose block changed (one pass
// over the positions, blocks in parallel). 2. Those leave: their fields are copied, block by
// block in slot order, into a staging area, and grouped by destination block. 3. Each block
// gets its new count; a block whose arrivals do not fit its slots moves to the reserve with
// slots_for(its new count) slots (serial, in block order). 4. Blocks in parallel: arrivals
// fill the holes in slot order, then go to the block's end; holes left over are filled
// from the block's end. Everything is in a fixed order (blocks, slots, staging), so the
// layout does not depend on the thread count. Returns false, having moved nothing, when a
// rebuild is the better way: more than a quarter of the particles left their block, or
// the reserve is used up.
template <class T>
bool BlockedStateT<T>::move_incrementally() {
  const std::size_t nb = begin_.size();
  esc_count_.assign(nb, 0u);
  for_each_block(active_, [&](std::uint32_t b) {
    block_keys(begin_[b], begin_[b] + count_[b], slot_block_.data() + begin_[b]);
    std::uint32_t e = 0;
    for (std::uint32_t s = begin_[b]; s < begin_[b] + count_[b]; ++s) e += slot_block_[s] != b;
    esc_count_[b] = e;
  });
  esc_off_.resize(nb + 1);
  std::uint32_t escaped = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    esc_off_[b] = escaped;
    escaped += esc_count_[b];
  }
  esc_off_[nb] = escaped;
  if (escaped == 0) return true;
  if (escaped > n_ / 4) return false;
  // Destinations, grouped (a counting sort of the staged particles by destination).
  stage_src_.resize(escaped);
  stage_dest_.resize(escaped);
  for_each_block(active_, [&](std::uint32_t b) {
    std::uint32_t e = esc_off_[b];
    for (std::uint32_t s = begin_[b]; s < begin_[b] + count_[b]; ++s)
      if (slot_block_[s] != b) {
        stage_src_[e] = s;
        stage_dest_[e] = slot_block_[s];
        ++e;
      }
  });
  arr_count_.assign(nb, 0u);
  for (std::uint32_t e = 0; e < escaped; ++e) ++arr_count_[stage_dest_[e]];
  arr_off_.resize(nb + 1);
  std::uint32_t a = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    arr_off_[b] = a;
    a += arr_count_[b];
  }
  arr_off_[nb] = a;
  // New counts and, for blocks that outgrow their slots, new slots in the reserve.
  new_begin_.assign(begin_.begin(), begin_.end());
  std::size_t reserve = reserve_;
  std::uint32_t relocated = 0;
  for (std::size_t b = 0; b < nb; ++b) {
    if (arr_count_[b] == 0) continue;
    const std::size_t count = std::size_t(count_[b]) - esc_count_[b] + arr_count_[b];
    if (count <= cap_[b]) continue;
    const std::uint32_t want = grown_slots_for(count);
    if (reserve + want > parts_.size()) return false;
    new_begin_[b] = std::uint32_t(reserve);
    reserve += want;
    ++relocated;
  }
  // Stage the leavers (fields and input index), then group them by destination.
  const int nf = moved_fields();
  stage_.resize(std::size_t(escaped) * nf);
  stage_order_.resize(escaped);
  tbb::parallel_for(tbb::blocked_range<std::uint32_t>(0, escaped, 4096), [&](const auto& r) {
    for (int f = 0; f < nf; ++f) {  // one field at a time: ascending slots, sequential writes
      const T* src = parts_.field(f);
      T* dst = stage_.data() + std::size_t(f) * escaped;
      for (std::uint32_t e = r.begin(); e < r.end(); ++e) dst[e] = src[stage_src_[e]];
    }
    for (std::uint32_t e = r.begin(); e < r.end(); ++e) stage_order_[e] = order_[stage_src_[e]];
  });
  arrivals_.resize(escaped);
  {
    std::vector<std::uint32_t> next(arr_off_.begin(), arr_off_.end() - 1);
    for (std::uint32_t e = 0; e < escaped; ++e) arrivals_[next[stage_dest_[e]]++] = e;
  }
  std::vector<std::uint32_t> changed;
  for (std::uint32_t b = 0; b < nb; ++b)
    if (esc_count_[b] || arr_count_[b]) changed.push_back(b);
  // Per block, the copies it makes (staged particle -> slot, slot -> slot), listed first and
  // then made one field at a time. No copy reads a slot another copy of the block writes.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, changed.size(), 16), [&](const auto& r) {
    std::vector<std::pair<std::uint32_t, std::uint32_t>> puts, moves;  // (staged or slot, slot)
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const std::uint32_t b = changed[i];
      const std::uint32_t* holes = stage_src_.data() + esc_off_[b];
      const std::uint32_t nh = esc_count_[b];
      const std::uint32_t* arr = arrivals_.data() + arr_off_[b];
      const std::uint32_t na = arr_count_[b];
      std::uint32_t last = begin_[b] + count_[b];  // one past the block's last particle
      puts.clear();
      moves.clear();
      if (new_begin_[b] != begin_[b]) {
        // To the reserve: the particles that stay, in order, then the arrivals.
        std::uint32_t to = new_begin_[b];
        for (std::uint32_t s = begin_[b]; s < last; ++s)
          if (slot_block_[s] == b) moves.emplace_back(s, to++);
        for (std::uint32_t k = 0; k < na; ++k) puts.emplace_back(arr[k], to++);
        count_[b] = to - new_begin_[b];
      } else {
        std::uint32_t k = 0, h = 0;
        for (; h < nh && k < na; ++h, ++k) puts.emplace_back(arr[k], holes[h]);
        for (; k < na; ++k) puts.emplace_back(arr[k], last++);
        // Holes left (h .. nh-1, ascending): drop trailing ones, fill the others from the end.
        std::uint32_t hi = nh;
        while (h < hi) {
          if (holes[hi - 1] == last - 1) {
            --hi;
            --last;
            continue;
          }
          moves.emplace_back(last - 1, holes[h]);
          ++h;
          --last;
        }
        count_[b] = last - begin_[b];
      }
      for (int f = 0; f < nf; ++f) {
        T* field = parts_.field(f);
        const T* staged = stage_.data() + std::size_t(f) * escaped;
        for (const auto& [e, to] : puts) field[to] = staged[e];
        for (const auto& [from, to] : moves) field[to] = field[from];
      }
      for (const auto& [e, to] : puts) order_[to] = stage_order_[e];
      for (const auto& [from, to] : moves) order_[to] = order_[from];
    }
  });
  for (std::uint32_t b : changed)
    if (new_begin_[b] != begin_[b]) {
      begin_[b] = new_begin_[b];
      cap_[b] = grown_slots_for(count_[b]);  // as reserved above: the count is the one computed there
    }
  reserve_ = reserve;
  stats_.moved += escaped;
  stats_.relocated += relocated;
  update_lists();
  return true;
}

template <class T>
void BlockedStateT<T>::update_lists() {
  const auto lo = grid_.lo();
  active_.clear();
  for (auto& c : colour_) c.clear();
  for (std::uint32_t b = 0; b < std::uint32_t(begin_.size()); ++b) {
    if (count_[b] == 0) continue;
    active_.push_back(b);
    const auto o = block_origin(b);
    const int c = (((o[0] - lo[0]) / kBlock[0]) & 1) << 2 | (((o[1] - lo[1]) / kBlock[1]) & 1) << 1 |
                  (((o[2] - lo[2]) / kBlock[2]) & 1);
    colour_[c].push_back(b);
  }
}

template <class T>
void BlockedStateT<T>::load_arena(std::uint32_t b, const T* nodes, T* arena) const {
  const auto o = block_origin(b);
  for (int i = 0; i < kArena[0]; ++i)
    for (int j = 0; j < kArena[1]; ++j) {
      const T* src = nodes + 4 * grid_.id(o[0] + i, o[1] + j, o[2]);
      T* dst = arena + (i * kArena[1] + j) * kArena[2] * 4;
      std::copy(src, src + kArena[2] * 4, dst);
    }
}

template <class T>
void BlockedStateT<T>::add_arena(std::uint32_t b, const T* arena, T* nodes) const {
  const auto o = block_origin(b);
  for (int i = 0; i < kArena[0]; ++i)
    for (int j = 0; j < kArena[1]; ++j) {
      T* dst = nodes + 4 * grid_.id(o[0] + i, o[1] + j, o[2]);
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
  if (out.size() != n_) out.resize(n_);
  for (std::size_t b = 0; b < begin_.size(); ++b)
    for (std::uint32_t s = begin_[b]; s < begin_[b] + count_[b]; ++s)
      for (int f = 0; f < kNumFields; ++f) out.field(f)[order_[s]] = parts_.field(f)[s];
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
  auto u32 = [](const std::vector<std::uint32_t>& v) { return v.capacity() * sizeof(std::uint32_t); };
  std::size_t b = parts_.bytes() + grid_.bytes() + (stage_.capacity() + tmp_.capacity()) * sizeof(T) +
                  local_.capacity() * sizeof(std::uint16_t);
  for (const auto* v : {&order_, &begin_, &count_, &cap_, &slot_block_, &seq_, &src_, &tmp_idx_, &hist_, &esc_count_, &esc_off_,
                        &arr_count_, &arr_off_, &arrivals_, &new_begin_, &stage_src_, &stage_dest_, &stage_order_})
    b += u32(*v);
  return b;
}

template <class T>
Traffic BlockedStateT<T>::traffic() const {
  const bool plastic = is_plastic(params_.material.model);
  Traffic t = soa_traffic(sizeof(T), loaded_fields(plastic), stored_fields(plastic), grid_.nodes());
  const double value = sizeof(T), index = sizeof(std::uint32_t);
  if (carrying()) {
    // The carried stress: P2G reads it instead of F and jp (x, v, C, mass, volume and the
    // stress's 6: 23 fields); G2P writes it, and reads and writes the SVD's quaternion.
    t.carried = kMaxFields - kNumFields;
    t.p2g.per_particle = (kCsvFields - 9 + kNumTau) * value;
    t.g2p.per_particle = (loaded_fields(plastic) + stored_fields(plastic) + kNumTau + 2 * kNumVq) * value;
  }
  const double particle = moved_fields() * value + index;  // the fields the bins move, and order_'s entry
  // The scan of every sort: each slot's position read, its block written to slot_block_
  // (with the read-for-ownership) and read back by the count of escapees.
  t.sort.per_particle = 3 * value + 3 * index;
  // A particle that changed block: read from its slot, written to the stage (+ RFO), read
  // back and written to its new slot (+ RFO), with its source and destination slots.
  t.per_moved = 6 * particle + 6 * index;
  // A rebuild: the keys (block, base node), places and sources of every particle written
  // (+ RFO) and read back, then every field gathered into the scratch array and copied back:
  // read, written (+ RFO), read, written (+ RFO).
  t.per_rebuilt = 3 * (3 * index + sizeof(std::uint16_t)) + 6 * particle;
  return t;
}

template class BlockedStateT<float>;
template class BlockedStateT<double>;

}  // namespace mpm
