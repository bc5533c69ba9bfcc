// Particle state as an aligned structure of arrays (docs/design.md §2 notation):
// x (3), v (3), C (3x3, row-major), F (3x3, row-major), mass, volume, jp: 27 arrays of n
// values, 108 bytes per particle in float (jp, the plastic volume ratio, is touched only by
// the plastic models). The field order is the column order of the particle CSV
// (docs/design.md §6).
//
// All 27 arrays live in one 64-byte aligned allocation, and array k starts k * 128 bytes
// past a 4 KiB boundary: same-sized arrays that all start on a page boundary alias in the
// L1 cache's 4 KiB set index, which was seen to make a G2P loop three times slower. The
// carried fields (kTau..) start at odd multiples of 64 bytes, between the others' staggers.
#pragma once

#include <array>
#include <cstddef>
#include <string_view>

namespace mpm {

enum Field : int {
  kX = 0,    // x, y, z
  kV = 3,    // vx, vy, vz
  kC = 6,    // c00 .. c22
  kF = 15,   // f00 .. f22
  kMass = 24,
  kVolume = 25,
  kCsvFields = 26,  // the required CSV columns (docs/design.md §6) are the fields before this one
  kJp = 26,         // plastic volume ratio (docs/design.md §9): optional column, default 1, only the
                    // plastic models (snow, sand) read or write it
  kNumFields = 27,  // the particle state: what read_particles, the CSV and the references hold
  // Carried beside the state by a layout that asks for it (resize's `fields`), never part of
  // a particle's CSV: the Kirchhoff stress of the current F, symmetric, t00 t01 t02 t11 t12 t22.
  // Sand's return mapping in G2P computes it from the SVD it takes anyway, so that the next
  // P2G needs no second SVD (BlockedTransfer, results/MATERIALS.md, section 9).
  kTau = 27,
  kNumTau = 6,
  // Then the unit quaternion (w, x, y, z) of V from that SVD, the next G2P's guess
  // (svd3_from: one or two Jacobi sweeps instead of four; section 14). A hint, not state: a
  // particle that loses it (a CSV round trip, set-up) starts from the identity, at the cost of
  // the sweeps, not of accuracy.
  kVq = 33,
  kNumVq = 4,
  kMaxFields = 37
};

// The carried stress's field of entry (r, c), r, c in 0..2 (symmetric: (r, c) and (c, r) share one).
constexpr int tau_field(int r, int c) {
  const int a = r < c ? r : c, b = r < c ? c : r;
  return kTau + (a == 0 ? b : a == 1 ? 2 + b : 5);
}

// CSV column names, in field order (docs/design.md §6; jp last, optional).
extern const std::array<std::string_view, kNumFields> kFieldNames;

template <class T>
class Particles {
 public:
  Particles() = default;
  explicit Particles(std::size_t n) { resize(n); }
  ~Particles();
  Particles(const Particles&);
  Particles& operator=(const Particles&);
  Particles(Particles&&) noexcept;
  Particles& operator=(Particles&&) noexcept;

  // Contents are zeroed, jp is 1 (and a carried quaternion the identity). `fields`: kNumFields
  // (the state), or kMaxFields (the state and the carried fields, kTau.. and kVq..).
  void resize(std::size_t n, int fields = kNumFields);
  std::size_t size() const { return n_; }
  int fields() const { return nf_; }
  std::size_t bytes() const { return bytes_; }

  T* field(int f) { return fields_[f]; }
  const T* field(int f) const { return fields_[f]; }
  T* x(int d) { return fields_[kX + d]; }
  const T* x(int d) const { return fields_[kX + d]; }
  T* v(int d) { return fields_[kV + d]; }
  const T* v(int d) const { return fields_[kV + d]; }
  T* C(int r, int c) { return fields_[kC + 3 * r + c]; }
  const T* C(int r, int c) const { return fields_[kC + 3 * r + c]; }
  T* F(int r, int c) { return fields_[kF + 3 * r + c]; }
  const T* F(int r, int c) const { return fields_[kF + 3 * r + c]; }
  T* mass() { return fields_[kMass]; }
  const T* mass() const { return fields_[kMass]; }
  T* volume() { return fields_[kVolume]; }
  const T* volume() const { return fields_[kVolume]; }
  T* jp() { return fields_[kJp]; }
  const T* jp() const { return fields_[kJp]; }

  // Copies (converting) from a particle set of another precision, resizing this one.
  template <class U>
  void assign_from(const Particles<U>& o);

 private:
  void release();
  std::size_t n_ = 0;
  std::size_t bytes_ = 0;
  int nf_ = kNumFields;
  void* block_ = nullptr;
  T* fields_[kMaxFields] = {};
};

extern template class Particles<float>;
extern template class Particles<double>;
extern template void Particles<float>::assign_from(const Particles<double>&);
extern template void Particles<double>::assign_from(const Particles<float>&);
extern template void Particles<double>::assign_from(const Particles<double>&);
extern template void Particles<float>::assign_from(const Particles<float>&);

}  // namespace mpm
