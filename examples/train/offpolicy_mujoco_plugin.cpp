// remarl-train plug-in: MADDPG, ReMADDPG, FACMAC and ReFACMAC on multi-agent MuJoCo (offpolicy_session.hpp).
// SPDX-License-Identifier: MIT
#include <fstream>
#include <memory>
#include <string>

#include "../common/mujoco_replay.hpp"
#include "offpolicy_session.hpp"
#include "remarl/mujoco.hpp"

namespace remarl_train {

using MujocoEnv = remarl::envs::MultiAgentMujoco;

template <>
struct OffPolicyEnvTraits<MujocoEnv> {
  static std::unique_ptr<MujocoEnv> make(const std::string& task, remarl::Index copies, remarl::ThreadPool* pool) {
    return std::make_unique<MujocoEnv>(task, copies, remarl::envs::MujocoOptions{}, pool);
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
    MujocoEnv env(task, 1);
    env.reset(seed);
    const mjModel* m = env.model();
    remarl::envs::mujoco::DataPtr scratch = remarl::envs::mujoco::make_data(m);
    std::ofstream out(file);
    REMARL_CHECK(out.good(), "remarl-train: cannot write the replay file '", file.string(), "'");
    out << remarl_examples::mujoco_model_header(env).dump() << '\n';
    out << remarl_examples::mujoco_frame(m, scratch.get(), env.data(0)->qpos, 0, 0.0, false).dump() << '\n';
    remarl::Matrix actions;
    for (long t = 1;; ++t) {
      policy.act_greedy(env.observations(), actions);
      env.step(actions);
      const bool last = env.terminated()[0] || env.truncated()[0];
      const double* q = last ? env.final_qpos().col(0).data() : env.data(0)->qpos;
      out << remarl_examples::mujoco_frame(m, scratch.get(), q, t, env.rewards()(0, 0), last).dump() << '\n';
      if (last) break;
    }
    REMARL_CHECK(out.good(), "remarl-train: writing the replay file '", file.string(), "' failed");
  }
};

namespace {
struct Registrar {
  Registrar() { register_offpolicy<MujocoEnv>(Registry::global(), remarl_examples::mujoco_env_family()); }
};
const Registrar registrar;
}  // namespace

}  // namespace remarl_train
