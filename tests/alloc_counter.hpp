// tests/alloc_counter.hpp — counts heap allocations made by the calling thread, so a test can
// assert that a hot path (env step, forward/backward, update) allocates nothing after warm-up.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_ALLOC_COUNTER_HPP
#define REMARL_TESTS_ALLOC_COUNTER_HPP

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

}  // namespace remarl_test

#endif  // REMARL_TESTS_ALLOC_COUNTER_HPP
