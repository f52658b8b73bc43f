// remarl/train/runner_state.hpp — the checkpoint of a sampling runner: env-step counter, RNG streams, buffer.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_RUNNER_STATE_HPP
#define REMARL_TRAIN_RUNNER_STATE_HPP

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "remarl/core/abi.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/rng.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {

/// Writes what every sampling runner (OffPolicyRunner, EpisodeRunner) checkpoints under prefix
/// `p`: its env-step counter, its exploration and sampling Rng streams, and, when `with_buffer`,
/// its buffer's contents under `p + "buffer/"` (a resume is then bit-exact; without it the
/// resumed run refills an empty buffer). `Writer` as CheckpointWriter.
template <class Writer, class Buffer>
void save_runner_state(Writer& w, const std::string& p, std::int64_t env_steps, const Rng& explore,
                       const Rng& sampler, const Buffer& buffer, bool with_buffer) {
  w.put(p + "env_steps", env_steps);
  w.put(p + "explore_rng", explore);
  w.put(p + "sample_rng", sampler);
  w.put(p + "with_buffer", static_cast<std::int64_t>(with_buffer ? 1 : 0));
  if (with_buffer) buffer.save(w, p + "buffer/");
}

/// Reads what save_runner_state wrote: the buffer is loaded (or, for a checkpoint without it,
/// cleared), then the counter and streams are assigned; nothing is assigned when a key is
/// missing, a value fails its check (errors start with `where`) or the buffer does not load.
/// With `with_buffer` (the run's own setting) the stored flag must say the same.
template <class Reader, class Buffer>
void load_runner_state(const Reader& r, const std::string& p, std::int64_t& env_steps, Rng& explore, Rng& sampler,
                       Buffer& buffer, std::string_view where = "remarl::load_runner_state",
                       std::optional<bool> with_buffer = std::nullopt) {
  const auto steps = r.template get<std::int64_t>(p + "env_steps");
  check_entry_range(where, p + "env_steps", steps, 0, kMaxLoadedCounter);
  const Rng e = r.get_rng(p + "explore_rng"), s = r.get_rng(p + "sample_rng");
  if (read_entry_flag(r, p + "with_buffer", where, with_buffer)) {
    buffer.load(r, p + "buffer/");
  } else {
    buffer.clear();
  }
  env_steps = steps;
  explore = e;
  sampler = s;
}

}  // namespace detail

}  // namespace remarl

#endif  // REMARL_TRAIN_RUNNER_STATE_HPP
