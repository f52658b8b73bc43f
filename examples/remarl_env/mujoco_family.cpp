// remarl-env's "mujoco" family: --info, --random-episodes and --record for MultiAgentMujoco tasks.
// SPDX-License-Identifier: MIT
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "../common/mujoco_env.hpp"
#include "../common/mujoco_replay.hpp"
#include "family.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"

namespace remarl_env {
namespace {

using remarl::Index;
using remarl::Matrix;
using remarl::envs::MultiAgentMujoco;
using remarl_examples::MujocoEnvFactory;

void fill_uniform(Matrix& a, remarl::Rng& rng) {
  for (Index k = 0; k < a.size(); ++k) a.data()[k] = static_cast<float>(rng.uniform(-1.0, 1.0));
}

/// Mean return and length of the first N episodes finished by a uniform random policy (episodes
/// are counted in (step, copy) order, so the figures depend on the seed only).
int random_episodes(const std::string& task, const Options& opt) {
  std::unique_ptr<remarl::ThreadPool> pool;
  if (opt.threads > 1) pool = std::make_unique<remarl::ThreadPool>(opt.threads);
  const Index copies = std::max<Index>(1, std::min<Index>(opt.num_envs, opt.random_episodes));
  const auto env_ptr = MujocoEnvFactory::make({.task = task, .copies = copies, .seed = opt.seed, .pool = pool.get()});
  MultiAgentMujoco& env = *env_ptr;
  remarl::Rng rng = remarl::Rng::stream(opt.seed, 0xAC7105ULL);
  Matrix actions(env.action_dim(), env.num_envs() * env.num_agents());
  std::vector<double> ret(static_cast<std::size_t>(copies), 0.0);
  std::vector<long> len(static_cast<std::size_t>(copies), 0);
  double sum_return = 0.0, sum_length = 0.0;
  long done = 0, terminated = 0;
  while (done < opt.random_episodes) {
    fill_uniform(actions, rng);
    env.step(actions);
    for (Index e = 0; e < copies && done < opt.random_episodes; ++e) {
      const auto c = static_cast<std::size_t>(e);
      ret[c] += env.rewards()(0, e);
      ++len[c];
      if (env.terminated()[e] || env.truncated()[e]) {
        sum_return += ret[c];
        sum_length += static_cast<double>(len[c]);
        terminated += env.terminated()[e];
        ++done;
        ret[c] = 0.0;
        len[c] = 0;
      }
    }
  }
  nlohmann::json out = {{"task", task},
                        {"episodes", done},
                        {"seed", opt.seed},
                        {"mean_return", sum_return / static_cast<double>(done)},
                        {"mean_episode_length", sum_length / static_cast<double>(done)},
                        {"terminated", terminated},
                        {"truncated", done - terminated}};
  std::printf("%s\n", out.dump().c_str());
  return 0;
}

/// Records one episode of copy 0 under a uniform random policy as JSON Lines: a model line,
/// then one frame per step from the reset state to the terminal (or truncated) state.
int record(const std::string& task, const Options& opt) {
  const auto env_ptr = MujocoEnvFactory::make({.task = task, .copies = 1, .seed = opt.seed});
  MultiAgentMujoco& env = *env_ptr;
  remarl::Rng rng = remarl::Rng::stream(opt.seed, 0xAC7105ULL);
  std::ofstream out(opt.record);
  if (!out) {
    std::fprintf(stderr, "remarl-env: cannot write '%s': %s\n", opt.record.c_str(), std::strerror(errno));
    return 2;
  }
  const auto [frames, total] = remarl_examples::write_mujoco_episode(
      env, out, [&](const Matrix&, Matrix& actions) { fill_uniform(actions, rng); });
  out.flush();
  if (!out) {  // e.g. a full disk or a file-size limit
    std::fprintf(stderr, "remarl-env: cannot write '%s': %s\n", opt.record.c_str(), std::strerror(errno));
    return 2;
  }
  const long t = frames - 1;
  nlohmann::json summary = {{"task", task}, {"record", opt.record}, {"frames", t + 1}, {"return", total},
                            {"terminated", env.terminated()[0] != 0}};
  std::printf("%s\n", summary.dump().c_str());
  return 0;
}

int run(const std::string& task, const Options& opt) {
  if (opt.info) {
    const auto env_ptr = MujocoEnvFactory::make({.task = task, .copies = 1, .seed = opt.seed});
    const MultiAgentMujoco& env = *env_ptr;
    nlohmann::json info = {{"n_agents", env.num_agents()},
                           {"obs_dim", env.obs_dim()},
                           {"state_dim", env.state_dim()},
                           {"action_dim", env.action_dim()}};
    std::printf("%s\n", info.dump().c_str());
  }
  if (opt.random_episodes > 0) {
    const int rc = random_episodes(task, opt);
    if (rc != 0) return rc;
  }
  if (!opt.record.empty()) return record(task, opt);
  return 0;
}

}  // namespace

Family mujoco_family() { return {MujocoEnvFactory::family(), &run}; }

}  // namespace remarl_env
