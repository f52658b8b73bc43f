// Learning test: IQL, VDN and QMIX (recurrent agents, episode replay) solve the bundled coordination game.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <chrono>

#include "coordination_game.hpp"
#include "remarl/algorithms/value_based.hpp"
#include "remarl/train/episode_runner.hpp"
#include "remarl/train/evaluate.hpp"

using remarl_test::CoordinationGame;

namespace {

// 2 agents, 4 contexts, 5 actions: the team scores only when both pick the context's target
// (chance 1/25 per step under uniform play), 8-step episodes cut by the time limit (truncated:
// the targets bootstrap). Optimum: return 8, win rate 1.
const CoordinationGame::Config kVbGame{.num_envs = 16, .num_agents = 2, .contexts = 4, .n_actions = 5, .horizon = 8,
                                       .terminate_on_miscoordination = false};
constexpr int kVbUpdates = 120;  // 8 steps x 16 copies each: 15,360 env steps

remarl::ValueBasedConfig vb_config(remarl::ValueMixing m) {
  CoordinationGame g(kVbGame);
  return remarl::ValueBasedConfig{.mixing = m,
                                  .num_agents = 2,
                                  .obs_dim = g.obs_dim(),
                                  .state_dim = g.state_dim(),
                                  .n_actions = 5,
                                  .max_episode_steps = 8,
                                  .hidden = 32,
                                  .mixer_embed = 8,
                                  .mixer_hidden = 16,
                                  .gamma = 0.9,
                                  .lr = 3e-3,
                                  .reward_scale = 1.0,
                                  .target_update_interval = 2,
                                  .buffer_capacity = 400,
                                  .batch_size = 16,
                                  .epochs = 4,
                                  .epsilon_decay_steps = 4000,
                                  .learning_starts = 512,
                                  .seed = 2024};
}

void vb_learn(remarl::ValueMixing m) {
  const auto t0 = std::chrono::steady_clock::now();
  remarl::ValueBasedLearner learner(vb_config(m));
  CoordinationGame game(kVbGame), eval_game(kVbGame);
  const auto before = remarl::evaluate_episodes(eval_game, learner, 64, 99);
  remarl::EpisodeRunner runner(game, learner, 7);
  std::int64_t grad_steps = 0;
  for (int u = 0; u < kVbUpdates; ++u) {
    const auto st = runner.run(learner, remarl::BatchedSteps{8});
    REQUIRE(st.finite);
    grad_steps += st.gradient_steps;
  }
  const auto after = remarl::evaluate_episodes(eval_game, learner, 64, 99);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const char* name = remarl::mixing_name(m);
  INFO(name << ": greedy return " << before.mean_return << " -> " << after.mean_return << ", win rate "
            << before.win_rate << " -> " << after.win_rate << " in " << seconds << " s");
  CHECK(grad_steps > 0);
  CHECK(before.win_rate < 0.2);
  CHECK(after.mean_return >= 7.6);  // optimum 8
  CHECK(after.win_rate >= 0.9);
  WARN(name << ": greedy return " << before.mean_return << " -> " << after.mean_return << ", win rate "
            << after.win_rate << ", " << grad_steps << " gradient steps, " << seconds << " s");
}

}  // namespace

TEST_CASE("IQL learns the coordination game", "[learning][algo]") { vb_learn(remarl::ValueMixing::kIql); }
TEST_CASE("VDN learns the coordination game", "[learning][algo]") { vb_learn(remarl::ValueMixing::kVdn); }
TEST_CASE("QMIX learns the coordination game", "[learning][algo]") { vb_learn(remarl::ValueMixing::kQmix); }
