// tests/coordination_ppo.hpp — the coordination game and PPO settings the PPO unit tests train with.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_COORDINATION_PPO_HPP
#define REMARL_TESTS_COORDINATION_PPO_HPP

#include <cstdint>

#include "coordination_game.hpp"
#include "remarl/algorithms/ppo_learner.hpp"

namespace remarl_test {

/// 4 copies of a 2-agent game with 3 contexts, 4 actions and horizon 3 (`dead`: an agent that is
/// never active, or -1).
inline CoordinationGame::Config small_game_config(remarl::Index dead = -1) {
  return {.num_envs = 4, .num_agents = 2, .contexts = 3, .n_actions = 4, .horizon = 3, .dead_agent = dead};
}

/// A PPO learner for that game: 8 steps per copy, 16 x 16 hidden units, entropy bonus 0.01.
inline remarl::PpoConfig small_ppo_config(std::uint64_t seed, int chunks = 1, int threads = 1) {
  CoordinationGame g(small_game_config());
  return remarl::PpoConfig{.num_agents = 2,
                           .obs_dim = g.obs_dim(),
                           .state_dim = g.state_dim(),
                           .n_actions = 4,
                           .num_envs = 4,
                           .num_steps = 8,
                           .hidden = {16, 16},
                           .lr = 1e-2,
                           .critic_lr = 5e-3,
                           .total_iterations = 10,
                           .ent_coef = 0.01,
                           .gradient_chunks = chunks,
                           .num_threads = threads,
                           .seed = seed};
}

}  // namespace remarl_test

#endif  // REMARL_TESTS_COORDINATION_PPO_HPP
