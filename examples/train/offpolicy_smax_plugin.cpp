// remarl-train plug-in: MADDPG, ReMADDPG, FACMAC and ReFACMAC on SMAX maps with discrete actions
// (straight-through Gumbel-softmax actors, one-hot critic inputs; offpolicy_session.hpp).
// SPDX-License-Identifier: MIT
#include <memory>
#include <string>

#include "../common/smax_env.hpp"
#include "../common/smax_replay.hpp"
#include "offpolicy_session.hpp"
#include "recurrent_offpolicy.hpp"
#include "remarl/envs/smax.hpp"

namespace remarl_train {

using remarl::envs::Smax;

template <>
struct OffPolicyEnvTraits<Smax> {
  static std::unique_ptr<Smax> make(const std::string& map, remarl::Index copies, remarl::ThreadPool* pool,
                                    remarl::Index first_copy = 0) {
    remarl::envs::SmaxOptions options;
    options.first_copy = first_copy;
    return remarl_examples::SmaxEnvFactory::make(
        {.task = map, .copies = copies, .options = options, .seed = 0, .pool = pool});
  }
  /// --recurrent true: GRU actors over episode replay (recurrent_offpolicy_smax_plugin.cpp).
  static std::unique_ptr<remarl::TrainingSession> make_recurrent(const SessionRequest& r, bool maddpg) {
    return make_recurrent_offpolicy_smax(r, maddpg);
  }
  static void sizes(const Smax& env, remarl::OffPolicyConfig& c) {
    c.num_agents = env.num_agents();
    c.obs_dim = env.obs_dim();
    c.state_dim = env.state_dim();
    c.action_dim = 0;
    c.n_actions = env.n_actions();
  }
  /// Greedy (masked argmax) actions, exactly one episode per copy; lost = SmaxLost.
  template <class Policy>
  static remarl::EvalReport evaluate(Smax& env, Policy& policy, std::int64_t episodes, std::uint64_t seed) {
    return remarl::evaluate_episodes(env, policy, episodes, seed, remarl_examples::SmaxLost{});
  }
  /// One greedy episode on a single copy that keeps its final frame (tools/render_smax.py).
  template <class Policy>
  static void record(const std::string& map, Policy& policy, const std::filesystem::path& file, std::uint64_t seed) {
    remarl_examples::write_smax_episode(map, policy, file, seed);
  }
};

namespace {
struct Registrar {
  Registrar() { register_offpolicy<Smax>(Registry::global(), remarl_examples::SmaxEnvFactory::family()); }
};
const Registrar registrar;
}  // namespace

}  // namespace remarl_train
