// remarl/train/off_policy_runner.hpp — steps a batched env into a replay buffer and trains an off-policy learner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_OFF_POLICY_RUNNER_HPP
#define REMARL_TRAIN_OFF_POLICY_RUNNER_HPP

#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/train/episode_tracker.hpp"
#include "remarl/train/runner_config.hpp"
#include "remarl/train/runner_state.hpp"
#include "remarl/train/step_count.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What one `OffPolicyRunner::run` did: the training episodes that ended and the mean of the
/// learner's statistics over its iterations (NaN when no iteration ran yet).
struct OffPolicyRunStats {
  EpisodeStats episodes;
  std::int64_t iterations = 0;  ///< training iterations (critic step + K actor levels + Polyak)
  double critic_loss = std::numeric_limits<double>::quiet_NaN();
  double mean_q = std::numeric_limits<double>::quiet_NaN();       ///< mean Q(s, a) of the buffer's actions
  double actor_loss = std::numeric_limits<double>::quiet_NaN();   ///< the last level's actor loss
  bool finite = true;  ///< every iteration's losses and gradient norms were finite
  /// Mean over the iterations of each level's step ||θ^(k) − θ^(k−1)|| (Recursion's report).
  std::vector<double> level_steps;
  /// Mean over the iterations of each level's `grad_change` and `others_change` (the learner's
  /// OffPolicyActorStats; NaN for level 1, and when the learner does not report them).
  std::vector<double> level_grad_changes, level_others_changes;
  /// Mean over the iterations of each level's `effect` (the same; NaN where it is not defined).
  std::vector<double> level_effects;
};

/// The off-policy loop of FACMAC's `runner_scope: transition` (specs/offpolicy.md): every env
/// step writes one transition per copy into the replay buffer, then, once the buffer holds more
/// than `learning_starts` transitions, `train_ratio` training iterations run per transition
/// collected (1: FACMAC's one update per env step). Actions: uniform in [-1, 1] for the first
/// `start_steps` env steps, then μ(o) + N(0, σ²) clamped (the learner's `act`).
///
/// Works with any Recursion over an off-policy learner that has `act`, `act_uniform`,
/// `set_batch`, `replay_spec` and `config()` (OffPolicyLearner), through `algo.learner()`.
/// A finished copy's transition stores its final observation and state as the next ones
/// (terminated and truncated kept apart, so a time limit bootstraps and a fall does not).
/// Discrete envs (SMAX): the actions are the learner's ε-mixed softmax samples under the action
/// masks (ε annealed by env steps, OffPolicyConfig::epsilon), uniform available actions before
/// `start_steps`; the buffer keeps the masks of o and o'. A finished copy's o' masks are not
/// exposed by the env after its auto-reset, so they are stored as all-available (they only
/// enter a truncated transition's greedy target action).
/// Randomness: one stream for exploration, one for sampling batches, both saved by `save`.
/// @tparam Env a ContinuousMultiAgentEnv (MultiAgentMujoco) or DiscreteMultiAgentEnv (Smax)
template <MultiAgentEnv Env>
class OffPolicyRunner {
 public:
  static constexpr bool kDiscrete = DiscreteMultiAgentEnv<Env>;
  static_assert(DiscreteMultiAgentEnv<Env> || ContinuousMultiAgentEnv<Env>,
                "remarl::OffPolicyRunner<Env>: Env must model DiscreteMultiAgentEnv or ContinuousMultiAgentEnv");

  /// Resets `env` with `seed`; allocates the buffer (capacity from the learner's config) and
  /// the batch once.
  template <class Learner>
    requires OffPolicyRunnerConfig<LearnerConfigOf<Learner>>
  OffPolicyRunner(Env& env, const Learner& learner, std::uint64_t seed)
      : env_(env),
        buffer_(learner.replay_spec(env.num_envs())),
        batch_(buffer_.spec(), learner.config().batch_size),
        explore_(Rng::stream(seed, 0xE4B1)),
        sampler_(Rng::stream(seed, 0x5A3B)) {
    const auto& c = learner.config();
    Index width = 0;
    if constexpr (kDiscrete) {
      width = env.n_actions();
      REMARL_CHECK(c.n_actions == width, "remarl::OffPolicyRunner: the env has ", width,
                   " discrete actions vs the learner's n_actions ", c.n_actions);
    } else {
      width = env.action_dim();
      REMARL_CHECK(c.action_dim == width, "remarl::OffPolicyRunner: the env has action_dim ", width,
                   " vs the learner's ", c.action_dim);
    }
    REMARL_CHECK(env.num_agents() == c.num_agents && env.obs_dim() == c.obs_dim && env.state_dim() == c.state_dim,
                 "remarl::OffPolicyRunner: the env has ", env.num_agents(), " agents, obs_dim ", env.obs_dim(),
                 ", state_dim ", env.state_dim(), " vs the learner's ", c.num_agents, ", ", c.obs_dim, ", ",
                 c.state_dim);
    const Index cols = env.num_envs() * env.num_agents();
    obs_.setZero(env.obs_dim(), cols);
    next_obs_.setZero(env.obs_dim(), cols);
    state_.setZero(env.state_dim(), env.num_envs());
    next_state_.setZero(env.state_dim(), env.num_envs());
    if constexpr (kDiscrete) {
      discrete_actions_.setZero(cols);
      masks_.setOnes(width, cols);
      next_masks_.setOnes(width, cols);
    } else {
      actions_.setZero(width, cols);
    }
    team_rewards_.setZero(env.num_envs());
    reseed(seed);
  }

