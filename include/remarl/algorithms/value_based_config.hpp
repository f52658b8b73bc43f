// remarl/algorithms/value_based_config.hpp — settings and step statistics of the value-based learners (IQL, VDN, QMIX).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_VALUE_BASED_CONFIG_HPP
#define REMARL_ALGORITHMS_VALUE_BASED_CONFIG_HPP

#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>

#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// How the agents' utilities Q_i(τ_i, a_i) combine into the trained value (docs/algorithms/value_based.md).
enum class ValueMixing {
  kIql,   ///< independent Q-learning: every Q_i regresses on its own target (shared parameters)
  kVdn,   ///< VDN: Q_tot = Σ_i Q_i (Sunehag et al. 2017)
  kQmix,  ///< QMIX: Q_tot = F(s, Q_1..Q_N), monotonic hypernetwork mixer (Rashid et al. 2018)
};

/// "iql", "vdn", "qmix".
[[nodiscard]] inline const char* mixing_name(ValueMixing m) noexcept {
  return m == ValueMixing::kIql ? "iql" : m == ValueMixing::kVdn ? "vdn" : "qmix";
}

/// Settings of the value-based learners. Defaults: the paper's §5.1 SMAX settings (JaxMARL's
/// `ql_rnn_smax.yaml`); the sizes (agents, obs, state, actions, episode limit) come from the env.
struct ValueBasedConfig {
  ValueMixing mixing = ValueMixing::kQmix;
  Index num_agents = 1;
  Index obs_dim = 1;
  Index state_dim = 1;           ///< the mixer's input (QMIX)
  Index n_actions = 2;
  Index max_episode_steps = 100;  ///< the env's episode limit: episodes are padded to it
  Index hidden = 512;             ///< width of the embedding, the GRU state and so the Q head's input
  bool agent_id = true;           ///< the shared network sees the agent-id one-hot after o_i
  Index mixer_embed = 64;         ///< QMIX embedding E
  Index mixer_hidden = 256;       ///< QMIX hypernetwork hidden width
  double mixer_init_scale = 1e-3; ///< QMIX: orthogonal gain of every hypernetwork kernel
  double gamma = 0.99;
  double lr = 5e-5;
  double adam_eps = 1e-8;
  double max_grad_norm = 10.0;    ///< global norm over the agent network and the mixer
  double reward_scale = 10.0;     ///< targets use reward_scale · r (SMAC's reward scale)
  Index target_update_interval = 10;  ///< hard target copy every this many `finish_update` calls
  bool double_q = false;          ///< targets evaluate the online network's masked argmax
  Index buffer_capacity = 5000;   ///< episodes
  Index batch_size = 32;          ///< episodes per gradient step
  Index epochs = 8;               ///< gradient steps (fresh batches) per update
  /// Episode chunks of a gradient step: each chunk's gradient goes to its own buffer and the C
  /// buffers are summed in chunk order (ChunkedGradient). A fixed number, never derived from the
  /// threads or ranks, so results depend on it only (1: the one-pass step); chunks run in
  /// parallel over `num_threads` and are spread over the ranks of `set_communicator`.
  int gradient_chunks = 1;
  int num_threads = 1;            ///< threads for the chunks (1 = the calling thread)
  double epsilon_start = 1.0;
  double epsilon_end = 0.05;
  std::int64_t epsilon_decay_steps = 1'000'000;  ///< env steps of the linear decay (paper: 10 % of training)
  std::int64_t learning_starts = -1;  ///< env steps before learning; -1 = when ε has decayed (paper §5.1)
  std::uint64_t seed = 0;

