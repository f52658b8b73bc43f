// remarl/objectives.hpp — the objectives layer: GAE, PPO losses, ImportanceRatio, DeterministicJointCritic, mixers.
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_HPP
#define REMARL_OBJECTIVES_HPP

#include "remarl/objectives/deterministic_joint_critic.hpp"
#include "remarl/objectives/gae.hpp"
#include "remarl/objectives/importance_ratio.hpp"
#include "remarl/objectives/pola_gradient.hpp"
#include "remarl/objectives/mixer.hpp"
#include "remarl/objectives/network_q_critic.hpp"
#include "remarl/objectives/ppo_loss.hpp"
#include "remarl/objectives/qmix_mixer.hpp"
#include "remarl/objectives/vdn_state_mixer.hpp"

#endif  // REMARL_OBJECTIVES_HPP
