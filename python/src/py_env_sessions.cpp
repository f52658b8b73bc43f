// python/src/py_env_sessions.cpp — remarl-train's sessions on an environment written in Python:
// the PPO family (MAPPO, ReMAPPO, IPPO) on a discrete PyEnv, the off-policy family (FACMAC,
// ReFACMAC, MADDPG, ReMADDPG) on a continuous one; the env family "python" (docs/python.md#your-own-environment).
// SPDX-License-Identifier: MIT
#include <filesystem>
#include <memory>
#include <string>

#include "py_env_family.hpp"
#include "train/offpolicy_session.hpp"
#include "train/ppo_session.hpp"

namespace remarl_train {

using remarl_python::PyEnv;
using remarl_python::current_py_env;

namespace {
/// The run's Python env (set while remarl.train, resume or load_policy build the session).
const remarl_python::PyEnvSource& source() {
  const remarl_python::PyEnvSource* s = current_py_env();
  REMARL_CHECK(s != nullptr, "remarl: an env 'python:...' needs its Python object: remarl.train(config, env=...) or "
               "remarl.resume(run_dir, env=...); remarl-train cannot run it");
  return *s;
}
[[noreturn]] inline void no_replay() {
  remarl::detail::fail("remarl: recording an episode is not available for an env written in Python; step it with "
                       "remarl.load_policy(run_dir).act in Python instead");
}
}  // namespace

template <>
struct PpoEnvTraits<PyEnv<true>> {
  static std::unique_ptr<PyEnv<true>> make(const std::string&, remarl::Index, remarl::Index, std::uint64_t,
                                           remarl::ThreadPool*) {
    return std::make_unique<PyEnv<true>>(source().train, source().train_env);
  }
  static std::unique_ptr<PyEnv<true>> make_eval(const std::string&, remarl::Index) {
    return std::make_unique<PyEnv<true>>(source().eval, source().eval_env);
  }
  template <class Policy>
  static remarl::EvalReport evaluate(PyEnv<true>& env, Policy& policy, std::int64_t episodes, std::uint64_t seed) {
    return remarl::evaluate_episodes(env, policy, episodes, seed);
  }
  template <class Policy>
  static void record(const std::string&, Policy&, const std::filesystem::path&, std::uint64_t) {
    no_replay();
  }
};

template <>
struct OffPolicyEnvTraits<PyEnv<false>> {
  static std::unique_ptr<PyEnv<false>> make(const std::string&, remarl::Index, remarl::ThreadPool*,
                                            remarl::Index = 0) {
    return std::make_unique<PyEnv<false>>(source().train, source().train_env);
  }
  static std::unique_ptr<PyEnv<false>> make_eval(const std::string&, remarl::Index) {
    return std::make_unique<PyEnv<false>>(source().eval, source().eval_env);
  }
  static void sizes(const PyEnv<false>& env, remarl::OffPolicyConfig& c) {
    c.num_agents = env.num_agents();
    c.obs_dim = env.obs_dim();
    c.state_dim = env.state_dim();
    c.action_dim = env.action_dim();
    c.n_actions = 0;
  }
  template <class Policy>
  static remarl::EvalReport evaluate(PyEnv<false>& env, Policy& policy, std::int64_t episodes, std::uint64_t seed) {
    return remarl::evaluate_episodes(env, policy, episodes, seed);
  }
  template <class Policy>
  static void record(const std::string&, Policy&, const std::filesystem::path&, std::uint64_t) {
    no_replay();
  }
};

}  // namespace remarl_train

namespace remarl_python {

namespace {
/// Checks what a session on a Python env cannot take: another action kind than the algorithm's,
/// a recurrent actor, several ranks, num_envs other than the env's.
void check_request(const remarl_train::SessionRequest& r, bool discrete_algo) {
  const std::string algo = r.settings.get_string("algo");
  const PyEnvSpec& spec = remarl_train::source().train;
  if (spec.discrete != discrete_algo)
    remarl::detail::fail("remarl.train: algorithm '", algo, "' on the Python env '", spec.name, "' needs ",
                         discrete_algo ? "discrete" : "continuous", " actions, but env.discrete is ",
                         spec.discrete ? "True" : "False", "; expected ",
                         spec.discrete ? "mappo, remappo or ippo for discrete actions"
                                       : "facmac, refacmac, maddpg or remaddpg for continuous actions");
  REMARL_CHECK(!(r.settings.has("recurrent") && r.settings.get_string("recurrent") == "true"),
               "remarl.train: 'recurrent' = true is not available on a Python env; expected false");
  REMARL_CHECK(r.comm == nullptr || r.comm->size() <= 1,
               "remarl.train: a Python env runs in one process, not over ", r.comm->size(), " ranks");
  REMARL_CHECK(r.settings.get_int("num_envs") == spec.num_envs, "remarl.train: 'num_envs' = ",
               r.settings.get_int("num_envs"), " but the Python env '", spec.name, "' has num_envs = ", spec.num_envs,
               "; expected them equal (leave num_envs out of the config)");
}
}  // namespace

void add_python_family(remarl_train::Registry& reg) {
  reg.add_family({"python", "an environment written in Python (remarl.train(config, env=...))",
                  [] {
                    const PyEnvSource* s = current_py_env();
                    return s != nullptr ? std::vector<std::string>{s->train.name} : std::vector<std::string>{};
                  },
                  false});
  using remarl_train::SessionRequest;
  using Session = std::unique_ptr<remarl::TrainingSession>;
  for (const char* algo : {"mappo", "remappo", "ippo"}) {
    const bool ippo = std::string(algo) == "ippo";
    reg.add_factory(algo, "python", [ippo](const SessionRequest& r) -> Session {
      check_request(r, true);
      return std::make_unique<remarl_train::PpoSession<remarl::PpoLearner, PyEnv<true>>>(r.settings, r.task, r.seed,
                                                                                          r.threads, ippo, nullptr);
    });
  }
  for (const char* algo : {"facmac", "refacmac", "maddpg", "remaddpg"}) {
    const bool maddpg = std::string(algo).find("maddpg") != std::string::npos;
    reg.add_factory(algo, "python", [maddpg](const SessionRequest& r) -> Session {
      check_request(r, false);
      return std::make_unique<remarl_train::offpolicy_detail::OffPolicySession<PyEnv<false>>>(
          r.settings, r.task, r.seed, r.threads, maddpg, nullptr);
    });
  }
}

}  // namespace remarl_python
