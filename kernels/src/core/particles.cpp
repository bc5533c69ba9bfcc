#include "mpm/particles.hpp"

#include <cstdlib>
#include <cstring>
#include <new>
#include <stdexcept>
#include <utility>

namespace mpm {

const std::array<std::string_view, kNumFields> kFieldNames = {
    "x",   "y",   "z",   "vx",  "vy",  "vz",  "c00", "c01", "c02",  "c10",    "c11", "c12", "c20",
    "c21", "c22", "f00", "f01", "f02", "f10", "f11", "f12", "f20",  "f21",    "f22", "mass", "volume", "jp"};

namespace {
constexpr std::size_t kPage = 4096;
constexpr std::size_t kStagger = 128;  // array k starts k * 128 bytes past a page boundary
static_assert(kNumFields * kStagger < kPage, "staggers must stay distinct within a page");
// Field f's offset past its page boundary: f * 128 for the state, odd multiples of 64 for the
// carried fields (distinct from all of the state's and from each other's).
constexpr std::size_t stagger(int f) {
  return f < kNumFields ? std::size_t(f) * kStagger : std::size_t(f - kNumFields) * kStagger + kStagger / 2;
}
static_assert(stagger(kMaxFields - 1) < kPage, "staggers must stay within a page");
std::size_t round_up(std::size_t v, std::size_t a) { return (v + a - 1) / a * a; }
}  // namespace

template <class T>
Particles<T>::~Particles() {
  release();
}

template <class T>
void Particles<T>::release() {
  std::free(block_);
  block_ = nullptr;
  n_ = bytes_ = 0;
  nf_ = kNumFields;
  for (auto& f : fields_) f = nullptr;
}

template <class T>
void Particles<T>::resize(std::size_t n, int fields) {
  release();
  if (fields != kNumFields && fields != kMaxFields) throw std::invalid_argument("Particles::resize: fields must be kNumFields or kMaxFields");
  nf_ = fields;
  if (n == 0) return;
  const std::size_t stride = round_up(n * sizeof(T), kPage) + kPage;
  const std::size_t total = stride * std::size_t(fields);
  block_ = std::aligned_alloc(kPage, total);
  if (!block_) throw std::bad_alloc();
  std::memset(block_, 0, total);
  auto* base = static_cast<unsigned char*>(block_);
  for (int f = 0; f < fields; ++f) fields_[f] = reinterpret_cast<T*>(base + f * stride + stagger(f));
  for (std::size_t i = 0; i < n; ++i) fields_[kJp][i] = T(1);
  if (fields > kVq)
    for (std::size_t i = 0; i < n; ++i) fields_[kVq][i] = T(1);  // the identity rotation: a cold start
  n_ = n;
  bytes_ = total;
}

template <class T>
Particles<T>::Particles(const Particles& o) {
  assign_from(o);
}

template <class T>
Particles<T>& Particles<T>::operator=(const Particles& o) {
  if (this != &o) assign_from(o);
  return *this;
}

template <class T>
Particles<T>::Particles(Particles&& o) noexcept {
  *this = std::move(o);
}

template <class T>
Particles<T>& Particles<T>::operator=(Particles&& o) noexcept {
  if (this != &o) {
    release();
    std::swap(n_, o.n_);
    std::swap(bytes_, o.bytes_);
    std::swap(nf_, o.nf_);
    std::swap(block_, o.block_);
    for (int f = 0; f < kMaxFields; ++f) std::swap(fields_[f], o.fields_[f]);
  }
  return *this;
}

template <class T>
template <class U>
void Particles<T>::assign_from(const Particles<U>& o) {
  if (n_ != o.size() || nf_ != o.fields()) resize(o.size(), o.fields());
  for (int f = 0; f < nf_; ++f) {
    const U* src = o.field(f);
    T* dst = fields_[f];
    for (std::size_t i = 0; i < n_; ++i) dst[i] = static_cast<T>(src[i]);
  }
}

template class Particles<float>;
template class Particles<double>;
template void Particles<float>::assign_from(const Particles<double>&);
template void Particles<double>::assign_from(const Particles<float>&);
template void Particles<double>::assign_from(const Particles<double>&);
template void Particles<float>::assign_from(const Particles<float>&);

}  // namespace mpm