  /// Restarts every env copy from `seed` and forgets in-flight episodes (TrainingSession's
  /// resume contract). The buffer, the counters and the RNG streams are kept.
  void reseed(std::uint64_t seed) {
    env_.reset(seed);
    tracker_.reset(env_.num_envs());
  }

  [[nodiscard]] const ReplayBuffer& buffer() const noexcept { return buffer_; }
  /// Env steps (transitions) collected so far, over every copy.
  [[nodiscard]] std::int64_t env_steps() const noexcept { return env_steps_; }

  /// Collects `batched.count` batched env steps (batched.count · num_envs transitions),
  /// training as it goes; `env_steps()` grows by the transitions.
  /// @param train_ratio iterations per transition collected (1 = one per env step)
  template <class Algo>
    requires OffPolicyRunnerConfig<LearnerConfigOf<decltype(std::declval<Algo&>().learner())>>
  OffPolicyRunStats run(Algo& algo, BatchedSteps batched, double train_ratio = 1.0) {
    const std::int64_t steps = batched.count;
    REMARL_CHECK(steps >= 1, "remarl::OffPolicyRunner::run: ", steps, " batched steps, expected >= 1");
    REMARL_CHECK(std::isfinite(train_ratio) && train_ratio > 0, "remarl::OffPolicyRunner::run: train_ratio is ",
                 train_ratio, ", expected > 0");
    auto& learner = algo.learner();
    const auto& cfg = learner.config();
    const Index E = env_.num_envs(), N = env_.num_agents(), cols = E * N;
    OffPolicyRunStats out;
    double critic = 0, q = 0, actor = 0;
    tracker_.begin();
    for (std::int64_t t = 0; t < steps; ++t) {
      obs_ = env_.observations();
      state_ = env_.state();
      if constexpr (kDiscrete) {
        masks_ = env_.action_masks();
        if (env_steps_ < cfg.start_steps) {
          learner.act_uniform(masks_, explore_, discrete_actions_);
        } else {
          learner.act(obs_, masks_, cfg.epsilon(env_steps_), explore_, discrete_actions_);
        }
        env_.step(discrete_actions_);
      } else {
        if (env_steps_ < cfg.start_steps) {
          learner.act_uniform(cols, explore_, actions_);
        } else {
          learner.act(obs_, explore_, actions_);
        }
        env_.step(actions_);
      }
      tracker_.add(env_);
      const Flags& term = env_.terminated();
      const Flags& trunc = env_.truncated();
      next_obs_ = env_.observations();
      next_state_ = env_.state();
      if constexpr (kDiscrete) next_masks_ = env_.action_masks();
      for (Index e = 0; e < E; ++e) {
        team_rewards_(e) = env_.rewards()(0, e);
        if (term(e) || trunc(e)) {  // the copy auto-reset: its next observation is the final one
          next_obs_.middleCols(e * N, N) = env_.final_observations().middleCols(e * N, N);
          next_state_.col(e) = env_.final_state().col(e);
          if constexpr (kDiscrete) next_masks_.middleCols(e * N, N).setOnes();
        }
      }
      if constexpr (kDiscrete) {
        buffer_.add(obs_, state_, discrete_actions_, masks_, team_rewards_, term, trunc, next_obs_, next_state_,
                    next_masks_);
      } else {
        buffer_.add(obs_, state_, actions_, team_rewards_, term, trunc, next_obs_, next_state_);
      }
      env_steps_ += E;
      if (buffer_.size() <= cfg.learning_starts) continue;
      credit_ += train_ratio * static_cast<double>(E);
      while (credit_ >= 1.0) {
        credit_ -= 1.0;
        buffer_.sample(sampler_, batch_);
        learner.set_batch(batch_);
        const auto& report = algo.update();
        const auto& c = report.begin_stats;
        const auto& a = report.stats.back();
        critic += c.critic_loss;
        q += c.mean_q;
        actor += a.actor_loss;
        if (out.level_steps.size() != report.step_sizes.size()) out.level_steps.assign(report.step_sizes.size(), 0.0);
        for (std::size_t k = 0; k < report.step_sizes.size(); ++k) out.level_steps[k] += report.step_sizes[k];
        if constexpr (requires { a.grad_change; a.others_change; }) {
          if (out.level_grad_changes.size() != report.stats.size()) {
            out.level_grad_changes.assign(report.stats.size(), 0.0);
            out.level_others_changes.assign(report.stats.size(), 0.0);
          }
          for (std::size_t k = 0; k < report.stats.size(); ++k) {
            out.level_grad_changes[k] += report.stats[k].grad_change;
            out.level_others_changes[k] += report.stats[k].others_change;
          }
        }
        if constexpr (requires { a.effect; }) {
          if (out.level_effects.size() != report.stats.size()) out.level_effects.assign(report.stats.size(), 0.0);
          for (std::size_t k = 0; k < report.stats.size(); ++k) out.level_effects[k] += report.stats[k].effect;
        }
        out.finite = out.finite && c.finite && a.finite;
        ++out.iterations;
      }
    }
    out.episodes = tracker_.stats(steps * E);
    if (out.iterations > 0) {
      const double n = static_cast<double>(out.iterations);
      out.critic_loss = critic / n;
      out.mean_q = q / n;
      out.actor_loss = actor / n;
      for (double& v : out.level_steps) v /= n;
      for (double& v : out.level_grad_changes) v /= n;
      for (double& v : out.level_others_changes) v /= n;
      for (double& v : out.level_effects) v /= n;
    }
    return out;
  }

