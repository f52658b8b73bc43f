// remarl/train/runner_config.hpp — the config fields the sampling runners read from a learner, as concepts.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_RUNNER_CONFIG_HPP
#define REMARL_TRAIN_RUNNER_CONFIG_HPP

#include <concepts>
#include <cstdint>
#include <type_traits>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The problem sizes and batch size a sampling runner checks its environment and sizes its
/// batch against (OffPolicyConfig, ValueBasedConfig).
template <class C>
concept SampledRunnerConfig = requires(const C& c) {
  { c.num_agents } -> std::convertible_to<Index>;
  { c.obs_dim } -> std::convertible_to<Index>;
  { c.state_dim } -> std::convertible_to<Index>;
  { c.batch_size } -> std::convertible_to<Index>;
};

/// What OffPolicyRunner reads (train/off_policy_runner.hpp): uniform actions for the first
/// `start_steps` env steps, training once the buffer holds more than `learning_starts`
/// transitions, and discrete exploration's ε by env steps (OffPolicyConfig).
template <class C>
concept OffPolicyRunnerConfig = SampledRunnerConfig<C> && requires(const C& c, std::int64_t env_steps) {
  { c.start_steps } -> std::convertible_to<std::int64_t>;
  { c.learning_starts } -> std::convertible_to<std::int64_t>;
  { c.epsilon(env_steps) } -> std::convertible_to<double>;
};

/// What EpisodeRunner reads (train/episode_runner.hpp): the action count, ε by env steps, the
/// env steps before learning and the gradient steps per update (ValueBasedConfig).
template <class C>
concept EpisodeRunnerConfig = SampledRunnerConfig<C> && requires(const C& c, std::int64_t env_steps) {
  { c.n_actions } -> std::convertible_to<Index>;
  { c.epsilon(env_steps) } -> std::convertible_to<double>;
  { c.learn_after() } -> std::convertible_to<std::int64_t>;
  { c.epochs } -> std::convertible_to<Index>;
};

/// The config type of a learner (`learner.config()`, without reference and const).
template <class L>
using LearnerConfigOf = std::remove_cvref_t<decltype(std::declval<const L&>().config())>;

}  // namespace remarl

#endif  // REMARL_TRAIN_RUNNER_CONFIG_HPP
