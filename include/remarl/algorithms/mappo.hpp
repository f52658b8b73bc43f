// remarl/algorithms/mappo.hpp — compatibility include: PpoLearner and PpoConfig now live in ppo_learner.hpp.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_MAPPO_HPP
#define REMARL_ALGORITHMS_MAPPO_HPP

#include "remarl/algorithms/ppo_learner.hpp"

#endif  // REMARL_ALGORITHMS_MAPPO_HPP
