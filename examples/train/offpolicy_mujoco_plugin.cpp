// remarl-train plug-in: MADDPG, ReMADDPG, FACMAC and ReFACMAC on multi-agent MuJoCo (offpolicy_session.hpp).
// SPDX-License-Identifier: MIT
#include <fstream>
#include <memory>
#include <string>

#include "../common/mujoco_env.hpp"
#include "../common/mujoco_replay.hpp"
#include "offpolicy_session.hpp"
#include "remarl/mujoco.hpp"

namespace remarl_train {

using MujocoEnv = remarl::envs::MultiAgentMujoco;

template <>
struct OffPolicyEnvTraits<MujocoEnv> {
  static std::unique_ptr<MujocoEnv> make(const std::string& task, remarl::Index copies, remarl::ThreadPool* pool,
                                         remarl::Index first_copy = 0) {
    remarl::envs::MujocoOptions options;
    options.first_copy = first_copy;
    return remarl_examples::MujocoEnvFactory::make(
        {.task = task, .copies = copies, .options = options, .seed = 0, .pool = pool});
  }
  static void sizes(const MujocoEnv& env, remarl::OffPolicyConfig& c) {
    c.num_agents = env.num_agents();
    c.obs_dim = env.obs_dim();
    c.state_dim = env.state_dim();
    c.action_dim = env.action_dim();
    c.n_actions = 0;
  }
  /// Noise-free actions, exactly one episode per copy (remarl::evaluate_episodes).
  template <class Policy>
  static remarl::EvalReport evaluate(MujocoEnv& env, Policy& policy, std::int64_t episodes, std::uint64_t seed) {
    return remarl::evaluate_episodes(env, policy, episodes, seed);
  }
  /// One noise-free episode on a single copy, as tools/render_mujoco.py's JSON Lines (the same
  /// format as `remarl-env mujoco:TASK --record`, there with a random policy).
  template <class Policy>
  static void record(const std::string& task, Policy& policy, const std::filesystem::path& file, std::uint64_t seed) {
    const auto env = remarl_examples::MujocoEnvFactory::make({.task = task, .copies = 1, .seed = seed});
    std::ofstream out(file);
    REMARL_CHECK(out.good(), "remarl-train: cannot write the replay file '", file.string(), "'");
    remarl_examples::write_mujoco_episode(
        *env, out, [&](const remarl::Matrix& obs, remarl::Matrix& actions) { policy.act_greedy(obs, actions); });
    REMARL_CHECK(out.good(), "remarl-train: writing the replay file '", file.string(), "' failed");
  }
};

namespace {
struct Registrar {
  Registrar() { register_offpolicy<MujocoEnv>(Registry::global(), remarl_examples::MujocoEnvFactory::family()); }
};
const Registrar registrar;
}  // namespace

}  // namespace remarl_train
