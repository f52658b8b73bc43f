// remarl/algorithms/re.hpp — the paper's names: MAPPO, ReMAPPO<K>, IPPO as Recursion over PpoLearner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_RE_HPP
#define REMARL_ALGORITHMS_RE_HPP

#include "remarl/algorithms/mappo.hpp"
#include "remarl/recursion/recursion.hpp"

namespace remarl {

/// MAPPO (paper eq. 5): the plain PPO update, one level. Bit for bit PpoLearner's own update.
using Mappo = Recursion<1, PpoLearner>;

/// ReMAPPO (paper eq. 8): K levels of recursive reasoning over the PPO learner; K = 2 is the
/// paper's ReMAPPO, K >= 3 higher recursion (§6.3). `Recursion<Dynamic, PpoLearner>` takes K
/// at run time. No special case inside the learner: level k hands it the level-(k−1) actor,
/// which it consumes through ImportanceRatio.
template <int K = 2>
using ReMappo = Recursion<K, PpoLearner>;

/// IPPO: the same PPO learner with a decentralised critic V(o_i) (build it with `ippo_config`),
/// plain (K = 1). `Recursion<K, PpoLearner>` with an IPPO config is "ReIPPO".
using Ippo = Recursion<1, PpoLearner>;

/// `config` with the critic switched to IPPO's per-agent V(o_i).
[[nodiscard]] inline PpoConfig ippo_config(PpoConfig config) {
  config.critic_input = CriticInput::kObservation;
  return config;
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_RE_HPP
