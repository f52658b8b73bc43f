// remarl/algorithms/ppo_config.hpp — PpoConfig and its checks, the PPO family's statistics.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_CONFIG_HPP
#define REMARL_ALGORITHMS_PPO_CONFIG_HPP

#include <cmath>
#include <cstdint>
#include <vector>

#include "remarl/algorithms/value_critic.hpp"
#include "remarl/buffers/rollout.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What ReMAPPO's PPO clip acts on at levels k >= 2 (PpoConfig::ratio_clip).
enum class RatioClip {
  kJoint,         ///< the joint ratio r'_i = ρ_i · Π_{j≠i} π^(k−1)_j/π_j (paper eq. 8)
  kSelfWeighted,  ///< the self ratio ρ_i, times the truncated non-self weight (our variant)
};

/// Settings of PpoLearner. Defaults are the paper's on-policy settings (section 5.1): Adam with
/// lr 4e-3 annealed linearly to 0, hidden 128 ReLU (two layers), 2 minibatches, 2 epochs, max
/// grad norm 0.5, GAE λ 0.95, clip 0.2, value coefficient 0.5, no entropy bonus, γ 0.99,
/// 64 envs x 128 steps. Build with designated initializers:
/// `PpoConfig{.num_agents = 3, .obs_dim = 32, .state_dim = 64, .n_actions = 9}`.
struct PpoConfig {
  // ---- problem (no defaults that could be right: set them from the environment) ----
  Index num_agents = 1;   ///< N agents per copy
  Index obs_dim = 1;      ///< rows of an agent's observation
  Index state_dim = 1;    ///< rows of the global state (the MAPPO critic's input)
  Index n_actions = 0;    ///< discrete actions (masked categorical); 0 for continuous
  Index action_dim = 0;   ///< continuous action size (diagonal Gaussian); 0 for discrete
  // ---- data ----
  Index num_envs = 64;    ///< copies per rollout
  Index num_steps = 128;  ///< steps per copy per iteration
  // ---- architecture ----
  std::vector<Index> hidden = {128, 128};  ///< hidden layer sizes of actor and critic (ReLU)
  bool share_actor = true;  ///< one actor on [o_i ; one-hot i] for all agents, or one per agent
  CriticInput critic_input = CriticInput::kState;  ///< kState: MAPPO; kObservation: IPPO
  double init_log_std = 0.0;  ///< initial state-independent log σ (continuous actions)
  /// Recurrent actor (RecurrentPpoLearner only; docs/algorithms/remappo.md#recurrent): H of its
  /// Dense(H)-ReLU → GRU(H) → Dense(H)-ReLU → logits layout (JaxMARL's GRU_HIDDEN_DIM, 128).
  Index gru_hidden = 128;
  /// Recurrent actor: L, steps per training sequence (must divide num_steps; 0 = num_steps, the
  /// whole rollout as JaxMARL trains). Minibatches hold whole sequences: E · num_steps / L of
  /// them per epoch, num_minibatches must divide that count.
  Index sequence_length = 0;
  // ---- optimisation ----
  double lr = 4e-3;          ///< actor learning rate (Adam)
  double critic_lr = 4e-3;   ///< critic learning rate (its own Adam)
  bool anneal_lr = true;     ///< lr · (1 − iteration / total_iterations), to 0 at the end
  std::int64_t total_iterations = 1220;  ///< 1e7 env steps / (64 · 128), paper §5.1
  double adam_eps = 1e-5;    ///< Adam ε (as JaxMARL / CleanRL PPO)
  int num_epochs = 2;        ///< passes over the batch per update
  int num_minibatches = 2;   ///< minibatches per epoch; must divide num_envs · num_steps
  double clip_eps = 0.2;     ///< PPO clip ε on the (joint) ratio, eq. 5 / 8
  /// What the clip acts on at levels k >= 2: the joint ratio (kJoint, the paper's eq. 8, the
  /// default) or the self ratio, with the non-self factor as a weight truncated to
  /// [1 − factor_clip, 1 + factor_clip] (kSelfWeighted, our variant; docs/algorithms/remappo.md#self-clip).
  RatioClip ratio_clip = RatioClip::kJoint;
  double factor_clip = 0.2;  ///< δ of kSelfWeighted (>= 0; 0 gives MAPPO's update at every level)
  double value_clip_eps = 0.2;  ///< MAPPO's value clip; 0 disables it
  /// MAPPO's ValueNorm (Yu et al. 2022, §4 "value normalisation"): the critic learns returns
  /// standardised by running statistics, and `values()` returns them de-standardised. The
  /// statistics are a debiased exponential moving average over iterations (value_norm_beta).
  bool value_norm = false;
  double value_norm_beta = 0.99999;  ///< EMA factor per iteration (MAPPO's default; ~ a running mean)
  double vf_coef = 0.5;      ///< value-loss coefficient
  double ent_coef = 0.0;     ///< entropy bonus coefficient
  double max_grad_norm = 0.5;  ///< global grad-norm clip, per network (actor; critic)
  double gamma = 0.99;       ///< discount
  double gae_lambda = 0.95;  ///< GAE λ
  // ---- execution ----
  int gradient_chunks = 4;   ///< fixed column chunks per minibatch (results never depend on threads)
  int num_threads = 1;       ///< threads for the chunked gradients (1 = the calling thread only)
  std::uint64_t seed = 0;    ///< initialisation and minibatch shuffling

