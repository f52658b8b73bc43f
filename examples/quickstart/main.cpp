// quickstart: train ReMAPPO (K = 2 levels of recursive reasoning) on SMAX 3m with the library API
// alone, then score the greedy policy. `quickstart [--iterations N]` (default 150, about 1.2e6 steps).
// SPDX-License-Identifier: MIT
#include <charconv>
#include <cstdio>
#include <string>

// The lighter umbrella for on-policy training and the one environment used (remarl/remarl.hpp,
// everything, takes about 4 s more to parse: docs/architecture.md#compiled-mode).
#include "remarl/envs/smax.hpp"
#include "remarl/on_policy.hpp"

int main(int argc, char** argv) {
  long iterations = 150;
  for (int i = 1; i < argc; i += 2) {
    const std::string flag = argv[i], value = i + 1 < argc ? argv[i + 1] : "";
    const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), iterations);
    if (flag != "--iterations" || ec != std::errc() || end != value.data() + value.size() || iterations < 1) {
      std::fprintf(stderr, "quickstart: expected `--iterations N` with N >= 1, got '%s %s'\n", flag.c_str(),
                   value.c_str());
      return 2;
    }
  }
  try {
    // 1. The environment: 64 batched copies of SMAX's 3m map (3 marines vs 3, heuristic enemy).
    remarl::envs::Smax env("3m", 64);

    // 2. The learner: MAPPO's settings (shared actor on [o_i ; one-hot i], centralised V(s)).
    remarl::PpoConfig config{.num_agents = env.num_agents(),
                             .obs_dim = env.obs_dim(),
                             .state_dim = env.state_dim(),
                             .n_actions = env.n_actions(),
                             .num_envs = env.num_envs(),
                             .num_steps = 128,
                             .hidden = {128, 128},
                             .total_iterations = iterations,  // the learning rates anneal to 0 over the run
                             .num_minibatches = 32,
                             .seed = 0};
    // ReMappo<2>: every update runs PPO twice from the same start, the second time against the
    // other agents' level-1 policies (paper eq. 8). ReMappo<1> would be MAPPO, bit for bit.
    remarl::ReMappo<2> algo(config);
    auto& ppo = algo.learner();

    // 3. The loop: collect a rollout with the current policy, hand it over, update.
    remarl::RolloutBuffer buffer(ppo.rollout_spec());
    remarl::OnPolicyRunner runner(env, config.num_steps, /*seed=*/0);
    for (long it = 1; it <= iterations; ++it) {
      const remarl::EpisodeStats episodes = runner.collect(ppo, buffer);
      ppo.set_batch(buffer);
      const auto& report = algo.update();  // report.stats[k-1]: level k's PPO statistics
      if (it % 10 == 0 || it == iterations)
        std::printf("iteration %4ld  train return %6.3f  level-2 step %.4f\n", it, episodes.mean_return,
                    report.step_sizes.back());
    }

    // 4. Greedy decentralised evaluation on separate copies, one episode per copy.
    remarl::envs::Smax eval_env("3m", 32);
    const remarl::EvalReport eval = remarl::evaluate_episodes(eval_env, ppo, 64, /*seed=*/1);
    std::printf("greedy win rate %.3f +- %.3f over %lld episodes\n", eval.win_rate, eval.win_rate_sem,
                static_cast<long long>(eval.episodes));
    return 0;
  } catch (const remarl::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
