#include "mpm/grid.hpp"

#include <cstdlib>
#include <cstring>
#include <new>
#include <utility>

namespace mpm {

template <class T>
DenseGrid<T>::~DenseGrid() {
  release();
}

template <class T>
void DenseGrid<T>::release() {
  std::free(data_);
  data_ = nullptr;
  n_ = {0, 0, 0};
}

template <class T>
void DenseGrid<T>::allocate(const Domain& d, double dx) {
  const NodeRange r = domain_nodes(d, dx);
  std::array<int, 3> lo, n;
  for (int a = 0; a < 3; ++a) {
    lo[a] = r.lo[a] - kGridPadding;
    n[a] = r.hi[a] - r.lo[a] + 1 + 2 * kGridPadding;
  }
  allocate(lo, n);
}

template <class T>
void DenseGrid<T>::allocate(std::array<int, 3> lo, std::array<int, 3> n) {
  release();
  lo_ = lo;
  n_ = n;
  const std::size_t b = (bytes() + 63) / 64 * 64;
  data_ = static_cast<T*>(std::aligned_alloc(64, b));
  if (!data_) throw std::bad_alloc();
  clear();
}

template <class T>
void DenseGrid<T>::clear() {
  if (data_) std::memset(data_, 0, bytes());
}

template <class T>
DenseGrid<T>::DenseGrid(const DenseGrid& o) {
  assign_from(o);
}

template <class T>
DenseGrid<T>& DenseGrid<T>::operator=(const DenseGrid& o) {
  if (this != &o) assign_from(o);
  return *this;
}

template <class T>
DenseGrid<T>::DenseGrid(DenseGrid&& o) noexcept {
  *this = std::move(o);
}

template <class T>
DenseGrid<T>& DenseGrid<T>::operator=(DenseGrid&& o) noexcept {
  if (this != &o) {
    release();
    std::swap(lo_, o.lo_);
    std::swap(n_, o.n_);
    std::swap(data_, o.data_);
  }
  return *this;
}

template <class T>
template <class U>
void DenseGrid<T>::assign_from(const DenseGrid<U>& o) {
  if (lo_ != o.lo() || n_ != o.n() || !data_) allocate(o.lo(), o.n());
  const std::size_t m = 4 * nodes();
  for (std::size_t i = 0; i < m; ++i) data_[i] = static_cast<T>(o.data()[i]);
}

template class DenseGrid<float>;
template class DenseGrid<double>;
template void DenseGrid<float>::assign_from(const DenseGrid<double>&);
template void DenseGrid<double>::assign_from(const DenseGrid<float>&);
template void DenseGrid<double>::assign_from(const DenseGrid<double>&);
template void DenseGrid<float>::assign_from(const DenseGrid<float>&);

}  // namespace mpm
