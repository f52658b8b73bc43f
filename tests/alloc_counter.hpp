// tests/alloc_counter.hpp — counts heap allocations made by the calling thread, so a test can
// assert that a hot path (env step, forward/backward, update) allocates nothing after warm-up.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_ALLOC_COUNTER_HPP
#define REMARL_TESTS_ALLOC_COUNTER_HPP

#include <cstddef>
#include <cstdint>

namespace remarl_test {

/// Number of global operator new calls made so far by the calling thread.
std::uint64_t thread_allocations() noexcept;
/// Number of global operator new calls made so far by all threads.
std::uint64_t total_allocations() noexcept;

/// Counts allocations (all threads) between construction and `count()`.
class AllocationScope {
 public:
  AllocationScope() noexcept : start_(total_allocations()) {}
  [[nodiscard]] std::uint64_t count() const noexcept { return total_allocations() - start_; }

 private:
  std::uint64_t start_;
};

/// Whether the large-allocation counter below sees malloc: the test binaries define malloc,
/// calloc, realloc and the aligned allocators (forwarding to glibc's), except under
/// AddressSanitizer, which owns them.
bool counts_malloc() noexcept;

/// Counts the heap blocks of at least `min_bytes` (every allocation function: operator new,
/// malloc, calloc, realloc, aligned allocation; all threads) requested while the scope lives.
/// Eigen allocates its matrices with malloc, which the operator new counter above misses.
/// One scope at a time.
class LargeAllocationScope {
 public:
  explicit LargeAllocationScope(std::size_t min_bytes) noexcept;
  ~LargeAllocationScope();
  LargeAllocationScope(const LargeAllocationScope&) = delete;
  LargeAllocationScope& operator=(const LargeAllocationScope&) = delete;
  /// Blocks counted so far, and the largest of them (bytes; 0 when none).
  [[nodiscard]] std::uint64_t count() const noexcept;
  [[nodiscard]] std::size_t largest() const noexcept;
};

}  // namespace remarl_test

#endif  // REMARL_TESTS_ALLOC_COUNTER_HPP
