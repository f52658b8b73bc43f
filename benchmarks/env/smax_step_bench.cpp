// remarl-bench-env, SMAX part: env steps per second of the batched SMAX environment with random
// masked ally actions and the heuristic enemy, num_envs = 64, 1 and 2 threads.
// SPDX-License-Identifier: MIT
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdint>
#include <string>

#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/envs/smax.hpp"

namespace {

constexpr remarl::Index kNumEnvs = 64;

/// One uniformly random available action per agent column, from the env's masks. Runs on the
/// calling thread inside the timed loop, so its cost is part of every figure.
void random_masked(const remarl::envs::Smax& env, remarl::Rng& rng, remarl::VectorI& out) {
  const auto& m = env.action_masks();
  const remarl::Index rows = m.rows();
  for (remarl::Index col = 0; col < m.cols(); ++col) {
    const std::uint8_t* mask = m.data() + col * rows;
    int count = 0;
    for (remarl::Index a = 0; a < rows; ++a) count += mask[a];
    int pick = static_cast<int>(rng.below(static_cast<std::uint64_t>(count)));
    remarl::Index a = 0;
    for (;; ++a)
      if (mask[a] && pick-- == 0) break;
    out[col] = static_cast<int>(a);
  }
}

void smax_step(benchmark::State& state, const std::string& map, int threads, bool sample_actions) {
  remarl::ThreadPool pool(threads);
  remarl::envs::Smax env(map, kNumEnvs, {}, threads > 1 ? &pool : nullptr);
  env.reset(1);
  remarl::Rng rng(7);
  remarl::VectorI actions(env.num_envs() * env.num_agents());
  for (int t = 0; t < 200; ++t) {  // warm-up: pages touched, caches and the pool awake
    random_masked(env, rng, actions);
    env.step(actions);
  }
  if (!sample_actions) actions.setConstant(4);  // stop: the env alone (plus the heuristic enemy)
  const auto start = std::chrono::steady_clock::now();
  for (auto _ : state) {
    if (sample_actions) random_masked(env, rng, actions);
    env.step(actions);
    benchmark::DoNotOptimize(env.observations().data());
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const double env_steps = static_cast<double>(state.iterations()) * static_cast<double>(kNumEnvs);
  state.counters["env_steps_per_second"] = env_steps / seconds;
  state.counters["agent_steps_per_second"] = env_steps * static_cast<double>(env.num_agents()) / seconds;
  state.counters["us_per_env_step"] = 1e6 * seconds / env_steps;
  state.SetLabel("num_envs=64 agents=" + std::to_string(env.num_agents()) +
                 (sample_actions ? " random-masked-actions" : " stop-actions"));
}

const bool registered = [] {
  for (const char* map : {"3m", "8m", "27m_vs_30m", "smacv2_10_units"})
    for (int threads : {1, 2})
      benchmark::RegisterBenchmark(("BM_SmaxStep/" + std::string(map) + "/threads:" + std::to_string(threads)).c_str(),
                                   [=](benchmark::State& s) { smax_step(s, map, threads, true); })
          ->UseRealTime()
          ->Unit(benchmark::kMicrosecond);
  // The same without drawing actions (every ally stops), to show what the sampler costs.
  for (const char* map : {"3m", "27m_vs_30m"})
    for (int threads : {1, 2})
      benchmark::RegisterBenchmark(
          ("BM_SmaxStepNoSampling/" + std::string(map) + "/threads:" + std::to_string(threads)).c_str(),
          [=](benchmark::State& s) { smax_step(s, map, threads, false); })
          ->UseRealTime()
          ->Unit(benchmark::kMicrosecond);
  return true;
}();

}  // namespace
