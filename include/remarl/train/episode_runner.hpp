// remarl/train/episode_runner.hpp — steps a batched discrete env into an episode buffer and trains a value-based learner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_EPISODE_RUNNER_HPP
#define REMARL_TRAIN_EPISODE_RUNNER_HPP

#include <cmath>
#include <concepts>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/train/episode_tracker.hpp"
#include "remarl/train/runner_config.hpp"
#include "remarl/train/runner_state.hpp"
#include "remarl/train/step_count.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What one `EpisodeRunner::run` did.
struct EpisodeRunStats {
  EpisodeStats episodes;            ///< training episodes that ended
  std::int64_t gradient_steps = 0;  ///< learner updates (one gradient evaluation each)
  double loss = std::numeric_limits<double>::quiet_NaN();    ///< mean over the gradient steps
  double mean_q = std::numeric_limits<double>::quiet_NaN();
  double grad_norm = std::numeric_limits<double>::quiet_NaN();
  double flops = 0.0;    ///< dense-layer FLOPs of the gradient steps
  double epsilon = 0.0;  ///< ε of the last step collected
  bool finite = true;
};

/// The loop of JaxMARL's Q-learning baselines (paper §5.1): `run(learner, BatchedSteps{n})` collects
/// n batched env steps with ε-greedy recurrent agents (ε from the learner's config, by env steps; each
/// copy's agent state zeroed at its episode start) into an EpisodeBuffer of whole episodes;
/// then, once `learn_after()` env steps are done and the buffer holds `batch_size` episodes, it
/// runs `epochs` gradient steps on freshly sampled batches and calls `finish_update` (the hard
/// target schedule). A finished copy's final observation and state (before its auto-reset) end
/// its stored episode; envs that do not expose the final step's masks store them all-available
/// (they only enter a truncated episode's bootstrap max).
/// Randomness: one stream for exploration, one for sampling, both saved by `save`.
/// @tparam Env a DiscreteMultiAgentEnv (Smax, the tests' CoordinationGame)
template <DiscreteMultiAgentEnv Env>
class EpisodeRunner {
 public:
  template <class Learner>
    requires EpisodeRunnerConfig<LearnerConfigOf<Learner>>
  EpisodeRunner(Env& env, const Learner& learner, std::uint64_t seed)
      : env_(env),
        buffer_(learner.episode_spec(env.num_envs())),
        batch_(buffer_.spec(), learner.config().batch_size),
        explore_(Rng::stream(seed, 0xE9B1)),
        sampler_(Rng::stream(seed, 0x5E9B)) {
    const auto& c = learner.config();
    REMARL_CHECK(env.num_agents() == c.num_agents && env.obs_dim() == c.obs_dim && env.state_dim() == c.state_dim &&
                     env.n_actions() == c.n_actions,
                 "remarl::EpisodeRunner: the env has ", env.num_agents(), " agents, obs_dim ", env.obs_dim(),
                 ", state_dim ", env.state_dim(), ", ", env.n_actions(), " actions vs the learner's ", c.num_agents, ", ",
                 c.obs_dim, ", ", c.state_dim, ", ", c.n_actions);
    const Index cols = env.num_envs() * env.num_agents();
    final_masks_.setOnes(env.n_actions(), cols);
    actions_.setZero(cols);
    rewards_.setZero(env.num_envs());
    reseed(seed);
  }

  /// Restarts every copy from `seed`, forgets the open episodes and the agents' states
  /// (TrainingSession's resume contract). Stored episodes, counters and RNG streams are kept.
  void reseed(std::uint64_t seed) {
    env_.reset(seed);
    tracker_.reset(env_.num_envs());
    buffer_.discard_open();
    hidden_.resize(0, 0);
  }

  [[nodiscard]] const EpisodeBuffer& buffer() const noexcept { return buffer_; }
  /// Transitions (env steps of one copy, summed over the copies) collected so far.
  [[nodiscard]] std::int64_t env_steps() const noexcept { return env_steps_; }

