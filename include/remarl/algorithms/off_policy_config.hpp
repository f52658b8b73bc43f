// remarl/algorithms/off_policy_config.hpp — settings and step statistics of the off-policy learners (MADDPG, FACMAC and their recursive forms).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_OFF_POLICY_CONFIG_HPP
#define REMARL_ALGORITHMS_OFF_POLICY_CONFIG_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "remarl/algorithms/off_policy_levels.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Which off-policy actor step a learner takes (paper §4.2; specs/offpolicy.md).
enum class OffPolicyStyle {
  /// MADDPG (FACMAC's cooperative baseline): agent i's term is Q(s, a_i = μ_i(o_i), a_-i) with
  /// the others' actions from the **buffer** at level 1 (eq. 11 with k = 1); the actor loss
  /// averages over the N·B (agent, transition) terms.
  kMaddpg,
  /// FACMAC: level 1 evaluates Q_tot(s, μ_1(o_1), …, μ_N(o_N)) with every agent's **current**
  /// action at once (the centralised policy gradient); the loss averages over the B transitions.
  kFacmac,
};

/// Which actions MADDPG's level 1 gives the other agents.
enum class MaddpgOthers {
  kBuffer,  ///< the buffer's (the replayed behaviour actions; MADDPG as published, the default)
  kPolicy,  ///< the others' current policy actions μ_θ(o_-i) (no gradient through them)
};

/// Settings of an OffPolicyLearner. Defaults are the paper's MAMuJoCo settings (§5.2: 400-300
/// MLPs) on FACMAC's facmac_mamujoco.yaml (specs/offpolicy.md).
struct OffPolicyConfig {
  // Sizes (from the environment).
  Index num_agents = 1;  ///< N
  Index obs_dim = 1;     ///< rows of an agent's observation
  Index state_dim = 1;   ///< rows of the global state (the critic's / mixer's input)
  Index action_dim = 1;  ///< continuous action rows per agent, in [-1, 1] (tanh actor); 0 when discrete
  /// Discrete actions (SMAX): > 0 with action_dim = 0. The actor outputs logits; the critic sees
  /// one-hot actions, the actor step straight-through Gumbel-softmax samples (nn/gumbel_softmax.hpp)
  /// under the action masks, the TD target the target actors' greedy (masked argmax) actions.
  Index n_actions = 0;
  double gumbel_tau = 1.0;             ///< Gumbel-softmax temperature (discrete)
  double epsilon_start = 0.5;          ///< behaviour: ε-mixed softmax sampling, ε from this ...
  double epsilon_end = 0.05;           ///< ... to this ...
  std::int64_t epsilon_anneal_steps = 50000;  ///< ... linearly over these env steps (FACMAC's SMAC settings)
  // Networks.
  std::vector<Index> actor_hidden{400, 300};   ///< the actor's hidden layers (ReLU), tanh output
  std::vector<Index> critic_hidden{400, 300};  ///< the critic's (or per-agent utility's) hidden layers
  bool shared_actor = true;  ///< one actor network for all agents (FACMAC), or one per agent
  bool agent_id = false;     ///< a shared actor also sees the agent-id one-hot (FACMAC's MAMuJoCo: no)
  OffPolicyStyle style = OffPolicyStyle::kFacmac;
  MaddpgOthers maddpg_others = MaddpgOthers::kBuffer;  ///< MADDPG's level-1 others (not read by FACMAC)
  // Levels (Recursion over this learner).
  LevelStep level_step = LevelStep::kOptimizer;  ///< how the levels below the last step
  double level_lr = 1e-3;                        ///< η_look of LevelStep::kGradient
  int level_inner_steps = 1;                     ///< plain gradient steps per level below the last (kGradient)
  // Optimisation.
  Index batch_size = 100;      ///< transitions per iteration
  double gamma = 0.99;         ///< discount
  double tau = 0.001;          ///< Polyak rate of every target network, after each iteration
  double lr = 1e-3;            ///< actor learning rate (Adam)
  double critic_lr = 1e-3;     ///< critic (and mixer) learning rate (Adam)
  double adam_eps = 0.01;      ///< Adam's eps (FACMAC's optimizer_epsilon)
  double max_grad_norm = 0.5;  ///< global L2 gradient clip, per optimiser
  double action_reg = 1e-3;    ///< actor loss += action_reg · mean(μ²) (continuous actions only)
  // Exploration and schedule (read by the runner, train/off_policy_runner.hpp).
  std::int64_t start_steps = 10000;     ///< uniform random actions for the first env steps
  double noise = 0.1;                   ///< Gaussian exploration noise σ, then clamped to [-1, 1]
  std::int64_t learning_starts = 1000;  ///< train once the buffer holds more transitions than this
  Index buffer_capacity = 1000000;      ///< replay buffer size (transitions)
  int gradient_chunks = 1;              ///< transition chunks per step (fixed: results never depend on threads)
  int num_threads = 1;                  ///< threads for the chunks (1 = the calling thread)
  std::uint64_t seed = 0;               ///< initialisation seed

