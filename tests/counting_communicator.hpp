// tests/counting_communicator.hpp — a Communicator that forwards and counts what this rank gathers.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_COUNTING_COMMUNICATOR_HPP
#define REMARL_TESTS_COUNTING_COMMUNICATOR_HPP

#include <cstddef>

#include "remarl/core/communicator.hpp"

namespace remarl_test {

/// Forwards to another communicator and counts the bytes this rank contributes to its
/// all-gathers (`sent`), so a test can see that the ranks split the work.
class CountingCommunicator final : public remarl::Communicator {
 public:
  explicit CountingCommunicator(remarl::Communicator& inner) : inner_(inner) {}
  [[nodiscard]] int rank() const noexcept override { return inner_.rank(); }
  [[nodiscard]] int size() const noexcept override { return inner_.size(); }
  void barrier() override { inner_.barrier(); }
  void all_gather_bytes(const void* in, std::size_t bytes, void* out) override {
    sent += bytes;
    inner_.all_gather_bytes(in, bytes, out);
  }
  void broadcast_bytes(void* data, std::size_t bytes, int root) override { inner_.broadcast_bytes(data, bytes, root); }
  std::size_t sent = 0;

 private:
  remarl::Communicator& inner_;
};

}  // namespace remarl_test

#endif  // REMARL_TESTS_COUNTING_COMMUNICATOR_HPP
