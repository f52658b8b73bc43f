// src/recurrent_ppo_learner.cpp — compiled mode (remarl::compiled): RecurrentPpoLearner, compiled once.
// SPDX-License-Identifier: MIT
#ifndef REMARL_COMPILED
#error "src/recurrent_ppo_learner.cpp is part of remarl::compiled, which defines REMARL_COMPILED (CMake option REMARL_COMPILED)"
#endif
#include "remarl/algorithms/ppo_learner.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {
REMARL_PPO_FAMILY_INSTANTIATIONS_(, RecurrentPpoLearner, nn::DenseGruDense, nn::Mlp)
}  // namespace remarl
