// benchmarks/env/mujoco_bench.cpp — MultiAgentMujoco env steps/s against a raw mj_step loop.
// SPDX-License-Identifier: MIT
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <ctime>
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

/// kActionSets random action matrices in [-1, 1] for `env`, drawn up front so the policy's cost
/// stays out of the timed loop.
std::vector<Matrix> random_action_sets(const MultiAgentMujoco& env, remarl::Rng& rng) {
  std::vector<Matrix> actions;
  for (int k = 0; k < kActionSets; ++k) {
    Matrix a(env.action_dim(), kCopies * env.num_agents());
    for (Index i = 0; i < a.size(); ++i) a.data()[i] = static_cast<float>(rng.uniform(-1.0, 1.0));
    actions.push_back(std::move(a));
  }
  return actions;
}

/// Our wrapper: 64 copies, random actions in [-1, 1]; observations, rewards, termination and
/// auto-resets included. One iteration = one batched step = 64 env steps.
void env_steps(benchmark::State& state, std::string task, int threads) {
  remarl::ThreadPool pool(threads);
  MultiAgentMujoco env(task, kCopies, {}, &pool);
  remarl::Rng rng(1);
  const std::vector<Matrix> actions = random_action_sets(env, rng);
  for (int k = 0; k < 10; ++k) env.step(actions[static_cast<std::size_t>(k % kActionSets)]);  // warm-up
  std::size_t k = 0;
  for (auto _ : state) {
    env.step(actions[k++ % kActionSets]);
    benchmark::DoNotOptimize(env.observations().data());
  }
  state.counters["env_steps_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kCopies, benchmark::Counter::kIsRate);
}

/// The raw loop's body for copies [begin, end): ctrl, frame_skip × mj_step, reset where the env would.
struct RawLoop {
  const MultiAgentMujoco& env;
  std::vector<mj::DataPtr> data;
  std::vector<int> steps;
  std::vector<std::vector<double>> ctrl;

  explicit RawLoop(const MultiAgentMujoco& e) : env(e), steps(static_cast<std::size_t>(kCopies), 0) {
    const mjModel* m = env.model();
    for (Index c = 0; c < kCopies; ++c) {
      data.push_back(mj::make_data(m));
      mj_forward(m, data.back().get());
    }
    remarl::Rng rng(2);
    ctrl.assign(kActionSets, std::vector<double>(static_cast<std::size_t>(kCopies * m->nu)));
    for (auto& c : ctrl)
      for (auto& u : c) u = rng.uniform(-1.0, 1.0);
  }
  void step(remarl::ThreadPool* pool, std::size_t k) {
    const mjModel* m = env.model();
    const std::vector<double>& u = ctrl[k % kActionSets];
    remarl::parallel_for(pool, kCopies, [&](Index begin, Index end) {
      for (Index e = begin; e < end; ++e) {
        mjData* d = data[static_cast<std::size_t>(e)].get();
        for (int a = 0; a < m->nu; ++a) d->ctrl[a] = u[static_cast<std::size_t>(e * m->nu + a)];
        for (int f = 0; f < env.frame_skip(); ++f) mj_step(m, d);
        int& t = steps[static_cast<std::size_t>(e)];
        if (!env.is_healthy(d) || ++t >= 1000) {
          mj_resetData(m, d);
          mj_forward(m, d);
          t = 0;
        }
      }
    });
  }
};

/// The baseline: the same model, 64 mjData, the same thread pool and partition, random ctrl
/// written straight into mjData, frame_skip × mj_step per env step, and mj_resetData +
/// mj_forward where the env would reset (same healthy rule, time limit 1000). No observations,
/// rewards, reset noise or mj_rnePostConstraint.
void raw_mj_step(benchmark::State& state, std::string task, int threads) {
  remarl::ThreadPool pool(threads);
  MultiAgentMujoco env(task, 1);  // only for its model, frame skip and healthy rule
  RawLoop raw(env);
  std::size_t k = 0;
  for (auto _ : state) {
    raw.step(&pool, k++);
    benchmark::DoNotOptimize(raw.data[0]->qpos);
  }
  state.counters["env_steps_per_second"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kCopies, benchmark::Counter::kIsRate);
}

/// CPU time of the calling thread (1 thread) or of the whole process (workers included).
double cpu_seconds(bool process) {
  timespec ts{};
  clock_gettime(process ? CLOCK_PROCESS_CPUTIME_ID : CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

/// The wrapper's overhead measured inside one loop: each iteration runs one batched env step and
/// one raw batched step back to back, so both see the same machine load; the counters compare
/// the medians of their per-iteration times (robust to preemption by other processes).
/// `overhead_percent` uses wall time; `overhead_percent_cpu` uses CPU time (the thread's with
/// 1 thread, the process's with 2), which excludes time the scheduler gave to other processes
/// and is the figure to trust on a loaded machine.
void overhead(benchmark::State& state, std::string task, int threads) {
  remarl::ThreadPool pool(threads);
  MultiAgentMujoco env(task, kCopies, {}, &pool);
  RawLoop raw(env);
  remarl::Rng rng(1);
  const std::vector<Matrix> actions = random_action_sets(env, rng);
  for (std::size_t k = 0; k < 10; ++k) {
    env.step(actions[k % kActionSets]);
    raw.step(&pool, k);
  }
  std::vector<double> env_wall, raw_wall, env_cpu, raw_cpu;
  env_wall.reserve(1 << 16);
  raw_wall.reserve(1 << 16);
  env_cpu.reserve(1 << 16);
  raw_cpu.reserve(1 << 16);
  std::size_t k = 0;
  for (auto _ : state) {
    const double w0 = wall_seconds(), c0 = cpu_seconds(threads > 1);
    env.step(actions[k % kActionSets]);
    const double w1 = wall_seconds(), c1 = cpu_seconds(threads > 1);
    raw.step(&pool, k);
    const double w2 = wall_seconds(), c2 = cpu_seconds(threads > 1);
    ++k;
    if (env_wall.size() < env_wall.capacity()) {
      env_wall.push_back(w1 - w0);
      raw_wall.push_back(w2 - w1);
      env_cpu.push_back(c1 - c0);
      raw_cpu.push_back(c2 - c1);
    }
  }
  const double ew = median(env_wall), rw = median(raw_wall);
  state.counters["env_steps_per_second"] = static_cast<double>(kCopies) / ew;
  state.counters["raw_env_steps_per_second"] = static_cast<double>(kCopies) / rw;
  state.counters["overhead_percent"] = 100.0 * (ew / rw - 1.0);
  state.counters["overhead_percent_cpu"] = 100.0 * (median(env_cpu) / median(raw_cpu) - 1.0);
  state.counters["env_steps_per_cpu_second"] = static_cast<double>(kCopies) / median(env_cpu);
}

// Names: mujoco/<task>/<env|raw_mj_step|overhead>/threads:<n>; env and raw alternate so that they see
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
      benchmark::RegisterBenchmark(("mujoco/" + std::string(task) + "/overhead" + suffix).c_str(), overhead,
                                   std::string(task), threads)
          ->UseRealTime()
          ->MinTime(2.0)
          ->Unit(benchmark::kMillisecond);
    }
  return true;
}();

}  // namespace
