// Learning test: MAPPO and ReMAPPO reach the optimum of the bundled coordination game.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <chrono>
#include <type_traits>

#include "coordination_game.hpp"
#include "remarl/algorithms/ppo.hpp"
#include "remarl/nn/sequential.hpp"
#include "remarl/train.hpp"

using remarl_test::CoordinationGame;

namespace {

// 2 agents, 4 contexts, 5 actions: the team scores only when both pick the context's target
// (chance level 1/25 per step at a uniform policy), 8-step episodes cut by the time limit (GAE
// bootstraps them). Optimum: return 8, win rate 1.
const CoordinationGame::Config kGame{.num_envs = 16, .num_agents = 2, .contexts = 4, .n_actions = 5, .horizon = 8,
                                      .terminate_on_miscoordination = false};
constexpr int kIterations = 150;

remarl::PpoConfig config() {
  CoordinationGame g(kGame);
  return remarl::PpoConfig{.num_agents = 2,
                           .obs_dim = g.obs_dim(),
                           .state_dim = g.state_dim(),
                           .n_actions = 5,
                           .num_envs = 16,
                           .num_steps = 32,
                           .hidden = {64, 64},
                           .lr = 2e-3,
                           .critic_lr = 2e-3,
                           .total_iterations = kIterations,
                           .ent_coef = 0.02,
                           .gamma = 0.9,
                           .seed = 2024};
}

template <class Algo, class... Nets>
void learn(const char* name, const Nets&... nets) {
  const auto t0 = std::chrono::steady_clock::now();
  Algo algo(config(), nets...);
  CoordinationGame game(kGame), eval_game(kGame);
  const auto before = remarl::evaluate_greedy(eval_game, algo.learner(), 64, 99);
  remarl::OnPolicyRunner runner(game, 32, 7);
  remarl::RolloutBuffer buf(algo.learner().rollout_spec());
  for (int it = 0; it < kIterations; ++it) {
    runner.collect(algo.learner(), buf);
    algo.learner().set_batch(buf);
    const auto& report = algo.update();
    REQUIRE(report.stats.back().finite);
  }
  const auto after = remarl::evaluate_greedy(eval_game, algo.learner(), 64, 99);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(name << ": greedy return " << before.mean_return << " -> " << after.mean_return << ", win rate "
            << before.win_rate << " -> " << after.win_rate << " in " << seconds << " s");
  CHECK(before.win_rate < 0.2);  // not solved at initialisation
  CHECK(after.mean_return >= 7.6);  // optimum 8
  CHECK(after.win_rate >= 0.9);
  WARN(name << ": greedy return " << before.mean_return << " -> " << after.mean_return << ", win rate "
            << after.win_rate << ", " << seconds << " s");
}

}  // namespace

TEST_CASE("MAPPO learns the coordination game", "[learning][algo]") { learn<remarl::Mappo>("MAPPO"); }

TEST_CASE("ReMAPPO learns the coordination game", "[learning][algo][recursion]") {
  learn<remarl::ReMappo<2>>("ReMAPPO");
}

// A new architecture composed from layers with no hand-written backward (nn/sequential.hpp): ReLU
// then tanh hidden layers in the actor, tanh then ReLU in the critic (neither is an nn::Mlp),
// trained by MAPPO with MAPPO's settings and the thresholds of MAPPO's test above; the baseline
// is the same policy's greedy return at initialisation, measured in the run (learn's `before`).
TEST_CASE("MAPPO learns the coordination game with networks composed from layers", "[learning][algo][nn]") {
  namespace layers = remarl::nn::layers;
  const remarl::PpoConfig c = config();
  const auto actor = remarl::nn::sequential(c.obs_dim + c.num_agents, layers::Dense{64}, layers::Relu{},
                                            layers::Dense{64}, layers::Tanh{}, layers::Dense{c.n_actions});
  const auto critic = remarl::nn::sequential(c.state_dim, layers::Dense{64}, layers::Tanh{}, layers::Dense{64},
                                             layers::Relu{}, layers::Dense{1});
  learn<remarl::BasicMappo<std::decay_t<decltype(actor)>, std::decay_t<decltype(critic)>>>("MAPPO (Sequential)", actor,
                                                                                          critic);
}
