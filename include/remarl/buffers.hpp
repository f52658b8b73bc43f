// remarl/buffers.hpp — the buffers layer: on-policy rollouts and the off-policy replay ring.
// SPDX-License-Identifier: MIT
#ifndef REMARL_BUFFERS_HPP
#define REMARL_BUFFERS_HPP

#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/buffers/rollout.hpp"

#endif  // REMARL_BUFFERS_HPP
