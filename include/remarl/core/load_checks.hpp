// remarl/core/load_checks.hpp — checks of values read back from a checkpoint (untrusted input).
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_LOAD_CHECKS_HPP
#define REMARL_CORE_LOAD_CHECKS_HPP

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A checkpoint whose checksum is valid can still hold hostile contents (it may have been
/// written by another program, or crafted): every `load` checks what it read before it uses it.
/// These helpers throw remarl::Error naming the component (`where`), the checkpoint entry
/// (`key`, with its prefix), the offending value (and element) and the expected range, e.g.
/// `remarl::ReplayBuffer::load: entry 'session/runner/buffer/actions' element 17 is 9, expected 0..8
/// (n_actions - 1)`. They live in core so that buffers and learners (which know nothing of
/// train/checkpoint.hpp) can call them from their duck-typed `load` functions.

/// The largest counter (updates, iterations, optimiser steps, env steps) a load accepts: 2^53,
/// beyond any run (and exact in a double, which metrics rows use).
inline constexpr std::int64_t kMaxLoadedCounter = std::int64_t{1} << 53;

/// `value` in [lo, hi] (integers: counters, sizes, flags).
inline void check_entry_range(std::string_view where, std::string_view key, std::int64_t value, std::int64_t lo,
                              std::int64_t hi, std::string_view why = {}) {
  REMARL_CHECK(value >= lo && value <= hi, where, ": entry '", key, "' is ", value, ", expected ", lo, "..", hi,
               why.empty() ? "" : " (", why, why.empty() ? "" : ")");
}

/// A stored boolean: 0 or 1.
inline void check_entry_flag(std::string_view where, std::string_view key, std::int64_t value) {
  check_entry_range(where, key, value, 0, 1, "a flag");
}

/// `value` finite and in [lo, hi] (a float the state needs, e.g. a fractional credit).
inline void check_entry_real(std::string_view where, std::string_view key, double value, double lo, double hi,
                             std::string_view why = {}) {
  REMARL_CHECK(std::isfinite(value) && value >= lo && value <= hi, where, ": entry '", key, "' is ", value,
               ", expected a finite value in [", lo, ", ", hi, "]", why.empty() ? "" : " (", why,
               why.empty() ? "" : ")");
}

/// Every element of an integer array (e.g. stored action indices) in [lo, hi]; the message names
/// the first offending element (column-major index) and its value.
template <class Derived>
void check_entry_indices(std::string_view where, std::string_view key, const Eigen::DenseBase<Derived>& m,
                         std::int64_t lo, std::int64_t hi, std::string_view why = {}) {
  const Index n = m.size();
  if (n == 0) return;
  const auto mn = static_cast<std::int64_t>(m.minCoeff()), mx = static_cast<std::int64_t>(m.maxCoeff());
  if (mn >= lo && mx <= hi) [[likely]] return;
  for (Index j = 0; j < m.cols(); ++j)
    for (Index i = 0; i < m.rows(); ++i) {
      const auto v = static_cast<std::int64_t>(m.derived().coeff(i, j));
      if (v < lo || v > hi)
        detail::fail(where, ": entry '", key, "' element ", j * m.rows() + i, " is ", v, ", expected ", lo, "..", hi,
                     why.empty() ? "" : " (", why, why.empty() ? "" : ")");
    }
}

/// Every element of a floating-point array finite; names the first NaN or inf and its index.
template <class Derived>
void check_entry_finite(std::string_view where, std::string_view key, const Eigen::DenseBase<Derived>& m) {
  if (m.allFinite()) [[likely]] return;
  for (Index j = 0; j < m.cols(); ++j)
    for (Index i = 0; i < m.rows(); ++i) {
      const double v = static_cast<double>(m.derived().coeff(i, j));
      if (!std::isfinite(v))
        detail::fail(where, ": entry '", key, "' element ", j * m.rows() + i, " is ", v,
                     ", expected finite values (the run that wrote it had diverged, or the file was altered)");
    }
}

/// Ring-buffer counters as a buffer that received `added` items one at a time keeps them:
/// size = min(added, capacity), cursor = added mod capacity.
inline void check_ring_counters(std::string_view where, std::string_view prefix, std::int64_t size,
                                std::int64_t cursor, std::int64_t added, std::int64_t capacity) {
  REMARL_CHECK(added >= 0 && size == (added < capacity ? added : capacity) && cursor == added % capacity, where,
               ": '", prefix, "' holds size ", size, ", cursor ", cursor, " and added ", added,
               ", expected added >= 0, size = min(added, capacity ", capacity,
               ") and cursor = added mod capacity (the counters of a buffer filled one item at a time)");
}

/// Reads the 0/1 flag `key` (Reader as CheckpointReader: `get<std::int64_t>`); with `expected`
/// (the run's own setting, e.g. whether checkpoints hold the replay buffer) it must match.
template <class Reader>
bool read_entry_flag(const Reader& r, const std::string& key, std::string_view where,
                     std::optional<bool> expected = std::nullopt) {
  const auto v = r.template get<std::int64_t>(key);
  check_entry_flag(where, key, v);
  REMARL_CHECK(!expected || *expected == (v != 0), where, ": entry '", key, "' is ", v, " but this run's settings say ",
               expected && *expected ? 1 : 0, " (checkpoint_buffer); resume with the run's own config.json");
  return v != 0;
}

}  // namespace remarl

#endif  // REMARL_CORE_LOAD_CHECKS_HPP
