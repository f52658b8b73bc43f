// remarl-bench-mpi — seconds and bytes exchanged per ReMAPPO update (K = 2) on real SMAX copies,
// spread over the ranks of `mpirun -np P` (docs/distributed.md), as remarl-train --distribute data
// runs it: ShardedEnv collection (env steps split, outputs all-gathered every step, the policy
// forward replicated) and the learner's gradient chunks split over the ranks.
// Usage: mpirun -np P remarl-bench-mpi [MAP ...] [--updates N] [--envs E] [--chunks C]
// Prints one JSON line per map from rank 0 (medians over N timed updates after one warm-up).
// SPDX-License-Identifier: MIT
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "remarl/algorithms/re.hpp"
#include "remarl/envs/smax.hpp"
#include "remarl/mpi.hpp"
#include "remarl/train/on_policy_runner.hpp"
#include "remarl/train/sharded_env.hpp"

namespace {

using remarl::Index;

/// Forwards to another communicator and counts what this rank receives from the others.
class CountingCommunicator final : public remarl::Communicator {
 public:
  explicit CountingCommunicator(remarl::Communicator& inner) : inner_(inner) {}
  [[nodiscard]] int rank() const noexcept override { return inner_.rank(); }
  [[nodiscard]] int size() const noexcept override { return inner_.size(); }
  void barrier() override { inner_.barrier(); }
  void all_gather_bytes(const void* in, std::size_t bytes, void* out) override {
    received += bytes * static_cast<std::size_t>(size() - 1);
    ++calls;
    inner_.all_gather_bytes(in, bytes, out);
  }
  void broadcast_bytes(void* data, std::size_t bytes, int root) override {
    if (rank() != root) received += bytes;
    ++calls;
    inner_.broadcast_bytes(data, bytes, root);
  }
  std::size_t received = 0, calls = 0;

 private:
  remarl::Communicator& inner_;
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  remarl::MpiEnvironment mpi(&argc, &argv);
  remarl::MpiCommunicator world;
  std::vector<std::string> maps;
  int updates = 3, chunks = 4;
  Index envs = 64;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--updates" && i + 1 < argc) updates = std::atoi(argv[++i]);
    else if (a == "--envs" && i + 1 < argc) envs = std::atoi(argv[++i]);
    else if (a == "--chunks" && i + 1 < argc) chunks = std::atoi(argv[++i]);
    else maps.push_back(a);
  }
  if (maps.empty()) maps = {"3m", "27m_vs_30m"};
  const int P = world.size(), r = world.rank();
  try {
    for (const std::string& map : maps) {
      CountingCommunicator comm(world);
      remarl::envs::SmaxOptions o;
      o.first_copy = envs / P * r;
      remarl::envs::Smax local(map, envs / P, o);
      remarl::ShardedEnv<remarl::envs::Smax> env(local, comm);
      // remarl-train's PPO defaults (examples/train/ppo_smax_plugin.cpp): T 128, hidden 128 x 2,
      // 2 epochs x 2 minibatches, K = 2.
      remarl::PpoConfig c;
      c.num_agents = env.num_agents();
      c.obs_dim = env.obs_dim();
      c.state_dim = env.state_dim();
      c.n_actions = env.n_actions();
      c.num_envs = envs;
      c.num_steps = 128;
      c.hidden = {128, 128};
      c.lr = 4e-3;
      c.critic_lr = 4e-3;
      c.gradient_chunks = chunks;
      c.seed = 1;
      remarl::Recursion<remarl::Dynamic, remarl::PpoLearner> algo(2, c);
      algo.learner().set_communicator(&comm);
      remarl::RolloutBuffer buffer(algo.learner().rollout_spec());
      remarl::OnPolicyRunner<remarl::ShardedEnv<remarl::envs::Smax>> runner(env, c.num_steps, 7);
      std::vector<double> collect_s, update_s;
      std::size_t env_bytes = 0, learn_bytes = 0, env_calls = 0, learn_calls = 0;
      for (int u = 0; u <= updates; ++u) {
        world.barrier();
        const auto t0 = std::chrono::steady_clock::now();
        const std::size_t b0 = comm.received, c0 = comm.calls;
        (void)runner.collect(algo.learner(), buffer);
        const auto t1 = std::chrono::steady_clock::now();
        const std::size_t b1 = comm.received, c1 = comm.calls;
        algo.learner().set_batch(buffer);
        (void)algo.update();
        world.barrier();
        const auto t2 = std::chrono::steady_clock::now();
        if (u == 0) continue;  // warm-up
        collect_s.push_back(std::chrono::duration<double>(t1 - t0).count());
        update_s.push_back(std::chrono::duration<double>(t2 - t1).count());
        env_bytes = b1 - b0;
        env_calls = c1 - c0;
        learn_bytes = comm.received - b1;
        learn_calls = comm.calls - c1;
      }
      if (r == 0)
        std::printf(
            "{\"map\": \"%s\", \"ranks\": %d, \"copies\": %lld, \"steps\": %lld, \"chunks\": %d, \"obs_dim\": %lld, "
            "\"actor_params\": %lld, \"critic_params\": %lld, \"collect_s\": %.4f, \"update_s\": %.4f, "
            "\"total_s\": %.4f, \"env_bytes_received\": %zu, \"env_collectives\": %zu, "
            "\"learner_bytes_received\": %zu, \"learner_collectives\": %zu}\n",
            map.c_str(), P, static_cast<long long>(envs), static_cast<long long>(c.num_steps), chunks,
            static_cast<long long>(env.obs_dim()),
            static_cast<long long>(algo.learner().actor().num_parameters()),
            static_cast<long long>(algo.learner().critic().num_parameters()), median(collect_s), median(update_s),
            median(collect_s) + median(update_s), env_bytes, env_calls, learn_bytes, learn_calls);
      std::fflush(stdout);
    }
  } catch (const remarl::Error& e) {
    std::fprintf(stderr, "remarl-bench-mpi (rank %d of %d): %s\n", r, P, e.what());
    remarl::MpiEnvironment::abort(2);
  }
  return 0;
}
