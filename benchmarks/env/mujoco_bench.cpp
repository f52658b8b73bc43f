// benchmarks/env/mujoco_bench.cpp — MultiAgentMujoco env steps/s against a raw mj_step loop.
// SPDX-License-Identifier: MIT
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/mujoco.hpp"

namespace {

using remarl::Index;
using remarl::Matrix;
using remarl::envs::MultiAgentMujoco;
namespace mj = remarl::envs::mujoco;

constexpr Index kCopies = 64;
constexpr int kActionSets = 16;  // random actions drawn up front and cycled (policy cost excluded)

/// Our wrapper: 64 copies, random actions in [-1, 1]; observations, rewards, termination and
/// auto-resets included. One iteration = one batched step = 64 env steps.
void env_steps(benchmark::State& state, std::string task, int threads) {
  remarl::ThreadPool pool(threads);
  MultiAgentMujoco env(task, kCopies, {}, &pool);
  remarl::Rng rng(1);
  std::vector<Matrix> actions;
  for (int k = 0; k < kActionSets; ++k) {
    Matrix a(env.action_dim(), kCopies * env.num_agents());
    for (Index i = 0; i < a.size(); ++i) a.data()[i] = static_cast<float>(rng.uniform(-1.0, 1.0));
    actions.push_back(std::move(a));
  }
  for (int k = 0; k < 10; ++k) env.step(actions[static_cast<std::size_t>(k % kActionSets)]);  // warm-up
  std::size_t k = 0;
  for (auto _ : state) {
    env.step(actions[k++ % kActionSets]);
    benchmark::DoNotOptimize(env.observations().data());
  }
  state.counters["env_steps_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kCopies, benchmark::Counter::kIsRate);
}

/// The baseline: the same model, 64 mjData, the same thread pool and partition, random ctrl
/// written straight into mjData, frame_skip × mj_step per env step, and mj_resetData +
/// mj_forward where the env would reset (same healthy rule, time limit 1000). No observations,
/// rewards, reset noise or mj_rnePostConstraint.
void raw_mj_step(benchmark::State& state, std::string task, int threads) {
  remarl::ThreadPool pool(threads);
  MultiAgentMujoco env(task, 1);  // only for its model, frame skip and healthy rule
  const mjModel* m = env.model();
  const int frame_skip = env.frame_skip();
  std::vector<mj::DataPtr> data;
  for (Index e = 0; e < kCopies; ++e) {
    data.push_back(mj::make_data(m));
    mj_forward(m, data.back().get());
  }
  remarl::Rng rng(1);
  std::vector<std::vector<double>> ctrl(kActionSets, std::vector<double>(static_cast<std::size_t>(kCopies * m->nu)));
  for (auto& c : ctrl)
    for (auto& u : c) u = rng.uniform(-1.0, 1.0);
  std::vector<int> steps(static_cast<std::size_t>(kCopies), 0);
  std::size_t k = 0;
  for (auto _ : state) {
    const std::vector<double>& u = ctrl[k++ % kActionSets];
    remarl::parallel_for(&pool, kCopies, [&](Index begin, Index end) {
      for (Index e = begin; e < end; ++e) {
        mjData* d = data[static_cast<std::size_t>(e)].get();
        for (int a = 0; a < m->nu; ++a) d->ctrl[a] = u[static_cast<std::size_t>(e * m->nu + a)];
        for (int f = 0; f < frame_skip; ++f) mj_step(m, d);
        int& t = steps[static_cast<std::size_t>(e)];
        if (!env.is_healthy(d) || ++t >= 1000) {
          mj_resetData(m, d);
          mj_forward(m, d);
          t = 0;
        }
      }
    });
    benchmark::DoNotOptimize(data[0]->qpos);
  }
  state.counters["env_steps_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kCopies, benchmark::Counter::kIsRate);
}

// Names: mujoco/<task>/<env|raw_mj_step>/threads:<n>; env and raw alternate so that they see
// the same machine load.
const bool kRegistered = [] {
  for (const char* task : {"HalfCheetah-2x3", "Ant-2x4", "Walker2d-2x3"})
    for (int threads : {1, 2}) {
      const std::string suffix = "/threads:" + std::to_string(threads);
      benchmark::RegisterBenchmark(("mujoco/" + std::string(task) + "/env" + suffix).c_str(), env_steps,
                                   std::string(task), threads)
          ->UseRealTime()
          ->Unit(benchmark::kMillisecond);
      benchmark::RegisterBenchmark(("mujoco/" + std::string(task) + "/raw_mj_step" + suffix).c_str(), raw_mj_step,
                                   std::string(task), threads)
          ->UseRealTime()
          ->Unit(benchmark::kMillisecond);
    }
  return true;
}();

}  // namespace
