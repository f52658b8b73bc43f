// remarl/algorithms/ppo.hpp — the on-policy algorithms: PpoLearner, Mappo, ReMappo<K>, Ippo.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_HPP
#define REMARL_ALGORITHMS_PPO_HPP

#include "remarl/algorithms/ppo_learner.hpp"
#include "remarl/algorithms/re.hpp"

#endif  // REMARL_ALGORITHMS_PPO_HPP
