// remarl-bench-ppo — seconds per full PPO update (GAE + all epochs + optimiser steps) for MAPPO and
// ReMAPPO (K = 1, 2, 3), and rollout inference, on the canonical synthetic workload of issue 4.
// SPDX-License-Identifier: MIT
// GCC 12 false positive inside its AVX-512 intrinsics when Eigen packets are inlined (PR 105593);
// the nn headers' code is instantiated here, so the whole translation unit silences it.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"  // the same false positive at -O1 (sanitizer build)
#endif
#include <benchmark/benchmark.h>

#include <cstdint>
#include <memory>

#include "remarl/algorithms/ppo.hpp"
#include "remarl/buffers/rollout.hpp"
#include "../common/fma_peak.hpp"

namespace {

using remarl::Index;

// The workload: n_agents 3, obs 32, state 64, 9 actions, hidden 128 x 2 ReLU, shared actor,
// centralised critic, 64 envs x 128 steps, 2 epochs x 2 minibatches (27 agents: obs 128, state 256).
remarl::PpoConfig workload(Index agents, int threads) {
  const bool big = agents > 3;
  return remarl::PpoConfig{.num_agents = agents,
                           .obs_dim = big ? 128 : 32,
                           .state_dim = big ? 256 : 64,
                           .n_actions = 9,
                           .num_envs = 64,
                           .num_steps = 128,
                           .hidden = {128, 128},
                           .num_threads = threads,
                           .seed = 42};
}

// Synthetic on-policy data with a fixed seed: random observations/states/rewards, ~1/64 of the
// steps terminated and ~1/128 truncated, random masks; actions and log-probs are sampled from
// the learner's own actor (so the data is on-policy and ratios start at 1), values from its critic.
void fill(remarl::PpoLearner& learner, remarl::RolloutBuffer& b) {
  remarl::Rng rng(1234);
  const auto& s = b.spec();
  const Index E = s.num_envs, cols = s.agent_columns();
  for (Index j = 0; j < b.observations.size(); ++j) b.observations.data()[j] = static_cast<float>(rng.normal());
  for (Index j = 0; j < b.states.size(); ++j) b.states.data()[j] = static_cast<float>(rng.normal());
  for (Index j = 0; j < b.rewards.size(); ++j) b.rewards.data()[j] = static_cast<float>(rng.uniform());
  for (Index j = 0; j < b.action_masks.size(); ++j) b.action_masks.data()[j] = rng.below(8) != 0 ? 1 : 0;
  for (Index c = 0; c < b.num_agent_columns(); ++c) b.action_masks(0, c) = 1;  // never all masked
  for (Index t = 0; t < s.num_steps; ++t)
    for (Index e = 0; e < E; ++e) {
      b.terminated(e, t) = rng.below(64) == 0 ? 1 : 0;
      b.truncated(e, t) = (!b.terminated(e, t) && rng.below(128) == 0) ? 1 : 0;
    }
  remarl::VectorI a;
  remarl::Vector lp, v;
  for (Index t = 0; t < s.num_steps; ++t) {
    const remarl::Matrix obs = b.observations.middleCols(t * cols, cols);
    const remarl::FlagMatrix masks = b.action_masks.middleCols(t * cols, cols);
    const remarl::Matrix state = b.states.middleCols(t * E, E);
    learner.act(obs, masks, rng, a, lp);
    b.actions.segment(t * cols, cols) = a;
    b.log_probs.segment(t * cols, cols) = lp;
    learner.values(obs, state, v);
    b.values.col(t) = v;
    b.bootstrap_values.col(t) = v;
  }
  b.last_values = b.values.col(0);
}

// Dense-layer FLOPs of one full update (PpoLearner::update_flops documents what is counted).
double update_flops(const remarl::PpoLearner& l, int k) { return l.update_flops(k); }

void run_update(benchmark::State& state, Index agents, int k, int threads) {
  remarl::Recursion<remarl::Dynamic, remarl::PpoLearner> algo(k, workload(agents, threads));
  remarl::RolloutBuffer buffer(algo.learner().rollout_spec());
  fill(algo.learner(), buffer);
  algo.learner().set_batch(buffer);
  algo.update();  // warm-up: sizes every workspace
  for (auto _ : state) {
    algo.learner().set_batch(buffer);
    benchmark::DoNotOptimize(algo.update().step_sizes.data());
  }
  const double flops = update_flops(algo.learner(), k);
  const auto& c = algo.learner().config();
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(c.num_envs * c.num_steps), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GFLOP/update"] = flops * 1e-9;
  remarl_bench::add_peak_fraction(state, flops);
}

// The yardstick: one core's float FMA peak, measured in the same run (benchmarks/common/fma_peak.hpp).
BENCHMARK(remarl_bench::BM_FmaPeak)->Unit(benchmark::kMillisecond);

void BM_PpoUpdate(benchmark::State& state) {
  run_update(state, state.range(0), static_cast<int>(state.range(1)), 1);
}
BENCHMARK(BM_PpoUpdate)
    ->ArgNames({"agents", "k"})
    ->Args({3, 1})
    ->Args({3, 2})
    ->Args({3, 3})
    ->Args({27, 1})
    ->Args({27, 2})
    ->Unit(benchmark::kMillisecond);

// The thread target: the same K = 1 update on 1 and 2 threads (bit-identical results).
void BM_PpoUpdateThreads(benchmark::State& state) {
  run_update(state, state.range(0), static_cast<int>(state.range(1)), static_cast<int>(state.range(2)));
}
BENCHMARK(BM_PpoUpdateThreads)
    ->ArgNames({"agents", "k", "threads"})
    ->Args({3, 1, 1})
    ->Args({3, 1, 2})
    ->Unit(benchmark::kMillisecond);

// Rollout inference: 128 steps of actor + critic forward and sampling for 64 x 3 observations.
void BM_PpoRollout(benchmark::State& state) {
  const Index agents = state.range(0);
  remarl::PpoLearner learner(workload(agents, 1));
  const auto& c = learner.config();
  const Index cols = c.num_envs * agents;
  remarl::Rng rng(7);
  remarl::Matrix obs(c.obs_dim, cols), st(c.state_dim, c.num_envs);
  for (Index j = 0; j < obs.size(); ++j) obs.data()[j] = static_cast<float>(rng.normal());
  for (Index j = 0; j < st.size(); ++j) st.data()[j] = static_cast<float>(rng.normal());
  remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(c.n_actions, cols);
  remarl::VectorI actions;
  remarl::Vector log_probs, values;
  learner.act(obs, masks, rng, actions, log_probs);
  learner.values(obs, st, values);
  for (auto _ : state) {
    for (Index t = 0; t < c.num_steps; ++t) {
      learner.values(obs, st, values);
      learner.act(obs, masks, rng, actions, log_probs);
      benchmark::DoNotOptimize(actions.data());
    }
  }
  const double flops = static_cast<double>(c.num_steps) *
                       (2.0 * static_cast<double>(learner.actor_network().multiply_adds() * cols) +
                        2.0 * static_cast<double>(learner.critic_network().multiply_adds() * c.num_envs));
  state.counters["samples/s"] =
      benchmark::Counter(static_cast<double>(c.num_steps * cols), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_PpoRollout)->ArgNames({"agents"})->Arg(3)->Unit(benchmark::kMillisecond);

}  // namespace