  /// The rollout this config trains on: its problem and data sizes, and the critic's value
  /// columns. These fields are validated by RolloutSpec::validate (one set of checks).
  [[nodiscard]] RolloutSpec rollout_spec() const {
    return {.num_steps = num_steps, .num_envs = num_envs, .num_agents = num_agents, .obs_dim = obs_dim,
            .state_dim = state_dim, .n_actions = n_actions, .action_dim = action_dim,
            .per_agent_values = critic_input == CriticInput::kObservation};
  }

  /// Throws remarl::Error naming the first invalid setting, its value and what is expected.
  void validate() const {
    constexpr const char* w = "remarl::PpoConfig: ";
    rollout_spec().validate("remarl::PpoConfig");
    REMARL_CHECK(n_actions != 1, w, "n_actions is 1, expected >= 2 (a single action leaves nothing to learn)");
    REMARL_CHECK(!hidden.empty(), w, "hidden is empty, expected at least one hidden layer size");
    for (std::size_t l = 0; l < hidden.size(); ++l)
      REMARL_CHECK(hidden[l] >= 1, w, "hidden[", l, "] is ", hidden[l], ", expected >= 1");
    REMARL_CHECK(gru_hidden >= 1, w, "gru_hidden is ", gru_hidden, ", expected >= 1");
    REMARL_CHECK(sequence_length >= 0 && sequence_length <= num_steps &&
                     (sequence_length == 0 || num_steps % sequence_length == 0),
                 w, "sequence_length is ", sequence_length, " for num_steps ", num_steps,
                 ", expected 0 (the whole rollout) or a divisor of num_steps");
    REMARL_CHECK(std::isfinite(init_log_std), w, "init_log_std is ", init_log_std, ", expected finite");
    REMARL_CHECK(std::isfinite(lr) && lr >= 0, w, "lr is ", lr, ", expected a finite value >= 0");
    REMARL_CHECK(std::isfinite(critic_lr) && critic_lr >= 0, w, "critic_lr is ", critic_lr,
                 ", expected a finite value >= 0");
    REMARL_CHECK(total_iterations >= 1, w, "total_iterations is ", total_iterations,
                 ", expected >= 1 (the learning rate anneals to 0 over it)");
    REMARL_CHECK(std::isfinite(adam_eps) && adam_eps > 0, w, "adam_eps is ", adam_eps, ", expected > 0");
    REMARL_CHECK(num_epochs >= 1, w, "num_epochs is ", num_epochs, ", expected >= 1");
    REMARL_CHECK(num_minibatches >= 1, w, "num_minibatches is ", num_minibatches, ", expected >= 1");
    REMARL_CHECK((num_envs * num_steps) % num_minibatches == 0, w, "num_minibatches (", num_minibatches,
                 ") does not divide the batch of num_envs * num_steps = ", num_envs * num_steps,
                 " samples. Choose a divisor so every minibatch has the same size");
    REMARL_CHECK(std::isfinite(clip_eps) && clip_eps > 0, w, "clip_eps is ", clip_eps, ", expected > 0");
    REMARL_CHECK(std::isfinite(factor_clip) && factor_clip >= 0, w, "factor_clip is ", factor_clip,
                 ", expected a finite value >= 0");
    REMARL_CHECK(std::isfinite(value_clip_eps) && value_clip_eps >= 0, w, "value_clip_eps is ", value_clip_eps,
                 ", expected >= 0 (0 disables value clipping)");
    REMARL_CHECK(value_norm_beta > 0 && value_norm_beta < 1, w, "value_norm_beta is ", value_norm_beta,
                 ", expected in (0, 1)");
    REMARL_CHECK(std::isfinite(vf_coef) && vf_coef >= 0, w, "vf_coef is ", vf_coef, ", expected >= 0");
    REMARL_CHECK(std::isfinite(ent_coef) && ent_coef >= 0, w, "ent_coef is ", ent_coef, ", expected >= 0");
    REMARL_CHECK(std::isfinite(max_grad_norm) && max_grad_norm > 0, w, "max_grad_norm is ", max_grad_norm,
                 ", expected > 0");
    REMARL_CHECK(gamma >= 0 && gamma <= 1, w, "gamma is ", gamma, ", expected in [0, 1]");
    REMARL_CHECK(gae_lambda >= 0 && gae_lambda <= 1, w, "gae_lambda is ", gae_lambda, ", expected in [0, 1]");
    REMARL_CHECK(gradient_chunks >= 1 && gradient_chunks <= num_envs * num_steps / num_minibatches, w,
                 "gradient_chunks is ", gradient_chunks, ", expected in [1, samples per minibatch = ",
                 num_envs * num_steps / num_minibatches, "]");
    REMARL_CHECK(num_threads >= 1, w, "num_threads is ", num_threads, ", expected >= 1");
  }
};

