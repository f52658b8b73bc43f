// remarl/concepts.hpp — umbrella header of the concepts the templates require.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CONCEPTS_HPP
#define REMARL_CONCEPTS_HPP

#include "remarl/concepts/joint_action_critic.hpp"
#include "remarl/concepts/learner.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/concepts/sequence_network.hpp"

#endif  // REMARL_CONCEPTS_HPP
