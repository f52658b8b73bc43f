// remarl/train/on_policy_runner.hpp — collects num_steps x num_envs of on-policy data from any batched env.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_ON_POLICY_RUNNER_HPP
#define REMARL_TRAIN_ON_POLICY_RUNNER_HPP

#include <cstdint>

#include "remarl/buffers/rollout.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/train/episode_tracker.hpp"
#include "remarl/train/rollout_policy.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Collects on-policy rollouts from ANY batched environment (concepts/multi_agent_env.hpp):
/// it reads only the concept's matrices, never the environment's type.
///
/// Per step t: the critic values the current observations/state, the actor samples actions
/// (under the masks for discrete envs; raw Gaussian samples clipped to [-1, 1] for continuous
/// ones), the env steps (auto-resetting finished copies), and where a copy was truncated (not
/// terminated) the critic values its final observation/state, so GAE can bootstrap. After T
/// steps the critic values the observations the next collection starts from (`last_values`).
/// Consecutive collections continue the same episodes (the env is reset once, by the runner's
/// constructor). Sampling draws from one RNG stream, serially: results depend only on the seed.
/// No allocation per step after construction.
///
/// **Recurrent actors** (a buffer with `spec().hidden_size > 0`, a policy modelling
/// RecurrentDiscreteRolloutPolicy): the runner owns the actors' hidden state (`hidden()`, one
/// column per agent column), passes it to `act`, which advances it, zeroes the columns of a copy
/// whose episode ended (it auto-resets), and writes it into `buffer.hidden_states` before every
/// `sequence_length`-th step.
///
/// **The critic it assumes.** The runner records a *state-value* critic's values (RolloutCritic:
/// V(s) per copy or V(o_i) per agent column), because the buffer it fills is what GAE reads
/// (values, truncation bootstraps, last values). That is the whole on-policy family here (MAPPO,
/// IPPO, ReMAPPO). An on-policy learner without a V critic can still use it: model RolloutCritic
/// with `values()` writing zeros, and GAE(γ, λ) over the buffer becomes the λ-discounted return
/// Σ_l (γλ)^l r_{t+l} (λ = 1: REINFORCE's return). Learners with action-value critics Q(s, a)
/// (MADDPG, FACMAC) are off-policy and need a replay buffer, not this runner.
///
/// @tparam Env a MultiAgentEnv with discrete (`Actions = VectorI`) or continuous actions
template <MultiAgentEnv Env>
class OnPolicyRunner {
 public:
  static constexpr bool kDiscrete = DiscreteMultiAgentEnv<Env>;
  static_assert(DiscreteMultiAgentEnv<Env> || ContinuousMultiAgentEnv<Env>,
                "remarl::OnPolicyRunner<Env>: Env must model DiscreteMultiAgentEnv (Actions = VectorI, "
                "n_actions(), action_masks()) or ContinuousMultiAgentEnv (Actions = Matrix, action_dim()).");

  /// `num_steps`: batched steps per `collect` (each copy's rollout length T: T · num_envs transitions).
  /// Resets `env` with `seed` (copies draw from Rng::stream(seed, e)); actions from the runner's own stream.
  OnPolicyRunner(Env& env, Index num_steps, std::uint64_t seed)
      : env_(env), num_steps_(num_steps), sampler_(Rng::stream(seed, 0x5A3D1E)) {
    REMARL_CHECK(num_steps >= 1, "remarl::OnPolicyRunner: num_steps is ", num_steps, ", expected >= 1");
    const Index cols = env.num_envs() * env.num_agents();
    env_.reset(seed);
    log_probs_.setZero(cols);
    if constexpr (kDiscrete) {
      actions_.setZero(cols);
    } else {
      raw_actions_.setZero(env.action_dim(), cols);
      env_actions_.setZero(env.action_dim(), cols);
    }
    tracker_.reset(env.num_envs());
  }

  /// The buffer layout matching this runner's environment (`per_agent_values` as the critic).
  [[nodiscard]] RolloutSpec spec(bool per_agent_values) const {
    RolloutSpec s;
    s.num_steps = num_steps_;
    s.num_envs = env_.num_envs();
    s.num_agents = env_.num_agents();
    s.obs_dim = env_.obs_dim();
    s.state_dim = env_.state_dim();
    if constexpr (kDiscrete) {
      s.n_actions = env_.n_actions();
    } else {
      s.action_dim = env_.action_dim();
    }
    s.per_agent_values = per_agent_values;
    return s;
  }

