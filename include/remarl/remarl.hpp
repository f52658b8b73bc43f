// remarl/remarl.hpp — umbrella header: every layer except the MuJoCo part (remarl/mujoco.hpp).
// SPDX-License-Identifier: MIT
#ifndef REMARL_REMARL_HPP
#define REMARL_REMARL_HPP

#include "remarl/core.hpp"
#include "remarl/concepts.hpp"
#include "remarl/nn.hpp"
#include "remarl/objectives.hpp"
#include "remarl/buffers.hpp"
#include "remarl/recursion.hpp"
#include "remarl/envs.hpp"
#include "remarl/algorithms.hpp"
#include "remarl/train.hpp"

#endif  // REMARL_REMARL_HPP
