// remarl/core/communicator.hpp — the communicator concept ranks exchange data through, and its single-process form.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_COMMUNICATOR_HPP
#define REMARL_CORE_COMMUNICATOR_HPP

#include <cstddef>
#include <cstring>
#include <span>
#include <type_traits>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// A group of `size()` processes ("ranks") that exchange flat arrays in a fixed order: the whole
/// interface data-parallel training needs (docs/distributed.md). Every call is collective: all
/// ranks make the same calls in the same order with the same sizes.
///
/// Implementations provide four primitives on raw bytes; the typed helpers below are built on
/// them, so every implementation gives the same results:
///  - `all_gather`: every rank contributes n elements; every rank receives the P·n elements in
///    rank order (rank 0's first).
///  - `all_reduce_sum`: an all-gather followed by a sum in rank order 0, 1, ..., P−1 on every
///    rank. It is therefore bit-identical on every rank and for every network topology (an
///    MPI_Allreduce may sum in any order; this one never does).
///  - `broadcast`: `root`'s array overwrites everybody's.
///  - `barrier`: returns once every rank entered it.
///
/// The library proper only ever sees this interface (a learner holds a `Communicator*`, null
/// meaning one process); the MPI form lives in the optional component remarl::mpi
/// (remarl/mpi.hpp), the only code that includes <mpi.h>.
class Communicator {
 public:
  virtual ~Communicator() = default;

  [[nodiscard]] virtual int rank() const noexcept = 0;
  [[nodiscard]] virtual int size() const noexcept = 0;
  virtual void barrier() = 0;
  /// `out` (size() · bytes) = every rank's `bytes` bytes of `in`, in rank order.
  virtual void all_gather_bytes(const void* in, std::size_t bytes, void* out) = 0;
  /// `root`'s `bytes` bytes of `data` are copied into every rank's `data`.
  virtual void broadcast_bytes(void* data, std::size_t bytes, int root) = 0;

  /// `out` = the concatenation of every rank's `in` (all of the same size) in rank order.
  /// @throws remarl::Error when `out.size() != size() · in.size()`.
  template <class T>
  void all_gather(std::span<const T> in, std::span<T> out) {
    static_assert(std::is_trivially_copyable_v<T>, "remarl::Communicator::all_gather: T must be trivially copyable");
    REMARL_CHECK(out.size() == in.size() * static_cast<std::size_t>(size()), "remarl::Communicator::all_gather: ",
                 out.size(), " output elements for ", in.size(), " input elements on ", size(),
                 " ranks, expected size() x the input size");
    all_gather_bytes(in.data(), in.size_bytes(), out.data());
  }

  /// `data` = Σ over ranks r = 0, 1, ..., P−1 (in that order) of rank r's `data`, on every rank.
  template <class T>
  void all_reduce_sum(std::span<T> data) {
    static_assert(std::is_floating_point_v<T>, "remarl::Communicator::all_reduce_sum: T must be float or double");
    const auto p = static_cast<std::size_t>(size());
    if (p == 1) return;
    const std::size_t n = data.size();
    auto& ws = workspace_;
    ws.resize(p * n * sizeof(T));
    all_gather_bytes(data.data(), n * sizeof(T), ws.data());
    std::vector<T> gathered(p * n);
    std::memcpy(gathered.data(), ws.data(), ws.size());
    for (std::size_t i = 0; i < n; ++i) {
      T s = gathered[i];
      for (std::size_t r = 1; r < p; ++r) s += gathered[r * n + i];
      data[i] = s;
    }
  }

  /// Every rank's `data` = rank `root`'s.
  /// @throws remarl::Error when `root` is not a rank.
  template <class T>
  void broadcast(std::span<T> data, int root = 0) {
    static_assert(std::is_trivially_copyable_v<T>, "remarl::Communicator::broadcast: T must be trivially copyable");
    REMARL_CHECK(root >= 0 && root < size(), "remarl::Communicator::broadcast: root is ", root, ", expected in [0, ",
                 size(), ")");
    broadcast_bytes(data.data(), data.size_bytes(), root);
  }

 protected:
  Communicator() = default;
  Communicator(const Communicator&) = default;
  Communicator& operator=(const Communicator&) = default;

 private:
  std::vector<std::byte> workspace_;
};

/// One process: rank 0 of 1. Gathers copy, reductions and broadcasts leave the data as it is.
class SingleProcessCommunicator final : public Communicator {
 public:
  [[nodiscard]] int rank() const noexcept override { return 0; }
  [[nodiscard]] int size() const noexcept override { return 1; }
  void barrier() override {}
  void all_gather_bytes(const void* in, std::size_t bytes, void* out) override {
    if (bytes > 0 && in != out) std::memmove(out, in, bytes);
  }
  void broadcast_bytes(void*, std::size_t, int) override {}
};

/// The contiguous block [begin, end) of `n` items that rank `rank` of `ranks` owns: blocks in
/// rank order, the first n mod P ranks holding one item more. With n % P == 0 every rank owns
/// n / P consecutive items (what the equal-size all_gather needs).
struct RankBlock {
  std::ptrdiff_t begin = 0, end = 0;
  [[nodiscard]] static RankBlock of(std::ptrdiff_t n, int rank, int ranks) noexcept {
    const std::ptrdiff_t q = n / ranks, r = n % ranks;
    const std::ptrdiff_t b = rank * q + (rank < r ? rank : r);
    return {b, b + q + (rank < r ? 1 : 0)};
  }
};

}  // namespace remarl

#endif  // REMARL_CORE_COMMUNICATOR_HPP
