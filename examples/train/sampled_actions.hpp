// remarl-train: SampledActions, the sessions whose policy can sample actions for given observations.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_SAMPLED_ACTIONS_HPP
#define REMARL_EXAMPLES_TRAIN_SAMPLED_ACTIONS_HPP

#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl_train {

/// A session whose policy can also sample actions for given observations (not only act
/// greedily, TrainingSession::act_greedy): remarl.load_policy(run_dir).act(obs, greedy=False) in
/// Python finds it by a dynamic_cast. The PPO family's sessions have it (ppo_session.hpp).
class SampledActions {
 public:
  virtual ~SampledActions() = default;
  /// Discrete actions drawn from the policy (masked by `masks`: n_actions x columns), `rng` advanced.
  virtual void act_sampled(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::Rng& rng,
                           remarl::VectorI& actions) = 0;
};

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_SAMPLED_ACTIONS_HPP