/// What one level's actor update did (averages over all minibatch steps).
struct PpoStats {
  double policy_loss = 0.0;     ///< mean clipped-surrogate loss (eq. 5 / 8, as a loss)
  double entropy = 0.0;         ///< mean policy entropy
  double approx_kl = 0.0;       ///< mean (r − 1) − log r of the self ratio
  double clip_fraction = 0.0;   ///< fraction of live columns with |r − 1| > ε, r the ratio the clip acts on (joint r' by default)
  double grad_norm = 0.0;       ///< mean pre-clip actor gradient norm
  double max_abs_log_factor = 0.0;  ///< max |log Π_{j≠i} π^(k−1)_j/π_j| over finite entries (0 at level 1)
  /// Fraction of live columns where the min of eq. 5 / 8 took the clipped branch (the sample gave
  /// no gradient): r' > 1+ε with A > 0, or r' < 1−ε with A < 0. Averaged like clip_fraction.
  double no_grad_fraction = 0.0;
  /// Non-finite values met: entries of the non-self log factor (each live column once per level)
  /// plus joint log-ratios log π' − log π + log factor (each live column once per epoch).
  std::int64_t nonfinite = 0;
  /// Joint log-ratios beyond ±ImportanceRatio::kMaxLogRatio (clamped before the exp), counted
  /// like the log-ratios in `nonfinite`.
  std::int64_t clamped_log_ratios = 0;
  bool finite = true;           ///< false when a loss or gradient was not finite (divergence)
};

/// What `begin_update()` prepared for this iteration (reaches Recursion's `report.begin_stats`).
struct PpoBatchStats {
  Index live_columns = 0;         ///< live agent columns of the batch (the actor loss's samples)
  Index critic_columns = 0;       ///< live value columns (the critic loss's samples)
  double value_norm_mu = 0.0;     ///< ValueNorm's μ after this batch (0 when value_norm is off)
  double value_norm_sigma = 1.0;  ///< ValueNorm's σ after this batch (1 when value_norm is off)
};

/// What the once-per-iteration critic update did.
struct PpoCriticStats {
  double value_loss = 0.0;  ///< mean (clipped) value loss, before vf_coef (in standardised units with value_norm)
  double grad_norm = 0.0;   ///< mean pre-clip critic gradient norm
  bool finite = true;
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_CONFIG_HPP
