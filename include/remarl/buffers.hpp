// remarl/buffers.hpp — umbrella header of the buffers layer (rollout storage).
// SPDX-License-Identifier: MIT
#ifndef REMARL_BUFFERS_HPP
#define REMARL_BUFFERS_HPP

#include "remarl/buffers/rollout.hpp"

#endif  // REMARL_BUFFERS_HPP
