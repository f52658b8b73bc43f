// remarl/train/evaluate.hpp — greedy evaluation over N episodes of any batched environment.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_EVALUATE_HPP
#define REMARL_TRAIN_EVALUATE_HPP

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <vector>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/train/episode_tracker.hpp"
#include "remarl/train/rollout_policy.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {
/// A policy with memory (a recurrent agent) may define `reset_memory()` (every copy starts an
/// episode: called after each env reset) and `observe_episode_ends(terminated, truncated)`
/// (called after each env step: finished copies auto-reset). Stateless policies need neither.
template <class P>
void reset_policy_memory(P& p) {
  if constexpr (requires { p.reset_memory(); }) p.reset_memory();
}
template <class P, class Env>
void observe_policy_episode_ends(P& p, const Env& env) {
  if constexpr (requires { p.observe_episode_ends(env.terminated(), env.truncated()); })
    p.observe_episode_ends(env.terminated(), env.truncated());
}
}  // namespace detail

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
  detail::reset_policy_memory(policy);
  detail::EpisodeTracker tracker;
  tracker.reset(env.num_envs());
  Index steps = 0;
  if constexpr (DiscreteMultiAgentEnv<Env>) {
    static_assert(GreedyDiscretePolicy<Policy>, "remarl::evaluate_greedy: a discrete env needs a policy with act_greedy(obs, masks, actions) (GreedyDiscretePolicy)");
    VectorI actions = VectorI::Zero(cols);
    while (tracker.episodes() < num_episodes && steps < max_steps) {
      policy.act_greedy(env.observations(), env.action_masks(), actions);
      env.step(actions);
      detail::observe_policy_episode_ends(policy, env);
      tracker.add(env, num_episodes);
      ++steps;
    }
  } else {
    static_assert(ContinuousMultiAgentEnv<Env>, "remarl::evaluate_greedy: Env must have discrete or continuous actions");
    static_assert(GreedyContinuousPolicy<Policy>, "remarl::evaluate_greedy: a continuous env needs a policy with act_greedy(obs, actions) (GreedyContinuousPolicy)");
    Matrix raw = Matrix::Zero(env.action_dim(), cols), actions = raw;
    while (tracker.episodes() < num_episodes && steps < max_steps) {
      policy.act_greedy(env.observations(), raw);
      actions = raw.cwiseMax(Scalar(-1)).cwiseMin(Scalar(1));
      env.step(actions);
      detail::observe_policy_episode_ends(policy, env);
      tracker.add(env, num_episodes);
      ++steps;
    }
  }
  return tracker.stats(steps * env.num_envs());
}

/// Result of a greedy evaluation (paper §7: greedy decentralised actions on separate env copies).
struct EvalReport {
  double win_rate = 0.0;
  double draw_rate = 0.0;
  double mean_return = 0.0;
  std::int64_t episodes = 0;
  /// Standard errors of win_rate and mean_return: the sample standard deviation over the
  /// episodes (divisor episodes − 1) over sqrt(episodes); NaN for fewer than 2 episodes.
  double win_rate_sem = std::numeric_limits<double>::quiet_NaN();
  double return_sem = std::numeric_limits<double>::quiet_NaN();
};

/// The default loss test of evaluate_episodes: an episode that did not succeed is lost (no draws).
struct LostUnlessWon {
  template <class Env>
  bool operator()(const Env&, Index, bool won) const noexcept {
    return !won;
  }
};

