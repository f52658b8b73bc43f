// remarl/algorithms/re.hpp — the paper's names: MAPPO, ReMAPPO<K>, IPPO as Recursion over PpoLearner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_RE_HPP
#define REMARL_ALGORITHMS_RE_HPP

#include "remarl/algorithms/ppo_learner.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"
#include "remarl/recursion/recursion.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// `config` with the critic switched to IPPO's per-agent V(o_i).
[[nodiscard]] inline PpoConfig ippo_config(PpoConfig config) {
  config.critic_input = CriticInput::kObservation;
  return config;
}

/// Capability flags of the PPO family (BenchMARL-style), for runners that dispatch on them:
/// `if constexpr (Algo::kRecursive) ...`. Each algorithm below is its own type (Mappo, Ippo and
/// ReMappo<1> are distinct even though all three run one level of PpoLearner).
template <int K, bool CentralizedCritic>
struct PpoFamilyFlags {
  static constexpr bool kOnPolicy = true;            ///< trains on fresh rollouts
  static constexpr bool kDiscreteActions = true;     ///< masked categorical actions
  static constexpr bool kContinuousActions = true;   ///< diagonal Gaussian actions
  static constexpr bool kCentralizedCritic = CentralizedCritic;  ///< V(s) (MAPPO) or V(o_i) (IPPO)
  /// True for the paper's Re- variants (ReMappo<K>, any K, including Dynamic).
  static constexpr bool kRecursive = K != 1;
  /// Levels per update at compile time (remarl::Dynamic: chosen at run time).
  static constexpr int kLevels = K;
};

/// MAPPO (paper eq. 5): the plain PPO update, one level. Bit for bit PpoLearner's own update.
/// (For compatibility it accepts any PpoConfig, including an IPPO critic; build Ippo for IPPO,
/// so that the type's flags say what it is.)
/// `BasicMappo<ActorNet, CriticNet>` runs it on user networks (concepts/network.hpp), built as
/// `BasicMappo<MyNet>(config, actor_net, critic_net)`; `Mappo` is the MLP default.
template <class ActorNet = nn::Mlp, class CriticNet = ActorNet>
class BasicMappo : public Recursion<1, BasicPpoLearner<ActorNet, CriticNet>>, public PpoFamilyFlags<1, true> {
 public:
  using Recursion<1, BasicPpoLearner<ActorNet, CriticNet>>::Recursion;
};
using Mappo = BasicMappo<>;

/// ReMAPPO (paper eq. 8): K levels of recursive reasoning over the PPO learner; K = 2 is the
/// paper's ReMAPPO, K >= 3 higher recursion (§6.3), `ReMappo<Dynamic>(k, cfg)` takes K at run
/// time. No special case inside the learner: level k hands it the level-(k−1) actor, which it
/// consumes through ImportanceRatio. `ReMappo<1>` runs MAPPO's update bit for bit but is its own
/// type (flagged kRecursive = false by K, a distinct type for dispatch and logging).
/// `ReMappo<K, MyNet>(config, actor_net, critic_net)` runs it on user networks.
template <int K = 2, class ActorNet = nn::Mlp, class CriticNet = ActorNet>
class ReMappo : public Recursion<K, BasicPpoLearner<ActorNet, CriticNet>>, public PpoFamilyFlags<K, true> {
 public:
  using Recursion<K, BasicPpoLearner<ActorNet, CriticNet>>::Recursion;
};

/// IPPO: the PPO learner with a decentralised critic V(o_i) (the constructor applies
/// `ippo_config`), plain (K = 1). `Recursion<K, PpoLearner>` with an IPPO config is "ReIPPO".
class Ippo : public Recursion<1, PpoLearner>, public PpoFamilyFlags<1, false> {
 public:
  explicit Ippo(const PpoConfig& config) : Recursion<1, PpoLearner>(ippo_config(config)) {}
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_RE_HPP
