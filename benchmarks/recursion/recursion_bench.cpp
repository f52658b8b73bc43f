// Benchmarks of recursion/: levels on Meet-up, and snapshot/restore cost against parameter count.
// SPDX-License-Identifier: MIT
#include <benchmark/benchmark.h>

#include <cstdint>

#include "remarl/envs/meetup_re.hpp"
#include "remarl/recursion.hpp"

namespace {

using remarl::envs::MeetUp;
using remarl::envs::MeetUpLearner;
using remarl::envs::MeetUpLearnerConfig;

const MeetUpLearnerConfig kConfig{.lr1 = 0.5, .lr2 = 0.5, .momentum = 0.5};

// The bare learner: one simultaneous gradient step, no Recursion (the baseline for K = 1).
void BM_MeetUpLearnerUpdate(benchmark::State& st) {
  MeetUpLearner l(MeetUp{}, Eigen::Vector2d(-1.0, 0.5), kConfig);
  for (auto _ : st) {
    benchmark::DoNotOptimize(l.update(l.policies()));
    if (l.state().steps % 4096 == 0)
      l.restore(MeetUpLearner::State{Eigen::Vector2d(-1.0, 0.5), {0.0, 0.0}, 0});
  }
}
BENCHMARK(BM_MeetUpLearnerUpdate);

// One Recursion update with K levels (compile-time K): Arg(1) is the plain update through Recursion.
template <int K>
void BM_MeetUpRecursion(benchmark::State& st) {
  remarl::envs::MeetUpRecursiveGa<K> re(MeetUp{}, Eigen::Vector2d(-1.0, 0.5), kConfig);
  const auto start = re.state();
  std::int64_t n = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(re.update().step_sizes.data());
    if (++n % 4096 == 0) re.restore(start);  // stay away from the equilibrium's fixed point
  }
  st.counters["levels"] = K;
}
BENCHMARK_TEMPLATE(BM_MeetUpRecursion, 1);
BENCHMARK_TEMPLATE(BM_MeetUpRecursion, 2);
BENCHMARK_TEMPLATE(BM_MeetUpRecursion, 3);

// Recursion<Dynamic> at Arg(1)/Arg(2)/Arg(3) levels.
void BM_MeetUpRecursionDynamic(benchmark::State& st) {
  remarl::envs::MeetUpDynamicGa re(static_cast<int>(st.range(0)), MeetUp{}, Eigen::Vector2d(-1.0, 0.5),
                                   kConfig);
  const auto start = re.state();
  std::int64_t n = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(re.update().step_sizes.data());
    if (++n % 4096 == 0) re.restore(start);
  }
}
BENCHMARK(BM_MeetUpRecursionDynamic)->Arg(1)->Arg(2)->Arg(3);

// A dummy learner over flat float vectors with Adam-like state (theta, m, v, step), as a deep
// learner's: its update is one O(n) pass, so the benchmark isolates what Recursion adds.
struct FlatLearner {
  struct State {
    Eigen::VectorXf theta, m, v;
    std::int64_t step = 0;
  };
  using Policies = Eigen::VectorXf;
  State s;
  explicit FlatLearner(Eigen::Index n)
      : s{Eigen::VectorXf::Constant(n, 0.5f), Eigen::VectorXf::Zero(n), Eigen::VectorXf::Zero(n), 0} {}
  const State& state() const { return s; }
  void restore(const State& saved) { s = saved; }  // same sizes: copies, no allocation
  const Policies& policies() const { return s.theta; }
  void update(const Policies& others) {
    s.m = 0.9f * s.m + 0.1f * (others - s.theta);
    s.theta += 0.01f * s.m;
    ++s.step;
  }
};

// Snapshot + restore (what every level >= 2 pays) against the parameter count.
void BM_SnapshotRestore(benchmark::State& st) {
  const auto n = static_cast<Eigen::Index>(st.range(0));
  FlatLearner l(n);
  FlatLearner::State snapshot = l.state();
  for (auto _ : st) {
    snapshot = l.state();
    l.restore(snapshot);
    benchmark::DoNotOptimize(l.s.theta.data());
  }
  // 3 vectors read and written twice.
  st.SetBytesProcessed(st.iterations() * 2 * 3 * n * static_cast<std::int64_t>(sizeof(float)));
}
BENCHMARK(BM_SnapshotRestore)->RangeMultiplier(8)->Range(1 << 10, 1 << 22);

// Recursion<Dynamic, FlatLearner> with K levels on n parameters: Args({n, K}).
void BM_FlatRecursion(benchmark::State& st) {
  const auto n = static_cast<Eigen::Index>(st.range(0));
  remarl::Recursion<remarl::Dynamic, FlatLearner> re(static_cast<int>(st.range(1)), n);
  for (auto _ : st) benchmark::DoNotOptimize(re.update().step_sizes.data());
  st.counters["params"] = static_cast<double>(n);
}
BENCHMARK(BM_FlatRecursion)->ArgsProduct({{1 << 12, 1 << 16, 1 << 20}, {1, 2, 3}});

}  // namespace
