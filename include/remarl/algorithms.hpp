// remarl/algorithms.hpp — umbrella header of the algorithms layer: the learner toolkit, the PPO family and the off-policy family.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_HPP
#define REMARL_ALGORITHMS_HPP

#include "remarl/algorithms/agent_input.hpp"
#include "remarl/algorithms/epsilon_greedy.hpp"
#include "remarl/algorithms/recurrent_q_network.hpp"
#include "remarl/algorithms/value_based.hpp"
#include "remarl/algorithms/chunked_gradient.hpp"
#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/happo.hpp"
#include "remarl/algorithms/joint_q_critic.hpp"
#include "remarl/algorithms/minibatch_layout.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/algorithms/multi_agent_actor.hpp"
#include "remarl/algorithms/off_policy_learner.hpp"
#include "remarl/algorithms/pola.hpp"
#include "remarl/algorithms/recurrent_actor.hpp"
#include "remarl/algorithms/recurrent_off_policy_learner.hpp"
#include "remarl/algorithms/per_agent_adam.hpp"
#include "remarl/algorithms/value_critic.hpp"
#include "remarl/algorithms/ppo_learner.hpp"
#include "remarl/algorithms/re.hpp"

#endif  // REMARL_ALGORITHMS_HPP
