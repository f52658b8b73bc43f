// remarl/train/rollout_policy.hpp — what the on-policy runner and the evaluator need from a policy.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_ROLLOUT_POLICY_HPP
#define REMARL_TRAIN_ROLLOUT_POLICY_HPP

#include <concepts>

#include "remarl/core/abi.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A rollout policy acts on a whole batch of agent columns at once (column `e·N + i`) and
/// values observations with its critic. PpoLearner models these; so can any user type.
/// @code
/// struct MyPolicy {
///   bool per_agent_values() const;                          // V(o_i) per agent or V(s) per copy
///   void values(const Matrix& obs, const Matrix& state, Vector& out);     // out: value columns
///   // discrete:   masks n_actions x columns, 1 = available
///   void act(const Matrix& obs, const FlagMatrix& masks, Rng& rng, VectorI& a, Vector& logp);
///   void act_greedy(const Matrix& obs, const FlagMatrix& masks, VectorI& a);
///   // continuous: a = raw (unclipped) samples, action_dim x columns
///   void act(const Matrix& obs, Rng& rng, Matrix& a, Vector& logp);
///   void act_greedy(const Matrix& obs, Matrix& a);
/// };
/// @endcode

/// Critic part: `values(obs, state, out)` writes one value per value column, `num_envs` for a
/// centralised V(s), `num_envs·num_agents` when `per_agent_values()`.
template <class P>
concept RolloutCritic = requires(P& p, const P& cp, const Matrix& obs, const Matrix& state, Vector& out) {
  { cp.per_agent_values() } -> std::convertible_to<bool>;
  p.values(obs, state, out);
};

/// Discrete actor: samples (with log-probabilities) and greedy actions under action masks.
template <class P>
concept DiscreteRolloutPolicy =
    RolloutCritic<P> && requires(P& p, const Matrix& obs, const FlagMatrix& masks, Rng& rng, VectorI& a, Vector& lp) {
      p.act(obs, masks, rng, a, lp);
      p.act_greedy(obs, masks, a);
    };

/// Continuous actor: raw Gaussian samples (with log-probabilities) and the mean action.
template <class P>
concept ContinuousRolloutPolicy =
    RolloutCritic<P> && requires(P& p, const Matrix& obs, Rng& rng, Matrix& a, Vector& lp) {
      p.act(obs, rng, a, lp);
      p.act_greedy(obs, a);
    };

/// Recurrent discrete actor (a PPO learner with a GRU actor, algorithms/ppo_learner.hpp): the
/// caller owns the actor's hidden state `h` (hidden_size × columns; zero where an episode
/// starts), which `act` advances by one step. OnPolicyRunner keeps it across steps and
/// collections, zeroes the columns of finished copies, and stores it at every sequence start in
/// the buffer (RolloutSpec::hidden_size > 0).
template <class P>
concept RecurrentDiscreteRolloutPolicy =
    DiscreteRolloutPolicy<P> && requires(P& p, const P& cp, const Matrix& obs, const FlagMatrix& masks, Rng& rng,
                                         Matrix& h, VectorI& a, Vector& lp) {
      { cp.hidden_size() } -> std::convertible_to<Index>;
      p.act(obs, masks, rng, h, a, lp);
    };

/// What an evaluation needs of a discrete policy: greedy actions under masks (no critic).
template <class P>
concept GreedyDiscretePolicy = requires(P& p, const Matrix& obs, const FlagMatrix& masks, VectorI& a) {
  p.act_greedy(obs, masks, a);
};

/// What an evaluation needs of a continuous policy: its noise-free action (the Gaussian mean, or
/// a deterministic policy's μ(o)), action_dim × columns. Off-policy learners model this.
template <class P>
concept GreedyContinuousPolicy = requires(P& p, const Matrix& obs, Matrix& a) {
  p.act_greedy(obs, a);
};

}  // namespace remarl

#endif  // REMARL_TRAIN_ROLLOUT_POLICY_HPP