  void validate(const char* who = "remarl::ValueBasedConfig") const {
    const auto pos = [&](const char* name, double v, double lo) {
      REMARL_CHECK(std::isfinite(v) && v >= lo, who, ": ", name, " is ", v, ", expected >= ", lo);
    };
    pos("num_agents", static_cast<double>(num_agents), 1);
    pos("obs_dim", static_cast<double>(obs_dim), 1);
    pos("state_dim", static_cast<double>(state_dim), 1);
    pos("n_actions", static_cast<double>(n_actions), 1);
    pos("max_episode_steps", static_cast<double>(max_episode_steps), 1);
    pos("hidden", static_cast<double>(hidden), 1);
    pos("mixer_embed", static_cast<double>(mixer_embed), 1);
    pos("mixer_hidden", static_cast<double>(mixer_hidden), 1);
    pos("target_update_interval", static_cast<double>(target_update_interval), 1);
    pos("buffer_capacity", static_cast<double>(buffer_capacity), 1);
    pos("batch_size", static_cast<double>(batch_size), 1);
    pos("epochs", static_cast<double>(epochs), 1);
    REMARL_CHECK(gradient_chunks >= 1 && gradient_chunks <= batch_size, who, ": gradient_chunks is ", gradient_chunks,
                 ", expected in [1, batch_size = ", batch_size, "] (a chunk holds whole episodes)");
    REMARL_CHECK(num_threads >= 1, who, ": num_threads is ", num_threads, ", expected >= 1");
    pos("epsilon_decay_steps", static_cast<double>(epsilon_decay_steps), 0);
    pos("learning_starts", static_cast<double>(learning_starts), -1);
    REMARL_CHECK(mixer_init_scale > 0 && std::isfinite(mixer_init_scale), who, ": mixer_init_scale is ",
                 mixer_init_scale, ", expected > 0");
    REMARL_CHECK(gamma >= 0 && gamma <= 1, who, ": gamma is ", gamma, ", expected in [0, 1]");
    REMARL_CHECK(lr > 0 && std::isfinite(lr), who, ": lr is ", lr, ", expected > 0");
    REMARL_CHECK(adam_eps > 0, who, ": adam_eps is ", adam_eps, ", expected > 0");
    REMARL_CHECK(max_grad_norm > 0, who, ": max_grad_norm is ", max_grad_norm, ", expected > 0");
    REMARL_CHECK(std::isfinite(reward_scale), who, ": reward_scale is ", reward_scale, ", expected finite");
    REMARL_CHECK(epsilon_start >= 0 && epsilon_start <= 1 && epsilon_end >= 0 && epsilon_end <= 1, who,
                 ": epsilon_start ", epsilon_start, " and epsilon_end ", epsilon_end, " must be in [0, 1]");
  }

  /// Rows of the agent network's input: o_i, then the agent id one-hot when `agent_id`.
  [[nodiscard]] Index input_size() const noexcept { return obs_dim + (agent_id ? num_agents : 0); }
  /// ε after `env_steps` steps: linear from epsilon_start to epsilon_end over epsilon_decay_steps.
  [[nodiscard]] double epsilon(std::int64_t env_steps) const noexcept {
    if (epsilon_decay_steps <= 0 || env_steps >= epsilon_decay_steps) return epsilon_end;
    const double f = static_cast<double>(env_steps) / static_cast<double>(epsilon_decay_steps);
    return epsilon_start + f * (epsilon_end - epsilon_start);
  }
  /// Env steps before the first gradient step (`learning_starts`, or the end of the ε decay).
  [[nodiscard]] std::int64_t learn_after() const noexcept {
    return learning_starts >= 0 ? learning_starts : epsilon_decay_steps;
  }
  /// The episode buffer's sizes for `num_envs` copies.
  [[nodiscard]] EpisodeSpec episode_spec(Index num_envs) const {
    return EpisodeSpec{.capacity = buffer_capacity, .max_steps = max_episode_steps, .num_envs = num_envs,
                       .num_agents = num_agents, .obs_dim = obs_dim, .state_dim = state_dim, .n_actions = n_actions};
  }
};

/// What one gradient step reports.
struct ValueBasedStats {
  double loss = std::numeric_limits<double>::quiet_NaN();       ///< mean squared TD error (filled steps)
  double mean_q = std::numeric_limits<double>::quiet_NaN();     ///< mean trained value (Q_tot, or Q_i for IQL)
  double mean_target = std::numeric_limits<double>::quiet_NaN();
  double grad_norm = std::numeric_limits<double>::quiet_NaN();  ///< global norm before clipping
  double flops = 0.0;  ///< dense-layer FLOPs of this step (nn/flops.hpp's rule: online fwd + bwd, target fwd)
  bool finite = true;
};

}  // namespace remarl::inline REMARL_ABI_NAMESPACE

#endif  // REMARL_ALGORITHMS_VALUE_BASED_CONFIG_HPP