/// Greedy decentralised evaluation that plays **exactly one episode per env copy**, in batches
/// of the env's copies: batch b resets every copy from `Rng::stream(seed, b)()`, runs until each
/// of its first `min(num_envs, episodes left)` copies has ended one episode, and counts each of
/// those episodes once. Counting episodes in the order they end instead (evaluate_greedy) over-
/// samples short episodes (quick wins and quick losses). An episode's return is Σ_t of the mean
/// over agents of the copy's rewards; it is won when `success()` is set at its end, lost when
/// `lost(env, copy, won)` says so (default: not won), a draw otherwise. Continuous actions are
/// the Gaussian means clipped to [-1, 1]. `max_steps` is a safeguard against environments
/// without a time limit: copies still running after it count as episodes that were neither won
/// nor drawn, with return 0.
/// @throws remarl::Error when `episodes < 1` or `max_steps < 1`.
template <MultiAgentEnv Env, class Policy, class Lost = LostUnlessWon>
EvalReport evaluate_episodes(Env& env, Policy& policy, std::int64_t episodes, std::uint64_t seed, Lost lost = {},
                             Index max_steps = 100000) {
  REMARL_CHECK(episodes >= 1, "remarl::evaluate_episodes: episodes is ", episodes, ", expected >= 1");
  REMARL_CHECK(max_steps >= 1, "remarl::evaluate_episodes: max_steps is ", max_steps, ", expected >= 1");
  const Index E = env.num_envs(), cols = E * env.num_agents();
  std::vector<double> running(static_cast<std::size_t>(E));
  std::vector<char> ended(static_cast<std::size_t>(E));
  VectorI actions;
  Matrix raw, clipped;
  if constexpr (DiscreteMultiAgentEnv<Env>) {
    static_assert(GreedyDiscretePolicy<Policy>, "remarl::evaluate_episodes: a discrete env needs a policy with act_greedy(obs, masks, actions) (GreedyDiscretePolicy)");
    actions = VectorI::Zero(cols);
  } else {
    static_assert(ContinuousMultiAgentEnv<Env>, "remarl::evaluate_episodes: Env must have discrete or continuous actions");
    static_assert(GreedyContinuousPolicy<Policy>,
                  "remarl::evaluate_episodes: a continuous env needs a policy with act_greedy(obs, actions) "
                  "(GreedyContinuousPolicy)");
    raw = Matrix::Zero(env.action_dim(), cols);
    clipped = raw;
  }
  EvalReport rep;
  double return_sq = 0.0;  // Σ return², for return_sem
  std::int64_t done = 0;
  for (std::uint64_t batch = 0; done < episodes; ++batch) {
    const Index need = static_cast<Index>(std::min<std::int64_t>(E, episodes - done));
    env.reset(Rng::stream(seed, batch)());
    detail::reset_policy_memory(policy);
    std::fill(running.begin(), running.end(), 0.0);
    std::fill(ended.begin(), ended.end(), 0);
    Index open = need;
    for (Index step = 0; open > 0 && step < max_steps; ++step) {
      if constexpr (DiscreteMultiAgentEnv<Env>) {
        policy.act_greedy(env.observations(), env.action_masks(), actions);
        env.step(actions);
      } else {
        policy.act_greedy(env.observations(), raw);
        clipped = raw.cwiseMax(Scalar(-1)).cwiseMin(Scalar(1));
        env.step(clipped);
      }
      detail::observe_policy_episode_ends(policy, env);
      for (Index e = 0; e < need; ++e) {
        const auto ue = static_cast<std::size_t>(e);
        if (ended[ue]) continue;
        running[ue] += env.rewards().col(e).template cast<double>().mean();
        if (!(env.terminated()(e) || env.truncated()(e))) continue;
        const bool won = env.success()(e) != 0;
        const bool is_lost = !won && lost(env, e, won);
        rep.win_rate += won ? 1.0 : 0.0;
        rep.draw_rate += (!won && !is_lost) ? 1.0 : 0.0;
        rep.mean_return += running[ue];
        return_sq += running[ue] * running[ue];
        ended[ue] = 1;
        --open;
      }
    }
    done += need;
  }
  rep.episodes = done;
  const double d = static_cast<double>(std::max<std::int64_t>(1, done));
  rep.win_rate /= d;
  rep.draw_rate /= d;
  rep.mean_return /= d;
  if (done >= 2) {
    // s² = (Σx² − n·mean²) / (n − 1); a win is x ∈ {0, 1}, so Σx² = n·win_rate.
    const auto sem = [&](double sum_sq, double mean) {
      return std::sqrt(std::max(0.0, (sum_sq - d * mean * mean) / (d - 1.0)) / d);
    };
    rep.win_rate_sem = sem(d * rep.win_rate, rep.win_rate);
    rep.return_sem = sem(return_sq, rep.mean_return);
  }
  return rep;
}

}  // namespace remarl

#endif  // REMARL_TRAIN_EVALUATE_HPP
