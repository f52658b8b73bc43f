// remarl/train/step_count.hpp — what a runner's step budget counts: batched steps or transitions.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_STEP_COUNT_HPP
#define REMARL_TRAIN_STEP_COUNT_HPP

#include <cstdint>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// A number of batched env steps: one `step` of a batched env moves each of its num_envs copies
/// once, so n batched steps are n · num_envs transitions. `runner.run(algo, BatchedSteps{n})`.
struct BatchedSteps {
  std::int64_t count;
  constexpr explicit BatchedSteps(std::int64_t n) noexcept : count(n) {}
};

/// A number of transitions (env steps of one copy, summed over the copies): what the runners'
/// `env_steps()` and `EpisodeStats::env_steps` count. `runner.run(algo, Transitions{n})`
/// collects at least n of them in whole batched steps (batched_steps_for).
struct Transitions {
  std::int64_t count;
  constexpr explicit Transitions(std::int64_t n) noexcept : count(n) {}
};

/// The batched steps a runner takes for a budget of `n` transitions from `num_envs` copies:
/// ceil(n / num_envs). They collect that times num_envs transitions, so a budget that is not a
/// multiple of num_envs is rounded up, by at most num_envs − 1 transitions.
inline BatchedSteps batched_steps_for(Transitions n, Index num_envs) {
  REMARL_CHECK(n.count >= 1, "remarl::batched_steps_for: ", n.count, " transitions, expected >= 1");
  REMARL_CHECK(num_envs >= 1, "remarl::batched_steps_for: num_envs is ", num_envs, ", expected >= 1");
  const auto e = static_cast<std::int64_t>(num_envs);
  return BatchedSteps(n.count / e + (n.count % e != 0 ? 1 : 0));
}

}  // namespace remarl

/// The message of a runner's `run(algo, <integer>)`: the count must say what it counts.
#define REMARL_STEP_COUNT_UNNAMED_(who)                                                                     \
  who ": say what the step count counts: run(algo, remarl::BatchedSteps{n}) for n batched steps (n * num_envs " \
      "transitions) or run(algo, remarl::Transitions{n}) for n transitions (train/step_count.hpp)"

#endif  // REMARL_TRAIN_STEP_COUNT_HPP
