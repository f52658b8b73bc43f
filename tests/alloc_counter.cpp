// tests/alloc_counter.cpp — replaces the global operator new/delete to count allocations.
// Linked into every test binary (exactly once). Works under AddressSanitizer, which intercepts
// the malloc/free these forward to.
// SPDX-License-Identifier: MIT
#include "alloc_counter.hpp"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<std::uint64_t> g_total{0};
thread_local std::uint64_t t_count = 0;

void* counted_alloc(std::size_t n) {
  g_total.fetch_add(1, std::memory_order_relaxed);
  ++t_count;
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}
void* counted_aligned_alloc(std::size_t n, std::align_val_t al) {
  g_total.fetch_add(1, std::memory_order_relaxed);
  ++t_count;
  const std::size_t a = static_cast<std::size_t>(al);
  const std::size_t size = ((n == 0 ? 1 : n) + a - 1) / a * a;
  if (void* p = std::aligned_alloc(a, size)) return p;
  throw std::bad_alloc();
}
}  // namespace

// The large-allocation counter (LargeAllocationScope): malloc and friends, defined here, forward to
// glibc's own entry points (__libc_*) and count the blocks of at least g_min_bytes. Not under
// AddressSanitizer, whose interceptors must see every malloc.
#if defined(__SANITIZE_ADDRESS__)
#define REMARL_TEST_COUNTS_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define REMARL_TEST_COUNTS_MALLOC 0
#endif
#endif
#ifndef REMARL_TEST_COUNTS_MALLOC
#if defined(__GLIBC__)
#define REMARL_TEST_COUNTS_MALLOC 1
#else
#define REMARL_TEST_COUNTS_MALLOC 0
#endif
#endif

namespace {
std::atomic<std::size_t> g_min_bytes{static_cast<std::size_t>(-1)};  // -1: no scope open
std::atomic<std::uint64_t> g_large{0};
std::atomic<std::size_t> g_largest{0};
[[maybe_unused]] void note_block(std::size_t n) noexcept {
  if (n < g_min_bytes.load(std::memory_order_relaxed)) return;
  g_large.fetch_add(1, std::memory_order_relaxed);
  std::size_t seen = g_largest.load(std::memory_order_relaxed);
  while (n > seen && !g_largest.compare_exchange_weak(seen, n, std::memory_order_relaxed)) {
  }
}
}  // namespace

#if REMARL_TEST_COUNTS_MALLOC
extern "C" {
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t count, std::size_t n);
void* __libc_realloc(void* p, std::size_t n);
void* __libc_memalign(std::size_t alignment, std::size_t n);

void* malloc(std::size_t n) noexcept {
  note_block(n);
  return __libc_malloc(n);
}
void* calloc(std::size_t count, std::size_t n) noexcept {
  note_block(count * n);
  return __libc_calloc(count, n);
}
void* realloc(void* p, std::size_t n) noexcept {
  note_block(n);
  return __libc_realloc(p, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) noexcept {
  note_block(n);
  return __libc_memalign(alignment, n);
}
void* memalign(std::size_t alignment, std::size_t n) noexcept {
  note_block(n);
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) noexcept {
  note_block(n);
  void* p = __libc_memalign(alignment, n);
  if (p == nullptr) return 12;  // ENOMEM
  *out = p;
  return 0;
}
}
#endif

namespace remarl_test {
bool counts_malloc() noexcept { return REMARL_TEST_COUNTS_MALLOC != 0; }
LargeAllocationScope::LargeAllocationScope(std::size_t min_bytes) noexcept {
  g_large.store(0, std::memory_order_relaxed);
  g_largest.store(0, std::memory_order_relaxed);
  g_min_bytes.store(min_bytes, std::memory_order_relaxed);
}
LargeAllocationScope::~LargeAllocationScope() { g_min_bytes.store(static_cast<std::size_t>(-1), std::memory_order_relaxed); }
std::uint64_t LargeAllocationScope::count() const noexcept { return g_large.load(std::memory_order_relaxed); }
std::size_t LargeAllocationScope::largest() const noexcept { return g_largest.load(std::memory_order_relaxed); }
std::uint64_t thread_allocations() noexcept { return t_count; }
std::uint64_t total_allocations() noexcept { return g_total.load(std::memory_order_relaxed); }
}  // namespace remarl_test

void* operator new(std::size_t n) { return counted_alloc(n); }
void* operator new[](std::size_t n) { return counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t al) { return counted_aligned_alloc(n, al); }
void* operator new[](std::size_t n, std::align_val_t al) { return counted_aligned_alloc(n, al); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try { return counted_alloc(n); } catch (...) { return nullptr; }
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