  /// Throws remarl::Error naming the first bad field and what is expected.
  void validate() const {
    constexpr const char* w = "remarl::OffPolicyConfig: ";
    REMARL_CHECK(num_agents >= 1 && obs_dim >= 1 && state_dim >= 1, w, "num_agents ", num_agents, ", obs_dim ",
                 obs_dim, ", state_dim ", state_dim, ", expected all >= 1");
    REMARL_CHECK((action_dim > 0) != (n_actions > 0) && action_dim >= 0 && n_actions >= 0, w, "action_dim ",
                 action_dim, ", n_actions ", n_actions,
                 ", expected exactly one > 0 (action_dim: continuous actions, n_actions: discrete)");
    REMARL_CHECK(std::isfinite(gumbel_tau) && gumbel_tau > 0, w, "gumbel_tau is ", gumbel_tau, ", expected > 0");
    REMARL_CHECK(epsilon_start >= 0 && epsilon_start <= 1 && epsilon_end >= 0 && epsilon_end <= 1, w,
                 "epsilon_start ", epsilon_start, ", epsilon_end ", epsilon_end, ", expected both in [0, 1]");
    REMARL_CHECK(epsilon_anneal_steps >= 0, w, "epsilon_anneal_steps is ", epsilon_anneal_steps, ", expected >= 0");
    for (Index h : actor_hidden) REMARL_CHECK(h >= 1, w, "actor_hidden has a layer of ", h, " units, expected >= 1");
    for (Index h : critic_hidden) REMARL_CHECK(h >= 1, w, "critic_hidden has a layer of ", h, " units, expected >= 1");
    REMARL_CHECK(batch_size >= 1, w, "batch_size is ", batch_size, ", expected >= 1");
    REMARL_CHECK(gamma >= 0 && gamma <= 1, w, "gamma is ", gamma, ", expected in [0, 1]");
    REMARL_CHECK(tau > 0 && tau <= 1, w, "tau is ", tau, ", expected in (0, 1] (1 = copy the online networks)");
    REMARL_CHECK(std::isfinite(lr) && lr > 0, w, "lr is ", lr, ", expected > 0");
    REMARL_CHECK(std::isfinite(critic_lr) && critic_lr > 0, w, "critic_lr is ", critic_lr, ", expected > 0");
    REMARL_CHECK(std::isfinite(adam_eps) && adam_eps > 0, w, "adam_eps is ", adam_eps, ", expected > 0");
    REMARL_CHECK(max_grad_norm > 0, w, "max_grad_norm is ", max_grad_norm, ", expected > 0");
    REMARL_CHECK(std::isfinite(action_reg) && action_reg >= 0, w, "action_reg is ", action_reg, ", expected >= 0");
    REMARL_CHECK(start_steps >= 0, w, "start_steps is ", start_steps, ", expected >= 0");
    REMARL_CHECK(std::isfinite(noise) && noise >= 0, w, "noise is ", noise, ", expected >= 0");
    REMARL_CHECK(learning_starts >= 0, w, "learning_starts is ", learning_starts, ", expected >= 0");
    REMARL_CHECK(buffer_capacity >= 1, w, "buffer_capacity is ", buffer_capacity, ", expected >= 1");
    REMARL_CHECK(gradient_chunks >= 1 && gradient_chunks <= batch_size, w, "gradient_chunks is ", gradient_chunks,
                 ", expected in [1, batch_size = ", batch_size, "]");
    REMARL_CHECK(num_threads >= 1, w, "num_threads is ", num_threads, ", expected >= 1");
    REMARL_CHECK(std::isfinite(level_lr) && level_lr > 0, w, "level_lr is ", level_lr, ", expected > 0");
    REMARL_CHECK(level_inner_steps >= 1, w, "level_inner_steps is ", level_inner_steps, ", expected >= 1");
  }
  [[nodiscard]] bool discrete() const noexcept { return n_actions > 0; }
  /// Rows of one agent's action as the critic sees it: action_dim, or the one-hot's n_actions.
  [[nodiscard]] Index action_width() const noexcept { return discrete() ? n_actions : action_dim; }
  /// The behaviour policy's ε after `env_steps` environment steps (discrete actions).
  [[nodiscard]] double epsilon(std::int64_t env_steps) const noexcept {
    if (epsilon_anneal_steps <= 0) return epsilon_end;
    const double f = std::min(1.0, static_cast<double>(env_steps) / static_cast<double>(epsilon_anneal_steps));
    return epsilon_start + (epsilon_end - epsilon_start) * f;
  }
};

/// What the critic step (begin_update) reports.
struct OffPolicyCriticStats {
  double critic_loss = 0.0;  ///< mean (Q(s, a) − y)² over the batch
  double mean_q = 0.0;       ///< mean Q(s, a) of the buffer's actions
  double mean_target = 0.0;  ///< mean TD target y
  double grad_norm = 0.0;    ///< pre-clip gradient norm
  bool finite = true;
};

/// What one actor level (update) reports.
struct OffPolicyActorStats {
  double actor_loss = 0.0;  ///< −weighted mean Q + action_reg · mean(μ²)
  double mean_q = 0.0;      ///< mean Q of the joint actions this level evaluated
  double grad_norm = 0.0;   ///< pre-clip gradient norm
  /// Level k >= 2: ‖g_k − g_1‖ / ‖g_1‖ of the pre-clip actor gradients at θ (summed in double;
  /// NaN at level 1, or when level 1 did not run in this iteration).
  double grad_change = std::numeric_limits<double>::quiet_NaN();
  /// Level k >= 2: the RMS change of the others' actions it responded to against level 1's
  /// (over every action entry of the batch; NaN at level 1).
  double others_change = std::numeric_limits<double>::quiet_NaN();
  /// Level k >= 2 that takes the optimiser's step: how much recursion changed the committed
  /// step, ‖θ^(k) − θ^plain‖ / ‖θ^plain − θ‖, where θ^plain is the optimiser's step from the same
  /// θ and moments with level 1's gradient g_1: the plain learner's step on this batch (with
  /// LevelStep::kOptimizer and K = 2 it is level_step_2 / level_step_1; NaN at level 1, at a level
  /// of eq. 2's plain steps, or when level 1 did not run in this iteration).
  double effect = std::numeric_limits<double>::quiet_NaN();
  bool finite = true;
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_OFF_POLICY_CONFIG_HPP
