// remarl/train/checkpoint_bound.hpp — an upper bound on a run's checkpoint file, from its sizes and settings.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_CHECKPOINT_BOUND_HPP
#define REMARL_TRAIN_CHECKPOINT_BOUND_HPP

#include <cstdint>
#include <limits>
#include <string>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What a session's checkpoint can hold beyond what its `save` writes for the session as
/// constructed: its buffers at full capacity (replay transitions, stored episodes), in bytes of
/// their elements, and the setting that sizes them (for the message of a file over the bound).
struct CheckpointGrowth {
  double bytes = 0.0;
  std::string setting;  ///< e.g. "buffer_size"; empty when nothing grows
};

/// An upper bound on the bytes of a run's checkpoint file, and what sets it.
struct CheckpointBound {
  std::uint64_t bytes = 0;
  std::string source;  ///< the parts and the settings that size them, quoted when a file exceeds the bound
};

/// The bound's safety factor and fixed slack: bound = kCheckpointBoundFactor × (the largest
/// checkpoint the run's sizes give) + kCheckpointBoundSlack (docs/training.md#checkpoint-size-bound).
inline constexpr double kCheckpointBoundFactor = 2.0;
inline constexpr double kCheckpointBoundSlack = 64.0 * 1024.0;

/// Most metrics rows a run of `total_steps` evaluated every `eval_every` steps logs: the one at
/// 0 steps, at most one per multiple of eval_every below total_steps, and the final one.
[[nodiscard]] constexpr std::int64_t max_metrics_rows(std::int64_t total_steps, std::int64_t eval_every) noexcept {
  return (total_steps - 1) / eval_every + 2;
}

/// The bound of a checkpoint whose fixed part is `built_bytes` (the whole file a run writes
/// before it trains: parameters, optimiser moments, target networks, counters, RNG streams,
/// empty buffers, every key and header), which grows by `growth` (buffers at full capacity)
/// and by `rows` metrics rows of `columns` float64 values, plus `levels` × 2 float64 level
/// accumulators the Experiment sizes at its first update.
[[nodiscard]] inline CheckpointBound make_checkpoint_bound(double built_bytes, const CheckpointGrowth& growth,
                                                           std::int64_t rows, std::size_t columns, int levels) {
  const double metrics = 8.0 * (static_cast<double>(rows) * static_cast<double>(columns) + 2.0 * levels);
  const double bound = kCheckpointBoundFactor * (built_bytes + growth.bytes + metrics) + kCheckpointBoundSlack;
  const auto whole = [](double b) { return static_cast<std::uint64_t>(b); };
  std::string source = detail::concat(kCheckpointBoundFactor, " x (", whole(built_bytes),
                                      " bytes of parameters, optimiser state, counters and RNG streams");
  if (growth.bytes > 0)
    source += detail::concat(" + ", whole(growth.bytes), " bytes of buffers at full '",
                             growth.setting.empty() ? std::string("capacity") : growth.setting, "'");
  source += detail::concat(" + ", whole(metrics), " bytes of at most ", rows, " metrics rows ('steps' / 'eval_every' + 2)) + ",
                           whole(kCheckpointBoundSlack), " bytes");
  // No file reaches 2^63 bytes: saturate instead of wrapping.
  return {bound < 9.2e18 ? whole(bound) : std::numeric_limits<std::uint64_t>::max(), std::move(source)};
}

}  // namespace remarl

#endif  // REMARL_TRAIN_CHECKPOINT_BOUND_HPP
