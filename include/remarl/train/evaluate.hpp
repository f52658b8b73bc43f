// remarl/train/evaluate.hpp — greedy evaluation over N episodes of any batched environment.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_EVALUATE_HPP
#define REMARL_TRAIN_EVALUATE_HPP

#include <cstdint>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/train/on_policy_runner.hpp"
#include "remarl/train/rollout_policy.hpp"

namespace remarl {

/// Runs the policy greedily (argmax of the masked logits, or the Gaussian mean clipped to
/// [-1, 1]) and decentralised (each agent from its own observation) until `num_episodes`
/// episodes have ended, and returns their mean return (Σ_t of the mean over agents of the
/// rewards) and win rate (success() at the episode's end). `env` is reset with `seed` first, so
/// use an environment separate from the training one. Episodes are counted in the order they
/// end; steps are capped at `max_steps` copy-steps per copy (the result then holds fewer episodes).
template <MultiAgentEnv Env, class Policy>
EpisodeStats evaluate_greedy(Env& env, Policy& policy, Index num_episodes, std::uint64_t seed,
                             Index max_steps = 100000) {
  REMARL_CHECK(num_episodes >= 1, "remarl::evaluate_greedy: num_episodes is ", num_episodes, ", expected >= 1");
  REMARL_CHECK(max_steps >= 1, "remarl::evaluate_greedy: max_steps is ", max_steps, ", expected >= 1");
  const Index cols = env.num_envs() * env.num_agents();
  env.reset(seed);
  detail::EpisodeTracker tracker;
  tracker.reset(env.num_envs());
  Index steps = 0;
  if constexpr (DiscreteMultiAgentEnv<Env>) {
    static_assert(DiscreteRolloutPolicy<Policy>, "remarl::evaluate_greedy: discrete env needs a DiscreteRolloutPolicy");
    VectorI actions = VectorI::Zero(cols);
    while (tracker.episodes() < num_episodes && steps < max_steps) {
      policy.act_greedy(env.observations(), env.action_masks(), actions);
      env.step(actions);
      tracker.add(env, num_episodes);
      ++steps;
    }
  } else {
    static_assert(ContinuousMultiAgentEnv<Env>, "remarl::evaluate_greedy: Env must have discrete or continuous actions");
    static_assert(ContinuousRolloutPolicy<Policy>, "remarl::evaluate_greedy: continuous env needs a ContinuousRolloutPolicy");
    Matrix raw = Matrix::Zero(env.action_dim(), cols), actions = raw;
    while (tracker.episodes() < num_episodes && steps < max_steps) {
      policy.act_greedy(env.observations(), raw);
      actions = raw.cwiseMax(Scalar(-1)).cwiseMin(Scalar(1));
      env.step(actions);
      tracker.add(env, num_episodes);
      ++steps;
    }
  }
  return tracker.stats(steps * env.num_envs());
}

}  // namespace remarl

#endif  // REMARL_TRAIN_EVALUATE_HPP
