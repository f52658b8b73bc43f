// remarl/envs.hpp — umbrella header of the bundled environments except MuJoCo (remarl/mujoco.hpp).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_HPP
#define REMARL_ENVS_HPP

#include "remarl/envs/meetup.hpp"
#include "remarl/envs/meetup_learner.hpp"
#include "remarl/envs/meetup_re.hpp"
#include "remarl/envs/single_env_adapter.hpp"
#include "remarl/envs/smax.hpp"
#include "remarl/envs/state_with_observations.hpp"

#endif  // REMARL_ENVS_HPP
