// remarl/recursion.hpp — the recursion layer: Learner concept, Recursion<K, Learner>, gsppm.
// SPDX-License-Identifier: MIT
#ifndef REMARL_RECURSION_HPP
#define REMARL_RECURSION_HPP

#include "remarl/concepts/learner.hpp"
#include "remarl/recursion/gsppm.hpp"
#include "remarl/recursion/recursion.hpp"

#endif  // REMARL_RECURSION_HPP
