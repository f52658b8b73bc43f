// remarl/on_policy.hpp — lighter umbrella for on-policy training: the PPO family, its rollout, runner and evaluation.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ON_POLICY_HPP
#define REMARL_ON_POLICY_HPP

// What a program that trains MAPPO, IPPO or ReMAPPO needs besides its environment (the
// quickstart includes this and remarl/envs/smax.hpp). It leaves out the off-policy and
// value-based families, HAPPO, POLA, checkpoints and experiments, which took about 4 s of
// remarl/remarl.hpp's parsing in the quickstart (docs/architecture.md#compiled-mode).
#include "remarl/algorithms/ppo_learner.hpp"
#include "remarl/algorithms/re.hpp"
#include "remarl/buffers/rollout.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/train/evaluate.hpp"
#include "remarl/train/on_policy_runner.hpp"

#endif  // REMARL_ON_POLICY_HPP
