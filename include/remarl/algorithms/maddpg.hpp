// remarl/algorithms/maddpg.hpp — the paper's names: MADDPG, ReMADDPG<K> as Recursion over OffPolicyLearner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_MADDPG_HPP
#define REMARL_ALGORITHMS_MADDPG_HPP

#include "remarl/core/abi.hpp"
#include "remarl/algorithms/facmac.hpp"  // OffPolicyFamilyFlags
#include "remarl/algorithms/joint_q_critic.hpp"
#include "remarl/algorithms/off_policy_learner.hpp"
#include "remarl/core/types.hpp"
#include "remarl/recursion/recursion.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// `config` with MADDPG's actor step (OffPolicyStyle::kMaddpg).
[[nodiscard]] inline OffPolicyConfig maddpg_config(OffPolicyConfig config) {
  config.style = OffPolicyStyle::kMaddpg;
  return config;
}

/// MADDPG's critic as FACMAC's cooperative baseline builds it: one Q(s, a_1..a_N), an MLP
/// [s; a_1; …; a_N] → critic_hidden → 1.
[[nodiscard]] inline CentralQCritic<Scalar> make_maddpg_critic(const OffPolicyConfig& config) {
  return CentralQCritic<Scalar>(
      nn::Mlp(nn::layer_sizes(config.state_dim + config.num_agents * config.action_width(), config.critic_hidden, 1)),
      config.num_agents, config.state_dim, config.action_width());
}

/// Original MADDPG's critics (Lowe et al. 2017): one Q_i(s, a_1..a_N) per agent, same layers.
[[nodiscard]] inline PerAgentQCritic<Scalar> make_maddpg_per_agent_critic(const OffPolicyConfig& config) {
  return PerAgentQCritic<Scalar>(
      nn::Mlp(nn::layer_sizes(config.state_dim + config.num_agents * config.action_width(), config.critic_hidden, 1)),
      config.num_agents, config.state_dim, config.action_width());
}

/// The MADDPG learner on actor network ActorNet and critic network CriticNet (nn::Mlp by
/// default, or a user's Network): `Recursion<K, BasicMaddpgLearner<MyActor, MyCritic>>(
/// maddpg_config(c), actor, CentralQCritic<Scalar, MyCritic>(critic, N, state_dim, action_dim))`.
template <class ActorNet = nn::Mlp, class CriticNet = nn::Mlp>
using BasicMaddpgLearner = OffPolicyLearner<CentralQCritic<Scalar, CriticNet>, ActorNet>;
using MaddpgLearner = BasicMaddpgLearner<>;
/// MADDPG with per-agent critics: `Recursion<K, PerAgentMaddpgLearner>(maddpg_config(c),
/// make_maddpg_per_agent_critic(c))` is ReMADDPG over the original algorithm.
using PerAgentMaddpgLearner = OffPolicyLearner<PerAgentQCritic<Scalar>>;

/// MADDPG (paper eq. 9 with FACMAC's cooperative centralised critic): agent i's gradient at
/// Q(s, μ_i(o_i), a_-i from the buffer).
class Maddpg : public Recursion<1, MaddpgLearner>, public OffPolicyFamilyFlags<1, false> {
 public:
  explicit Maddpg(const OffPolicyConfig& config)
      : Recursion<1, MaddpgLearner>(maddpg_config(config), make_maddpg_critic(config)) {}
};

/// ReMADDPG (paper eq. 11): level k >= 2 gives agent i Q(s, μ_i(o_i), a_-i^(k−1)) with the
/// others' level-(k−1) actions instead of the buffer's. `ReMaddpg<1>` is MADDPG bit for bit.
template <int K = 2>
class ReMaddpg : public Recursion<K, MaddpgLearner>, public OffPolicyFamilyFlags<K, false> {
  using Base = Recursion<K, MaddpgLearner>;

 public:
  explicit ReMaddpg(const OffPolicyConfig& config)
    requires(K != Dynamic)
      : Base(maddpg_config(config), make_maddpg_critic(config)) {}
  ReMaddpg(int levels, const OffPolicyConfig& config)
    requires(K == Dynamic)
      : Base(levels, maddpg_config(config), make_maddpg_critic(config)) {}
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_MADDPG_HPP
