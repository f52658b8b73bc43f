// Test helper: remarl::Communicator over P threads of one process (no MPI), for the rank tests.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_THREAD_COMMUNICATOR_HPP
#define REMARL_TESTS_THREAD_COMMUNICATOR_HPP

#include <barrier>
#include <cstddef>
#include <cstring>
#include <functional>
#include <thread>
#include <vector>

#include "remarl/core/communicator.hpp"

namespace remarl_test {

/// P ranks as P threads: every collective writes each rank's bytes into a shared slot, waits
/// for all, then reads. `run(P, body)` runs body(comm) on P threads and joins them.
class ThreadCommunicator final : public remarl::Communicator {
 public:
  struct Group {
    explicit Group(int p) : ranks(p), sync(p), slots(static_cast<std::size_t>(p)) {}
    int ranks;
    std::barrier<> sync;
    std::vector<std::vector<std::byte>> slots;
  };
  ThreadCommunicator(Group& g, int rank) : g_(g), rank_(rank) {}

  [[nodiscard]] int rank() const noexcept override { return rank_; }
  [[nodiscard]] int size() const noexcept override { return g_.ranks; }
  void barrier() override { g_.sync.arrive_and_wait(); }
  void all_gather_bytes(const void* in, std::size_t bytes, void* out) override {
    auto& mine = g_.slots[static_cast<std::size_t>(rank_)];
    mine.resize(bytes);
    if (bytes > 0) std::memcpy(mine.data(), in, bytes);
    g_.sync.arrive_and_wait();
    for (int r = 0; r < g_.ranks; ++r)
      if (bytes > 0) std::memcpy(static_cast<std::byte*>(out) + static_cast<std::size_t>(r) * bytes,
                                 g_.slots[static_cast<std::size_t>(r)].data(), bytes);
    g_.sync.arrive_and_wait();
  }
  void broadcast_bytes(void* data, std::size_t bytes, int root) override {
    if (rank_ == root) {
      auto& s = g_.slots[static_cast<std::size_t>(root)];
      s.resize(bytes);
      if (bytes > 0) std::memcpy(s.data(), data, bytes);
    }
    g_.sync.arrive_and_wait();
    if (rank_ != root && bytes > 0) std::memcpy(data, g_.slots[static_cast<std::size_t>(root)].data(), bytes);
    g_.sync.arrive_and_wait();
  }

  /// Runs `body(comm)` on `p` threads, one rank each.
  static void run(int p, const std::function<void(remarl::Communicator&)>& body) {
    Group g(p);
    std::vector<std::thread> threads;
    for (int r = 0; r < p; ++r)
      threads.emplace_back([&g, r, &body] {
        ThreadCommunicator c(g, r);
        body(c);
      });
    for (auto& t : threads) t.join();
  }

 private:
  Group& g_;
  int rank_;
};

}  // namespace remarl_test

#endif  // REMARL_TESTS_THREAD_COMMUNICATOR_HPP
