// A dense grid of 4-value nodes: (momentum or velocity x, y, z, mass), so that one SIMD
// register holds a node. Nodes are stored with z fastest; node (i, j, k) with global index
// i, j, k sits at x_i = (i, j, k) * dx. The array covers the domain's nodes plus
// kGridPadding nodes on each side.
#pragma once

#include <array>
#include <cstddef>

#include "mpm/types.hpp"

namespace mpm {

template <class T>
class DenseGrid {
 public:
  DenseGrid() = default;
  ~DenseGrid();
  DenseGrid(const DenseGrid&);
  DenseGrid& operator=(const DenseGrid&);
  DenseGrid(DenseGrid&&) noexcept;
  DenseGrid& operator=(DenseGrid&&) noexcept;

  // Allocates (zeroed) the padded node box of a domain.
  void allocate(const Domain& d, double dx);
  void allocate(std::array<int, 3> lo, std::array<int, 3> n);
  void clear();  // zeroes every node

  const std::array<int, 3>& lo() const { return lo_; }  // global index of the first node
  const std::array<int, 3>& n() const { return n_; }    // nodes per axis
  std::size_t nodes() const { return std::size_t(n_[0]) * n_[1] * n_[2]; }
  std::size_t bytes() const { return nodes() * 4 * sizeof(T); }

  // Linear node number of global index (i, j, k); the caller keeps it in range.
  std::ptrdiff_t id(int i, int j, int k) const {
    return (std::ptrdiff_t(i - lo_[0]) * n_[1] + (j - lo_[1])) * n_[2] + (k - lo_[2]);
  }
  bool in_range(int i, int j, int k) const {
    return i >= lo_[0] && i < lo_[0] + n_[0] && j >= lo_[1] && j < lo_[1] + n_[1] &&
           k >= lo_[2] && k < lo_[2] + n_[2];
  }
  T* node(std::ptrdiff_t id) { return data_ + 4 * id; }
  const T* node(std::ptrdiff_t id) const { return data_ + 4 * id; }
  T* data() { return data_; }
  const T* data() const { return data_; }

  template <class U>
  void assign_from(const DenseGrid<U>& o);

 private:
  void release();
  std::array<int, 3> lo_{};
  std::array<int, 3> n_{};
  T* data_ = nullptr;
};

extern template class DenseGrid<float>;
extern template class DenseGrid<double>;
extern template void DenseGrid<float>::assign_from(const DenseGrid<double>&);
extern template void DenseGrid<double>::assign_from(const DenseGrid<float>&);
extern template void DenseGrid<double>::assign_from(const DenseGrid<double>&);
extern template void DenseGrid<float>::assign_from(const DenseGrid<float>&);

}  // namespace mpm
