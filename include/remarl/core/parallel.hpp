// remarl/core/parallel.hpp — a persistent thread pool and a deterministic parallel-for.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_PARALLEL_HPP
#define REMARL_CORE_PARALLEL_HPP

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <type_traits>
#include <mutex>
#include <thread>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// A fixed set of worker threads that run `parallel_for` bodies.
///
/// Why std::thread and not OpenMP: no extra runtime or compiler flag for users of the header-only
/// target, clean runs under AddressSanitizer/ThreadSanitizer, and an explicit, static partition
/// of the work (below) that makes results independent of the thread count by construction.
/// Workers are created once; each `run` wakes them (a short spin, then a condition variable),
/// so a parallel-for costs a few microseconds, which matters for environments stepped 10^4
/// times a second.
class ThreadPool {
 public:
  /// `num_threads` >= 1 counts the calling thread: ThreadPool(1) runs everything inline.
  explicit ThreadPool(int num_threads = 1) : num_threads_(num_threads) {
    REMARL_CHECK(num_threads >= 1, "remarl::ThreadPool: num_threads is ", num_threads,
                 ", expected >= 1 (1 runs inline on the calling thread)");
    workers_.reserve(static_cast<std::size_t>(num_threads - 1));
    for (int t = 1; t < num_threads; ++t) workers_.emplace_back([this, t] { worker_loop(t); });
  }
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
      generation_.fetch_add(1, std::memory_order_release);
    }
    cv_.notify_all();
    for (auto& w : workers_) w.join();
  }

  [[nodiscard]] int num_threads() const noexcept { return num_threads_; }

  /// Runs `body(thread_index)` once on each of the `num_threads()` threads and waits for all.
  /// The first exception thrown by any body is rethrown here after every thread finished.
  /// Never allocates (the body is passed by reference, not wrapped in std::function).
  template <class Body>
  void run(Body&& body) {
    if (num_threads_ == 1) {
      body(0);
      return;
    }
    std::lock_guard<std::mutex> serial(run_mutex_);  // one run at a time per pool
    error_ = nullptr;
    using B = std::remove_reference_t<Body>;
    context_ = const_cast<void*>(static_cast<const void*>(&body));
    trampoline_ = [](void* ctx, int t) { (*static_cast<B*>(ctx))(t); };
    pending_.store(num_threads_ - 1, std::memory_order_relaxed);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      generation_.fetch_add(1, std::memory_order_release);
    }
    cv_.notify_all();
    invoke(0);
    // Workers finish in microseconds for environment steps: spin briefly before yielding.
    for (int spin = 0; pending_.load(std::memory_order_acquire) != 0; ++spin)
      if (spin > 2000) std::this_thread::yield();
    context_ = nullptr;
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void invoke(int t) {
    try {
      trampoline_(context_, t);
    } catch (...) {
      std::lock_guard<std::mutex> lock(error_mutex_);
      if (!error_) error_ = std::current_exception();
    }
  }

  void worker_loop(int t) {
    std::uint64_t seen = 0;
    for (;;) {
      // Spin on the generation counter for up to kSpin before blocking: callers such as a PPO
      // update issue a run every few hundred microseconds with serial work in between, and a
      // blocked worker must be woken through the condition variable. (Measured on the 2-vCPU VM,
      // noisy: 2-thread PPO update 43.8 ms with 200 us of spinning vs 45.0 ms with ~4000 loads,
      // medians of 10; benchmarks/README.md#ppo.)
      std::uint64_t g = generation_.load(std::memory_order_acquire);
      if (g == seen) {
        const auto until = std::chrono::steady_clock::now() + kSpin;
        for (int spin = 1; g == seen; ++spin) {
          g = generation_.load(std::memory_order_acquire);
          if (spin % 256 == 0 && std::chrono::steady_clock::now() > until) break;
        }
      }
      if (g == seen) {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [&] { return generation_.load(std::memory_order_acquire) != seen; });
        g = generation_.load(std::memory_order_acquire);
      }
      seen = g;
      if (stop_) return;
      invoke(t);
      pending_.fetch_sub(1, std::memory_order_acq_rel);
    }
  }

  static constexpr std::chrono::microseconds kSpin{200};
  int num_threads_;
  std::vector<std::thread> workers_;
  std::mutex mutex_, run_mutex_, error_mutex_;
  std::condition_variable cv_;
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  void* context_ = nullptr;
  void (*trampoline_)(void*, int) = nullptr;
  std::exception_ptr error_;
  bool stop_ = false;
};

/// The contiguous block of [0, n) that thread `t` of `num_threads` owns under a static partition.
/// Blocks differ in size by at most one and depend only on (n, num_threads, t).
struct Block {
  Index begin, end;
};
[[nodiscard]] inline Block static_block(Index n, int num_threads, int t) noexcept {
  const Index base = n / num_threads, extra = n % num_threads;
  const Index begin = t * base + std::min<Index>(t, extra);
  return {begin, begin + base + (t < extra ? 1 : 0)};
}

/// Calls `body(begin, end)` over a static partition of the independent items [0, n).
///
/// Determinism contract: each item must write only its own outputs and draw randomness only
/// from its own stream (e.g. `Rng::stream(seed, item)`). Then every result is bit-identical for
/// any thread count, because no item's arithmetic depends on which thread ran it or on the
/// order of other items. Reductions over items belong to the caller, in item order.
/// A null `pool` runs serially on the calling thread.
template <class Body>
void parallel_for(ThreadPool* pool, Index n, Body&& body) {
  if (n <= 0) return;
  if (pool == nullptr || pool->num_threads() == 1 || n == 1) {
    body(Index{0}, n);
    return;
  }
  const int threads = static_cast<int>(std::min<Index>(pool->num_threads(), n));
  pool->run([&](int t) {
    if (t >= threads) return;
    const Block b = static_block(n, threads, t);
    if (b.begin < b.end) body(b.begin, b.end);
  });
}

}  // namespace remarl

#endif  // REMARL_CORE_PARALLEL_HPP
