// remarl/remarl.hpp — umbrella header: everything except the MuJoCo part (remarl/mujoco.hpp).
// SPDX-License-Identifier: MIT
#ifndef REMARL_REMARL_HPP
#define REMARL_REMARL_HPP

#include "remarl/core.hpp"
#include "remarl/nn.hpp"
#include "remarl/buffers.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/envs/meetup.hpp"
#include "remarl/envs/meetup_learner.hpp"
#include "remarl/envs/meetup_re.hpp"
#include "remarl/envs/smax.hpp"
#include "remarl/envs/state_with_observations.hpp"
#include "remarl/recursion.hpp"
#include "remarl/objectives.hpp"
#include "remarl/train.hpp"
#include "remarl/algorithms/ppo.hpp"
#include "remarl/algorithms/joint_q_critic.hpp"

#endif  // REMARL_REMARL_HPP
