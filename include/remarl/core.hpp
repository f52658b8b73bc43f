// remarl/core.hpp — the core layer: types, errors, RNG, parallel-for.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_HPP
#define REMARL_CORE_HPP

#include "remarl/core/communicator.hpp"
#include "remarl/core/configure.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/norm.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/version.hpp"

#endif  // REMARL_CORE_HPP
