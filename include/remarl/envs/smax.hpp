// remarl/envs/smax.hpp — the SMAX-style StarCraft micromanagement family (umbrella header).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_SMAX_HPP
#define REMARL_ENVS_SMAX_HPP

#include "remarl/envs/smax/heuristic_enemy.hpp"
#include "remarl/envs/smax/scenario.hpp"
#include "remarl/envs/smax/smax.hpp"
#include "remarl/envs/smax/unit_types.hpp"
#include "remarl/envs/smax/world.hpp"

#endif  // REMARL_ENVS_SMAX_HPP