  /// Collects at least `n.count` transitions, in whole batched steps: batched_steps_for(n,
  /// num_envs), so a budget that is not a multiple of num_envs is rounded up (by at most
  /// num_envs − 1 transitions; `env_steps()` and the stats' `episodes.env_steps` say how many).
  template <class Algo>
    requires OffPolicyRunnerConfig<LearnerConfigOf<decltype(std::declval<Algo&>().learner())>>
  OffPolicyRunStats run(Algo& algo, Transitions n, double train_ratio = 1.0) {
    return run(algo, batched_steps_for(n, env_.num_envs()), train_ratio);
  }

  /// A bare integer does not say whether it counts batched steps or transitions.
  template <class Algo, std::integral I>
  OffPolicyRunStats run(Algo&, I, double = 1.0) {
    static_assert(sizeof(I) == 0, REMARL_STEP_COUNT_UNNAMED_("remarl::OffPolicyRunner::run"));
    return {};
  }

  /// Writes the counters and RNG streams under `prefix`, and the buffer's contents when
  /// `with_buffer` (a resume is then bit-exact; without it the resumed run refills an empty
  /// buffer, docs/training.md#off-policy). `Writer` as CheckpointWriter.
  template <class Writer>
  void save(Writer& w, std::string_view prefix, bool with_buffer) const {
    const std::string p(prefix);
    detail::save_runner_state(w, p, env_steps_, explore_, sampler_, buffer_, with_buffer);
    w.put(p + "credit", credit_);
  }

  /// Reads what `save` wrote; a checkpoint without the buffer leaves this buffer empty. With
  /// `with_buffer` (the run's own setting) the checkpoint must say the same.
  template <class Reader>
  void load(const Reader& r, std::string_view prefix, std::optional<bool> with_buffer = std::nullopt) {
    const std::string p(prefix);
    constexpr const char* where = "remarl::OffPolicyRunner::load";
    const auto credit = r.template get<double>(p + "credit");
    // After every step the owed iterations are paid down to a fraction below one.
    check_entry_real(where, p + "credit", credit, 0.0, std::nextafter(1.0, 0.0), "the fraction of an iteration owed");
    detail::load_runner_state(r, p, env_steps_, explore_, sampler_, buffer_, where, with_buffer);
    credit_ = credit;
  }

 private:
  Env& env_;
  ReplayBuffer buffer_;
  ReplayBatch batch_;
  Rng explore_, sampler_;
  detail::EpisodeTracker tracker_;
  Matrix obs_, next_obs_, state_, next_state_, actions_;
  VectorI discrete_actions_;
  FlagMatrix masks_, next_masks_;
  Vector team_rewards_;
  std::int64_t env_steps_ = 0;
  double credit_ = 0.0;  ///< training iterations owed (fractional train_ratio)
};

}  // namespace remarl

#endif  // REMARL_TRAIN_OFF_POLICY_RUNNER_HPP
