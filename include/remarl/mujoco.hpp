// remarl/mujoco.hpp — umbrella header of the MuJoCo part: model loading and the multi-agent MuJoCo envs.
// SPDX-License-Identifier: MIT
#ifndef REMARL_MUJOCO_HPP
#define REMARL_MUJOCO_HPP

/// @file
/// The MuJoCo part of remarl (needs `<mujoco/mujoco.h>`, Debian's libmujoco-dev 2.2.2 or later).
/// It is not part of the umbrella `remarl/remarl.hpp`; link `remarl::mujoco` (CMake) to use it.
/// The headers it includes never include it back.

#include "remarl/envs/mujoco/mujoco_model.hpp"
#include "remarl/envs/mujoco/models.hpp"
#include "remarl/envs/mujoco/tasks.hpp"
#include "remarl/envs/mujoco/multi_agent_mujoco.hpp"

#endif  // REMARL_MUJOCO_HPP
