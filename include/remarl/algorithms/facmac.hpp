// remarl/algorithms/facmac.hpp — the paper's names: FACMAC, ReFACMAC<K> as Recursion over OffPolicyLearner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_FACMAC_HPP
#define REMARL_ALGORITHMS_FACMAC_HPP

#include <concepts>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/algorithms/joint_q_critic.hpp"
#include "remarl/algorithms/off_policy_learner.hpp"
#include "remarl/core/types.hpp"
#include "remarl/objectives/mixer.hpp"
#include "remarl/objectives/qmix_mixer.hpp"
#include "remarl/objectives/vdn_state_mixer.hpp"
#include "remarl/recursion/recursion.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Capability flags of the off-policy family (as PpoFamilyFlags), for runners that dispatch.
template <int K, bool Factored>
struct OffPolicyFamilyFlags {
  static constexpr bool kOnPolicy = false;          ///< trains from a replay buffer
  static constexpr bool kDiscreteActions = true;    ///< straight-through Gumbel-softmax, masked
  static constexpr bool kContinuousActions = true;  ///< deterministic tanh actors
  static constexpr bool kCentralizedCritic = true;  ///< Q(s, a) or mixed Q_i(o_i, a_i)
  static constexpr bool kFactoredCritic = Factored; ///< FACMAC's mixed utilities
  static constexpr bool kRecursive = K != 1;
  static constexpr int kLevels = K;
};

/// `config` with FACMAC's actor step (OffPolicyStyle::kFacmac).
[[nodiscard]] inline OffPolicyConfig facmac_config(OffPolicyConfig config) {
  config.style = OffPolicyStyle::kFacmac;
  return config;
}

/// FACMAC's critic for `config`: one utility MLP [o_i; a_i] → critic_hidden → 1 shared by all
/// agents, mixed by `mixer`.
template <Mixer M>
[[nodiscard]] FactoredQCritic<M> make_facmac_critic(const OffPolicyConfig& config, M mixer) {
  return FactoredQCritic<M>(nn::Mlp(nn::layer_sizes(config.obs_dim + config.action_width(), config.critic_hidden, 1)),
                            std::move(mixer), config.num_agents, config.obs_dim, config.state_dim,
                            config.action_width());
}

/// FACMAC's default critic: QMIX mixer (embed 64, hypernet hidden 64; `monotonic = false` is
/// FACMAC's qmix-nonmonotonic).
[[nodiscard]] inline FactoredQCritic<QmixMixer<Scalar>> make_facmac_critic(const OffPolicyConfig& config,
                                                                         Index embed = 64, Index hypernet_hidden = 64,
                                                                         bool monotonic = true) {
  return make_facmac_critic(config, QmixMixer<Scalar>(config.num_agents, config.state_dim, embed, hypernet_hidden,
                                                      monotonic));
}

/// The FACMAC learner over mixer M (QmixMixer, VdnMixer, VdnStateMixer, or a user's Mixer), on
/// actor network ActorNet and utility network UtilityNet (nn::Mlp by default, or a user's
/// Network, concepts/network.hpp).
template <Mixer M = QmixMixer<Scalar>, class ActorNet = nn::Mlp, class UtilityNet = nn::BasicMlp<typename M::Scalar>>
using FacmacLearner = OffPolicyLearner<FactoredQCritic<M, UtilityNet>, ActorNet>;

/// FACMAC (paper eq. 10): one level of the FACMAC learner, every agent's current action in
/// Q_tot at once. Built from a config (QMIX mixer) or a config and a critic, or (user networks)
/// a config, an actor network and a critic: `BasicFacmac<M, MyActor, MyUtility>(config, actor,
/// FactoredQCritic<M, MyUtility>(utility, mixer, ...))`.
template <Mixer M = QmixMixer<Scalar>, class ActorNet = nn::Mlp, class UtilityNet = nn::BasicMlp<typename M::Scalar>>
class BasicFacmac : public Recursion<1, FacmacLearner<M, ActorNet, UtilityNet>>, public OffPolicyFamilyFlags<1, true> {
  using Base = Recursion<1, FacmacLearner<M, ActorNet, UtilityNet>>;

 public:
  BasicFacmac(const OffPolicyConfig& config, FactoredQCritic<M, UtilityNet> critic)
    requires std::same_as<ActorNet, nn::Mlp>
      : Base(facmac_config(config), std::move(critic)) {}
  BasicFacmac(const OffPolicyConfig& config, ActorNet actor, FactoredQCritic<M, UtilityNet> critic)
      : Base(facmac_config(config), std::move(actor), std::move(critic)) {}
  explicit BasicFacmac(const OffPolicyConfig& config)
    requires(std::same_as<M, QmixMixer<Scalar>> && std::same_as<ActorNet, nn::Mlp> &&
             std::same_as<UtilityNet, nn::Mlp>)
      : BasicFacmac(config, make_facmac_critic(config)) {}
};
using Facmac = BasicFacmac<>;

/// ReFACMAC (paper eq. 12): K levels over the FACMAC learner. Level 1 is FACMAC's step; level
/// k >= 2 gives agent i Q_tot(s, μ_i(o_i), a_-i^(k−1)) with the others' level-(k−1) actions.
/// `ReFacmac<1>` runs FACMAC's iteration bit for bit but is its own type. `ReFacmac<Dynamic>`
/// takes K first: `ReFacmac<Dynamic>(k, config)`. User networks as BasicFacmac's:
/// `ReFacmac<2, M, MyActor, MyUtility>(config, actor, critic)`.
template <int K = 2, Mixer M = QmixMixer<Scalar>, class ActorNet = nn::Mlp,
          class UtilityNet = nn::BasicMlp<typename M::Scalar>>
class ReFacmac : public Recursion<K, FacmacLearner<M, ActorNet, UtilityNet>>, public OffPolicyFamilyFlags<K, true> {
  using Base = Recursion<K, FacmacLearner<M, ActorNet, UtilityNet>>;
  static constexpr bool kDefaultNets = std::same_as<ActorNet, nn::Mlp> && std::same_as<UtilityNet, nn::Mlp>;

 public:
  ReFacmac(const OffPolicyConfig& config, FactoredQCritic<M, UtilityNet> critic)
    requires(K != Dynamic && std::same_as<ActorNet, nn::Mlp>)
      : Base(facmac_config(config), std::move(critic)) {}
  ReFacmac(const OffPolicyConfig& config, ActorNet actor, FactoredQCritic<M, UtilityNet> critic)
    requires(K != Dynamic)
      : Base(facmac_config(config), std::move(actor), std::move(critic)) {}
  explicit ReFacmac(const OffPolicyConfig& config)
    requires(K != Dynamic && std::same_as<M, QmixMixer<Scalar>> && kDefaultNets)
      : Base(facmac_config(config), make_facmac_critic(config)) {}
  ReFacmac(int levels, const OffPolicyConfig& config, FactoredQCritic<M, UtilityNet> critic)
    requires(K == Dynamic && std::same_as<ActorNet, nn::Mlp>)
      : Base(levels, facmac_config(config), std::move(critic)) {}
  ReFacmac(int levels, const OffPolicyConfig& config, ActorNet actor, FactoredQCritic<M, UtilityNet> critic)
    requires(K == Dynamic)
      : Base(levels, facmac_config(config), std::move(actor), std::move(critic)) {}
  ReFacmac(int levels, const OffPolicyConfig& config)
    requires(K == Dynamic && std::same_as<M, QmixMixer<Scalar>> && kDefaultNets)
      : Base(levels, facmac_config(config), make_facmac_critic(config)) {}
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_FACMAC_HPP
