// Vectors whose storage starts on a cache line (64 bytes), for the arrays the step reads and
// writes in vector lanes: the grains' columns, the per-grain loads, the springs.
//
// Why: std::allocator starts a vector on any multiple of 16 bytes, and from 16 or 48 bytes into
// a line many vector accesses straddle two lines. The pair loop adds a contact's loads to grain
// j as three 32-byte vectors of its 96 (LoadLayout, with the audit): from a line's start, grain
// i's lie at 96 i + 0, 32, 64, none across a line; from 16 bytes into one, half of them
// straddled two. Scene a ran 1.06x faster on one thread and 1.05x on two, with the same bits
// (docs/performance.md, twenty-eighth session).
#pragma once

#include <cstddef>
#include <new>
#include <vector>

namespace dem {

template <typename T>
struct CacheAlignedAllocator {
  static constexpr std::size_t kLine = 64;  // bytes
  using value_type = T;
  CacheAlignedAllocator() = default;
  template <typename U>
  CacheAlignedAllocator(const CacheAlignedAllocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new(n * sizeof(T), std::align_val_t{kLine}));
  }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete(p, std::align_val_t{kLine}); }
  template <typename U>
  bool operator==(const CacheAlignedAllocator<U>&) const noexcept {
    return true;
  }
};

template <typename T>
using CacheAlignedVector = std::vector<T, CacheAlignedAllocator<T>>;

}  // namespace dem
