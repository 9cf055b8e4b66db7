// Vectors on pages of their own: storage on whole 4 KiB pages that hold nothing else, starting
// on a cache line, for the arrays the step reads and writes in vector lanes and that more than
// one thread writes parts of: the grains' columns, the per-grain loads, the spills, the springs.
//
// Why a line: std::allocator starts a vector on any multiple of 16 bytes, and from 16 or 48
// bytes into a line many vector accesses straddle two lines (the pair loop adds a contact to
// grain j's loads as three 32-byte vectors of its 96; from a line's start none straddles, from
// 16 bytes in, half did): scene a 1.06x on one thread. Why pages of their own: a thread
// streaming to the end of its range of one array (the last thread's grains are every array's
// last) is followed by the hardware prefetcher about 2 KiB beyond, into whatever the next
// allocation on the page holds; when that was the first grains of another column, the first
// thread's kicks found those lines shared with the other core and wrote them at its pace (far
// apart: 4 to 6 times slower for the first 256 grains). Prefetchers stop at a page's end. Why
// not on the page's start: the columns, read at the same index together, would then all map
// to the same cache sets and alias each other's stores every 4 KiB (thread 1's kicks ran 12 %
// slower); each allocation starts at the next of 64 line offsets in its first page
// (next_page_colour), so consecutive ones differ. docs/performance.md, twenty-eighth session.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <new>
#include <vector>

namespace dem {

// The next allocation's line offset in its first page, in lines, 0 to 63 (17 is prime to 64:
// 64 allocations in a row all start on different lines).
inline std::size_t next_page_colour() {
  static std::atomic<std::size_t> allocations{0};
  return allocations.fetch_add(1, std::memory_order_relaxed) * 17 % 64;
}

template <typename T>
struct PageIsolatedAllocator {
  static constexpr std::size_t kPage = 4096, kLine = 64;  // bytes
  static_assert(alignof(T) <= kLine);
  using value_type = T;
  PageIsolatedAllocator() = default;
  template <typename U>
  PageIsolatedAllocator(const PageIsolatedAllocator<U>&) noexcept {}
  // Whole pages from `offset` bytes into the first.
  static std::size_t bytes(std::size_t offset, std::size_t n) {
    return (offset + n * sizeof(T) + kPage - 1) / kPage * kPage;
  }
  T* allocate(std::size_t n) {
    const std::size_t offset = next_page_colour() * kLine;
    char* const pages = static_cast<char*>(::operator new(bytes(offset, n), std::align_val_t{kPage}));
    return reinterpret_cast<T*>(pages + offset);
  }
  // (Unsized: clang enables sized deallocation only when asked, and the tsan build is clang's.)
  void deallocate(T* p, std::size_t) noexcept {
    const std::uintptr_t at = reinterpret_cast<std::uintptr_t>(p);
    ::operator delete(reinterpret_cast<void*>(at - at % kPage), std::align_val_t{kPage});
  }
  template <typename U>
  bool operator==(const PageIsolatedAllocator<U>&) const noexcept {
    return true;
  }
};

template <typename T>
using PageIsolatedVector = std::vector<T, PageIsolatedAllocator<T>>;

// The bytes a vector holds (Simulation::state_bytes): its capacity; for a PageIsolatedVector,
// the whole pages it takes from the farthest line offset, so that equal capacities count alike
// whatever offsets they were given (at most a page more than it holds).
template <typename T, typename Allocator>
std::size_t held_bytes(const std::vector<T, Allocator>& v) {
  return v.capacity() * sizeof(T);
}
template <typename T>
std::size_t held_bytes(const PageIsolatedVector<T>& v) {
  using A = PageIsolatedAllocator<T>;
  return v.capacity() == 0 ? 0 : A::bytes(A::kPage - A::kLine, v.capacity());
}

}  // namespace dem