  /// Collects `batched.count` batched steps (batched.count · num_envs transitions), then trains
  /// (see the class).
  template <class Learner>
    requires EpisodeRunnerConfig<LearnerConfigOf<Learner>>
  EpisodeRunStats run(Learner& learner, BatchedSteps batched) {
    const std::int64_t steps = batched.count;
    REMARL_CHECK(steps >= 1, "remarl::EpisodeRunner::run: ", steps, " batched steps, expected >= 1");
    const auto& cfg = learner.config();
    const Index E = env_.num_envs(), N = env_.num_agents();
    EpisodeRunStats out;
    tracker_.begin();
    for (std::int64_t s = 0; s < steps; ++s) {
      obs_ = env_.observations();
      masks_ = env_.action_masks();
      state_ = env_.state();
      out.epsilon = cfg.epsilon(env_steps_);
      learner.act(obs_, masks_, out.epsilon, explore_, hidden_, actions_);
      env_.step(actions_);
      tracker_.add(env_);
      for (Index e = 0; e < E; ++e) rewards_(e) = env_.rewards()(0, e);
      if constexpr (requires { env_.final_action_masks(); }) final_masks_ = env_.final_action_masks();
      buffer_.add_step(obs_, masks_, state_, actions_, rewards_, env_.terminated(), env_.truncated(),
                       env_.final_observations(), env_.final_state(), final_masks_);
      for (Index e = 0; e < E; ++e)
        if (env_.terminated()(e) != 0 || env_.truncated()(e) != 0) hidden_.middleCols(e * N, N).setZero();
      env_steps_ += E;
    }
    out.episodes = tracker_.stats(steps * E);
    if (env_steps_ < cfg.learn_after() || buffer_.size() < cfg.batch_size) return out;
    double loss = 0, q = 0, gn = 0;
    for (Index k = 0; k < cfg.epochs; ++k) {
      buffer_.sample(sampler_, batch_);
      learner.set_batch(batch_);
      const auto st = learner.update(learner.policies(), 1);
      loss += st.loss;
      q += st.mean_q;
      gn += st.grad_norm;
      out.flops += st.flops;
      out.finite = out.finite && st.finite;
      ++out.gradient_steps;
    }
    learner.finish_update();
    const double n = static_cast<double>(out.gradient_steps);
    out.loss = loss / n;
    out.mean_q = q / n;
    out.grad_norm = gn / n;
    return out;
  }

  /// Collects at least `n.count` transitions in whole batched steps (batched_steps_for: a
  /// budget that is not a multiple of num_envs is rounded up), then trains.
  template <class Learner>
    requires EpisodeRunnerConfig<LearnerConfigOf<Learner>>
  EpisodeRunStats run(Learner& learner, Transitions n) {
    return run(learner, batched_steps_for(n, env_.num_envs()));
  }

  /// A bare integer does not say whether it counts batched steps or transitions.
  template <class Learner, std::integral I>
  EpisodeRunStats run(Learner&, I) {
    static_assert(sizeof(I) == 0, REMARL_STEP_COUNT_UNNAMED_("remarl::EpisodeRunner::run"));
    return {};
  }

  /// Counters, RNG streams and, when `with_buffer`, the stored episodes (then a resume is bit-exact).
  template <class Writer>
  void save(Writer& w, std::string_view prefix, bool with_buffer) const {
    detail::save_runner_state(w, std::string(prefix), env_steps_, explore_, sampler_, buffer_, with_buffer);
  }
  /// Reads what `save` wrote; with `with_buffer` (the run's own setting) the checkpoint must say the same.
  template <class Reader>
  void load(const Reader& r, std::string_view prefix, std::optional<bool> with_buffer = std::nullopt) {
    detail::load_runner_state(r, std::string(prefix), env_steps_, explore_, sampler_, buffer_,
                              "remarl::EpisodeRunner::load", with_buffer);
  }

 private:
  Env& env_;
  EpisodeBuffer buffer_;
  EpisodeBatch batch_;
  Rng explore_, sampler_;
  detail::EpisodeTracker tracker_;
  Matrix obs_, state_, hidden_;
  FlagMatrix masks_, final_masks_;
  VectorI actions_;
  Vector rewards_;
  std::int64_t env_steps_ = 0;
};

}  // namespace remarl

#endif  // REMARL_TRAIN_EPISODE_RUNNER_HPP
