// remarl/train.hpp — umbrella header of the training layer: runner, evaluation, checkpoints, metrics, experiments.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_HPP
#define REMARL_TRAIN_HPP

#include "remarl/buffers/rollout.hpp"
#include "remarl/train/checkpoint.hpp"
#include "remarl/train/episode_runner.hpp"
#include "remarl/train/evaluate.hpp"
#include "remarl/train/experiment.hpp"
#include "remarl/train/metrics.hpp"
#include "remarl/train/off_policy_runner.hpp"
#include "remarl/train/on_policy_runner.hpp"
#include "remarl/train/rollout_policy.hpp"
#include "remarl/train/sharded_env.hpp"

#endif  // REMARL_TRAIN_HPP