  /// Fills `buffer` with num_steps steps of every copy. Returns the episodes that ended.
  template <class Policy>
  EpisodeStats collect(Policy& policy, RolloutBuffer& buffer) {
    constexpr const char* where = "remarl::OnPolicyRunner::collect";
    if constexpr (kDiscrete) {
      static_assert(DiscreteRolloutPolicy<Policy>,
                    "remarl::OnPolicyRunner: the environment has discrete actions; the policy must model "
                    "DiscreteRolloutPolicy (train/rollout_policy.hpp), e.g. a PpoLearner with n_actions > 0.");
    } else {
      static_assert(ContinuousRolloutPolicy<Policy>,
                    "remarl::OnPolicyRunner: the environment has continuous actions; the policy must model "
                    "ContinuousRolloutPolicy (train/rollout_policy.hpp), e.g. a PpoLearner with action_dim > 0.");
    }
    const RolloutSpec& s = buffer.spec();
    const RolloutSpec want = spec(policy.per_agent_values());
    REMARL_CHECK(s.num_steps == want.num_steps && s.num_envs == want.num_envs && s.num_agents == want.num_agents &&
                     s.obs_dim == want.obs_dim && s.state_dim == want.state_dim && s.n_actions == want.n_actions &&
                     s.action_dim == want.action_dim && s.per_agent_values == want.per_agent_values,
                 where, ": the buffer's spec (T ", s.num_steps, ", E ", s.num_envs, ", N ", s.num_agents, ", obs ",
                 s.obs_dim, ", state ", s.state_dim, ", actions ", s.n_actions, "/", s.action_dim,
                 ") does not match the runner's environment and policy (T ", want.num_steps, ", E ", want.num_envs,
                 ", N ", want.num_agents, ", obs ", want.obs_dim, ", state ", want.state_dim, ", actions ",
                 want.n_actions, "/", want.action_dim, "). Build it with RolloutBuffer(runner.spec(...))");
    const Index E = s.num_envs, cols = s.agent_columns();
    const bool recurrent = s.recurrent();
    if (recurrent) {
      if constexpr (kDiscrete && RecurrentDiscreteRolloutPolicy<Policy>) {
        REMARL_CHECK(policy.hidden_size() == s.hidden_size, where, ": the buffer stores hidden states of ",
                     s.hidden_size, " rows, the policy's actor has ", policy.hidden_size(),
                     ". Build the buffer with RolloutBuffer(learner.rollout_spec())");
      } else {
        REMARL_CHECK(false, where, ": the buffer is for a recurrent actor (hidden_size ", s.hidden_size,
                     ") but the policy does not model RecurrentDiscreteRolloutPolicy (train/rollout_policy.hpp: "
                     "act(obs, masks, rng, hidden, actions, log_probs), discrete actions only)");
      }
      // The actors' memory starts at zero with the env's reset (construction) and then carries
      // over from one collection to the next, as the episodes do.
      if (hidden_.rows() != s.hidden_size || hidden_.cols() != cols) hidden_.setZero(s.hidden_size, cols);
    }
    tracker_.begin();
    for (Index t = 0; t < num_steps_; ++t) {
      const Matrix& obs = env_.observations();
      const Matrix& state = env_.state();
      buffer.observations.middleCols(t * cols, cols) = obs;
      buffer.states.middleCols(t * E, E) = state;
      buffer.active.segment(t * cols, cols) = env_.agent_active();
      policy.values(obs, state, values_);
      buffer.values.col(t) = values_;
      if constexpr (kDiscrete) {
        const FlagMatrix& masks = env_.action_masks();
        buffer.action_masks.middleCols(t * cols, cols) = masks;
        if constexpr (RecurrentDiscreteRolloutPolicy<Policy>) {
          if (recurrent) {
            // The state each training sequence starts from (BPTT re-runs the sequence from it).
            if (t % s.sequence_length == 0)
              buffer.hidden_states.middleCols((t / s.sequence_length) * cols, cols) = hidden_;
            policy.act(obs, masks, sampler_, hidden_, actions_, log_probs_);
          } else {
            policy.act(obs, masks, sampler_, actions_, log_probs_);
          }
        } else {
          policy.act(obs, masks, sampler_, actions_, log_probs_);
        }
        buffer.actions.segment(t * cols, cols) = actions_;
        buffer.log_probs.segment(t * cols, cols) = log_probs_;
        env_.step(actions_);
      } else {
        policy.act(obs, sampler_, raw_actions_, log_probs_);
        buffer.continuous_actions.middleCols(t * cols, cols) = raw_actions_;
        buffer.log_probs.segment(t * cols, cols) = log_probs_;
        env_actions_ = raw_actions_.cwiseMax(Scalar(-1)).cwiseMin(Scalar(1));
        env_.step(env_actions_);
      }
      buffer.rewards.col(t) = Eigen::Map<const Vector>(env_.rewards().data(), cols);
      const Flags& term = env_.terminated();
      const Flags& trunc = env_.truncated();
      buffer.terminated.col(t) = term;
      buffer.truncated.col(t) = trunc;
      buffer.bootstrap_values.col(t).setZero();
      bool any_truncated = false;
      for (Index e = 0; e < E; ++e) any_truncated |= (trunc(e) && !term(e));
      if (any_truncated) {
        // V(final observation) bootstraps the time-limited episodes (GAE's truncation case).
        policy.values(env_.final_observations(), env_.final_state(), values_);
        const Index g = s.value_columns() / E;
        for (Index e = 0; e < E; ++e)
          if (trunc(e) && !term(e)) buffer.bootstrap_values.col(t).segment(e * g, g) = values_.segment(e * g, g);
      }
      if (recurrent)  // finished copies auto-reset: their agents' next episode starts from h = 0
        for (Index e = 0; e < E; ++e)
          if (term(e) || trunc(e)) hidden_.middleCols(e * s.num_agents, s.num_agents).setZero();
      tracker_.add(env_);
    }
    policy.values(env_.observations(), env_.state(), values_);
    buffer.last_values = values_;
    return tracker_.stats(num_steps_ * E);
  }

  [[nodiscard]] Env& env() noexcept { return env_; }
  [[nodiscard]] Index num_steps() const noexcept { return num_steps_; }
  /// The sampling stream (e.g. to checkpoint it).
  [[nodiscard]] Rng& sampler() noexcept { return sampler_; }
  /// A recurrent actor's hidden state in flight (hidden_size × E·N, the state the next step acts
  /// from; empty before the first recurrent collection). Zero at construction, as the env is reset.
  [[nodiscard]] const Matrix& hidden() const noexcept { return hidden_; }
  [[nodiscard]] Matrix& hidden() noexcept { return hidden_; }

 private:
  Env& env_;
  Index num_steps_;
  Rng sampler_;
  VectorI actions_;
  Matrix raw_actions_, env_actions_;
  Vector log_probs_, values_;
  Matrix hidden_;
  detail::EpisodeTracker tracker_;
};

}  // namespace remarl

#endif  // REMARL_TRAIN_ON_POLICY_RUNNER_HPP
