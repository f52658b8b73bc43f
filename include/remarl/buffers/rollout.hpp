// remarl/buffers/rollout.hpp — the on-policy rollout buffer: num_steps x num_envs of batched steps.
// SPDX-License-Identifier: MIT
#ifndef REMARL_BUFFERS_ROLLOUT_HPP
#define REMARL_BUFFERS_ROLLOUT_HPP

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Sizes of a rollout. Exactly one of `n_actions` (discrete) and `action_dim` (continuous) is > 0.
struct RolloutSpec {
  Index num_steps = 128;   ///< T: steps per copy per iteration
  Index num_envs = 64;     ///< E: environment copies
  Index num_agents = 1;    ///< N: agents per copy
  Index obs_dim = 1;       ///< rows of an agent's observation
  Index state_dim = 1;     ///< rows of a copy's global state
  Index n_actions = 0;     ///< discrete actions (0 for continuous)
  Index action_dim = 0;    ///< continuous action size (0 for discrete)
  bool per_agent_values = false;  ///< critic per agent column (IPPO, V(o_i)) or per copy (V(s))
  /// Recurrent actors: rows of the actor's hidden state stored at every sequence start (0: a
  /// feed-forward actor, nothing stored).
  Index hidden_size = 0;
  /// Recurrent actors: L, the steps of one training sequence (L divides num_steps; the buffer
  /// stores the hidden state before steps 0, L, 2L, ...). Not read when hidden_size is 0.
  Index sequence_length = 0;

  /// Throws remarl::Error naming the first bad field; `who` starts the message (a config that
  /// holds these sizes passes its own name, so its users see where the setting came from).
  void validate(const char* who = "remarl::RolloutSpec") const {
    REMARL_CHECK(num_steps >= 1, who, ": num_steps is ", num_steps, ", expected >= 1");
    REMARL_CHECK(num_envs >= 1, who, ": num_envs is ", num_envs, ", expected >= 1");
    REMARL_CHECK(num_agents >= 1, who, ": num_agents is ", num_agents, ", expected >= 1");
    REMARL_CHECK(obs_dim >= 1, who, ": obs_dim is ", obs_dim, ", expected >= 1");
    REMARL_CHECK(state_dim >= 1, who, ": state_dim is ", state_dim, ", expected >= 1");
    REMARL_CHECK(n_actions >= 0 && action_dim >= 0 && (n_actions > 0) != (action_dim > 0), who, ": n_actions is ",
                 n_actions, " and action_dim is ", action_dim,
                 ", expected exactly one > 0 (n_actions for discrete, action_dim for continuous actions)");
    REMARL_CHECK(hidden_size >= 0, who, ": hidden_size is ", hidden_size, ", expected >= 0 (0: feed-forward actor)");
    if (hidden_size > 0)
      REMARL_CHECK(sequence_length >= 1 && num_steps % sequence_length == 0, who, ": sequence_length is ",
                   sequence_length, " for num_steps ", num_steps,
                   ", expected a divisor of num_steps (the rollout is cut into sequences of that many steps)");
  }
  friend bool operator==(const RolloutSpec&, const RolloutSpec&) = default;
  [[nodiscard]] bool discrete() const noexcept { return n_actions > 0; }
  /// Agent columns per step (E·N).
  [[nodiscard]] Index agent_columns() const noexcept { return num_envs * num_agents; }
  /// Value columns per step: E·N for per-agent critics, E for a centralised V(s).
  [[nodiscard]] Index value_columns() const noexcept { return per_agent_values ? num_envs * num_agents : num_envs; }
  /// True when the actor is recurrent (hidden states are stored).
  [[nodiscard]] bool recurrent() const noexcept { return hidden_size > 0; }
  /// Sequences per copy and agent: num_steps / sequence_length (0 for a feed-forward actor).
  [[nodiscard]] Index sequences_per_copy() const noexcept { return recurrent() ? num_steps / sequence_length : 0; }
};

/// One iteration's on-policy data, allocated once (every matrix sized at construction) and
/// overwritten by each collection. Layout (one column a sample, as the environments write it):
///
/// | member | shape | column of (step t, copy e, agent i) |
/// |---|---|---|
/// | observations | obs_dim × T·E·N | (t·E + e)·N + i |
/// | actions / continuous_actions | T·E·N / action_dim × T·E·N | same |
/// | action_masks | n_actions × T·E·N (discrete) | same |
/// | active, log_probs | T·E·N | same |
/// | states | state_dim × T·E | t·E + e |
/// | rewards | E·N × T | row e·N + i, column t |
/// | values, bootstrap_values | value_columns × T | row e (V(s)) or e·N + i (per agent), column t |
/// | last_values | value_columns | V of the observation after step T−1 |
/// | terminated, truncated | E × T | row e, column t |
/// | hidden_states | hidden_size × Q·E·N (recurrent actors) | (q·E + e)·N + i: the state before step q·L |
///
/// `log_probs` and `values` are the behaviour policy's and the old critic's at collection;
/// `bootstrap_values(·, t)` is V(final observation) where copy e was truncated at step t (0
/// elsewhere); `continuous_actions` holds the raw Gaussian samples (before clipping to [-1, 1]),
/// so their log-probabilities can be recomputed exactly. `hidden_states` (only for a recurrent
/// actor, `spec.hidden_size > 0`; Q = num_steps / sequence_length) holds the actor's hidden state
/// at the start of each training sequence: column (q·E + e)·N + i is agent i of copy e's state
/// before step q·L, after the runner zeroed it for an episode that ended at step q·L − 1 (so a
/// learner re-running the sequence from it needs no reset at the sequence's first step).
class RolloutBuffer {
 public:
  explicit RolloutBuffer(const RolloutSpec& spec) : spec_(spec) {
    spec_.validate();
    const Index T = spec.num_steps, E = spec.num_envs, cols = T * spec.agent_columns();
    observations.setZero(spec.obs_dim, cols);
    states.setZero(spec.state_dim, T * E);
    if (spec.discrete()) {
      actions.setZero(cols);
      action_masks.setOnes(spec.n_actions, cols);
    } else {
      continuous_actions.setZero(spec.action_dim, cols);
    }
    active.setOnes(cols);
    log_probs.setZero(cols);
    rewards.setZero(spec.agent_columns(), T);
    values.setZero(spec.value_columns(), T);
    bootstrap_values.setZero(spec.value_columns(), T);
    last_values.setZero(spec.value_columns());
    terminated.setZero(E, T);
    truncated.setZero(E, T);
    if (spec.recurrent()) hidden_states.setZero(spec.hidden_size, spec.sequences_per_copy() * spec.agent_columns());
  }

  [[nodiscard]] const RolloutSpec& spec() const noexcept { return spec_; }
  /// Environment steps held: T·E (each with N agent columns).
  [[nodiscard]] Index num_samples() const noexcept { return spec_.num_steps * spec_.num_envs; }
  /// Agent columns held: T·E·N.
  [[nodiscard]] Index num_agent_columns() const noexcept { return num_samples() * spec_.num_agents; }

  Matrix observations;
  Matrix states;
  VectorI actions;
  Matrix continuous_actions;
  FlagMatrix action_masks;
  Flags active;
  Vector log_probs;
  Matrix rewards;
  Matrix values;
  Matrix bootstrap_values;
  Vector last_values;
  FlagMatrix terminated;
  FlagMatrix truncated;
  Matrix hidden_states;

 private:
  RolloutSpec spec_;
};

}  // namespace remarl

#endif  // REMARL_BUFFERS_ROLLOUT_HPP
