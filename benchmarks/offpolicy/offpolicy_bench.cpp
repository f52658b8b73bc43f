// remarl-bench-offpolicy — milliseconds per off-policy training iteration (sample a batch, the
// critic's TD step, K actor levels, Polyak) for FACMAC / ReFACMAC and MADDPG / ReMADDPG, and one
// exploration act call, on HalfCheetah-2x3 sizes with the paper's 400-300 networks; and one
// recurrent FACMAC / ReFACMAC iteration (GRU actors on whole episodes, issue 36 item 5) on
// smax:3s5z_vs_3s6z sizes with the paper's SMAC settings (§5.2).
// SPDX-License-Identifier: MIT
// GCC 12 false positive inside its AVX-512 intrinsics when Eigen packets are inlined (PR 105593).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <benchmark/benchmark.h>

#include <cstdint>

#include "../common/fma_peak.hpp"
#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/algorithms/recurrent_off_policy_learner.hpp"
#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/recursion/recursion.hpp"

namespace {

using remarl::Index;

// The workload (issue 14 item 5): 2 agents, observation 12, state 17, action 3, batch 100,
// 400-300 ReLU networks (actor tanh out; FACMAC utility [o_i; a_i]; MADDPG critic [s; a_1; a_2]),
// QMIX mixer embed 64 / hypernet 64, a replay buffer of 100k random transitions.
constexpr Index kAgents = 2, kObs = 12, kState = 17, kAction = 3, kBatch = 100, kReplay = 100000;

remarl::OffPolicyConfig workload() {
  remarl::OffPolicyConfig c;
  c.num_agents = kAgents;
  c.obs_dim = kObs;
  c.state_dim = kState;
  c.action_dim = kAction;
  c.batch_size = kBatch;
  c.buffer_capacity = kReplay;
  c.seed = 42;
  return c;
}

/// A full buffer of random transitions (fixed seed): observations and states N(0, 1), actions
/// U[-1, 1], rewards U[0, 1], 1 in 1000 terminated.
remarl::ReplayBuffer filled_buffer(const remarl::OffPolicyConfig& c) {
  const remarl::ReplaySpec spec{.capacity = kReplay, .num_envs = 1, .num_agents = c.num_agents,
                                .obs_dim = c.obs_dim, .state_dim = c.state_dim, .n_actions = 0,
                                .action_dim = c.action_dim};
  remarl::ReplayBuffer buffer(spec);
  remarl::Rng rng(1234);
  remarl::Matrix o(c.obs_dim, c.num_agents), o2 = o, a(c.action_dim, c.num_agents);
  remarl::Matrix s(c.state_dim, 1), s2 = s;
  remarl::Vector r(1);
  remarl::Flags term(1), trunc = remarl::Flags::Zero(1);
  auto normal = [&](remarl::Matrix& m) {
    for (Index j = 0; j < m.size(); ++j) m.data()[j] = static_cast<float>(rng.normal());
  };
  for (Index t = 0; t < kReplay; ++t) {
    normal(o);
    normal(o2);
    normal(s);
    normal(s2);
    for (Index j = 0; j < a.size(); ++j) a.data()[j] = static_cast<float>(rng.uniform(-1, 1));
    r(0) = static_cast<float>(rng.uniform());
    term(0) = rng.below(1000) == 0 ? 1 : 0;
    buffer.add(o, s, a, r, term, trunc, o2, s2);
  }
  return buffer;
}

/// Times Recursion's update on fresh batches sampled from `buffer` (ReplayBuffer or EpisodeBuffer),
/// after `warmups` untimed ones that size every workspace.
template <class Algo, class Buffer, class Batch>
void time_updates(benchmark::State& state, Algo& algo, const Buffer& buffer, Batch& batch, remarl::Rng& rng,
                  int warmups) {
  for (int w = 0; w < warmups; ++w) {
    buffer.sample(rng, batch);
    algo.learner().set_batch(batch);
    algo.update();
  }
  for (auto _ : state) {
    buffer.sample(rng, batch);
    algo.learner().set_batch(batch);
    benchmark::DoNotOptimize(algo.update().step_sizes.data());
  }
}

/// GFLOP/s, MFLOP/iter and the fraction of BM_FmaPeak for `flops` per iteration.
void report_flops(benchmark::State& state, double flops) {
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["MFLOP/iter"] = flops * 1e-6;
  remarl_bench::add_peak_fraction(state, flops);
}

template <class Algo>
void run_iteration(benchmark::State& state, Algo& algo) {
  const remarl::OffPolicyConfig& c = algo.learner().config();
  const remarl::ReplayBuffer buffer = filled_buffer(c);
  remarl::ReplayBatch batch(buffer.spec(), c.batch_size);
  remarl::Rng rng(7);
  time_updates(state, algo, buffer, batch, rng, 3);
  report_flops(state, algo.learner().iteration_flops(algo.levels()));
  state.counters["bytes/transition"] = static_cast<double>(buffer.spec().bytes_per_transition());
}

BENCHMARK(remarl_bench::BM_FmaPeak)->Unit(benchmark::kMillisecond);

void BM_FacmacIteration(benchmark::State& state) {
  remarl::ReFacmac<remarl::Dynamic> algo(static_cast<int>(state.range(0)), workload());
  run_iteration(state, algo);
}
BENCHMARK(BM_FacmacIteration)->ArgName("k")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

void BM_MaddpgIteration(benchmark::State& state) {
  remarl::ReMaddpg<remarl::Dynamic> algo(static_cast<int>(state.range(0)), workload());
  run_iteration(state, algo);
}
BENCHMARK(BM_MaddpgIteration)->ArgName("k")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// One exploration step for 64 env copies x 2 agents: μ(o) forward, N(0, 0.1²) noise, clamp.
void BM_OffPolicyAct(benchmark::State& state) {
  remarl::Facmac algo(workload());
  auto& learner = algo.learner();
  constexpr Index kCopies = 64;
  remarl::Rng rng(3);
  remarl::Matrix obs(kObs, kCopies * kAgents), actions;
  for (Index j = 0; j < obs.size(); ++j) obs.data()[j] = static_cast<float>(rng.normal());
  learner.act(obs, rng, actions);
  for (auto _ : state) {
    learner.act(obs, rng, actions);
    benchmark::DoNotOptimize(actions.data());
  }
  const double flops = remarl::detail::forward_flops(learner.actor().network()) * kCopies * kAgents;
  state.counters["GFLOP/s"] = benchmark::Counter(flops * 1e-9, benchmark::Counter::kIsIterationInvariantRate);
  remarl_bench::add_peak_fraction(state, flops);
}
BENCHMARK(BM_OffPolicyAct)->Unit(benchmark::kMicrosecond);

// One recurrent FACMAC iteration (K = 1) / ReFACMAC (K = 2) on smax:3s5z_vs_3s6z's sizes (8 agents,
// observation 218, state 204, 14 actions; docs/envs/smax.md), the paper's SMAC settings: GRU actor
// 64 wide with the agent one-hot, critic utility 2 x 64, QMIX mixer, a batch of 32 whole episodes,
// here all 100 steps long (the longest batch, no padding): the critic's TD step through the
// target actor over 101 steps, then K actor levels through time. The buffer holds 64 random
// episodes (masks with every action available, uniform actions).
using RecurrentFacmac = remarl::RecurrentOffPolicyLearner<remarl::FactoredQCritic<remarl::QmixMixer<float>>>;

void BM_RecurrentFacmacIteration(benchmark::State& state) {
  remarl::RecurrentOffPolicyConfig c;
  c.num_agents = 8;
  c.obs_dim = 218;
  c.state_dim = 204;
  c.n_actions = 14;
  c.max_episode_steps = 100;
  c.hidden = 64;
  c.critic_hidden = {64, 64};
  c.agent_id = true;
  c.batch_size = 32;
  c.buffer_capacity = 64;
  c.style = remarl::OffPolicyStyle::kFacmac;
  c.seed = 42;
  remarl::Recursion<remarl::Dynamic, RecurrentFacmac> algo(static_cast<int>(state.range(0)), c,
                                                           remarl::make_facmac_critic(c));
  remarl::EpisodeBuffer buffer(c.episode_spec(1));
  remarl::EpisodeBatch batch(buffer.spec(), c.batch_size);
  remarl::Rng rng(1234);
  remarl::Matrix obs(c.obs_dim, c.num_agents), st(c.state_dim, 1);
  remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(c.n_actions, c.num_agents);
  remarl::VectorI actions(c.num_agents);
  remarl::Vector reward(1);
  remarl::Flags term(1), trunc(1);
  auto normal = [&](remarl::Matrix& m) {
    for (Index j = 0; j < m.size(); ++j) m.data()[j] = static_cast<float>(rng.normal());
  };
  for (Index ep = 0; ep < c.buffer_capacity; ++ep)
    for (Index t = 0; t < c.max_episode_steps; ++t) {
      normal(obs);
      normal(st);
      for (Index i = 0; i < c.num_agents; ++i) actions(i) = static_cast<int>(rng.below(static_cast<std::uint64_t>(c.n_actions)));
      reward(0) = static_cast<float>(rng.uniform());
      term(0) = 0;
      trunc(0) = t + 1 == c.max_episode_steps ? 1 : 0;
      buffer.add_step(obs, masks, st, actions, reward, term, trunc, obs, st, masks);
    }
  time_updates(state, algo, buffer, batch, rng, 2);
  report_flops(state, algo.learner().iteration_flops(algo.levels(), batch.max_length));
}
BENCHMARK(BM_RecurrentFacmacIteration)->ArgName("k")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace
