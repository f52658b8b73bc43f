// src/ppo_learner.cpp — compiled mode (remarl::compiled): PpoLearner, compiled once for its users.
// SPDX-License-Identifier: MIT
#ifndef REMARL_COMPILED
#error "src/ppo_learner.cpp is part of remarl::compiled, which defines REMARL_COMPILED (CMake option REMARL_COMPILED)"
#endif
// The header's extern template declarations come first, so this definition is checked against them.
#include "remarl/algorithms/ppo_learner.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {
REMARL_PPO_FAMILY_INSTANTIATIONS_(, PpoLearner, nn::Mlp, nn::Mlp)
}  // namespace remarl
