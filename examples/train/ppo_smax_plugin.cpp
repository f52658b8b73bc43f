// remarl-train plug-in: MAPPO, ReMAPPO, IPPO (Recursion<K, PpoLearner>), HAPPO (Recursion<K, HappoLearner>) and
// POLA (Recursion<K, PolaLearner>) on the SMAX env family.
// SPDX-License-Identifier: MIT
#include <filesystem>
#include <memory>
#include <string>

#include "../common/smax_env.hpp"
#include "../common/smax_replay.hpp"
#include "ppo_session.hpp"

namespace remarl_train {

using remarl_examples::SmaxEnvFactory;

/// SMAX for the PPO session: copies of a map, greedy evaluation scored with SmaxLost, replays
/// in tools/render_smax.py's format.
template <>
struct PpoEnvTraits<remarl::envs::Smax> {
  static std::unique_ptr<remarl::envs::Smax> make(const std::string& map, remarl::Index copies,
                                                  remarl::Index first_copy, std::uint64_t seed,
                                                  remarl::ThreadPool* pool) {
    remarl::envs::SmaxOptions options;
    options.first_copy = first_copy;
    return SmaxEnvFactory::make({.task = map, .copies = copies, .options = options, .seed = seed, .pool = pool});
  }
  // Greedy decentralised actions on separate copies, exactly one episode per copy
  // (remarl::evaluate_episodes). A lost episode: no ally alive and an enemy alive at its end.
  template <class Policy>
  static remarl::EvalReport evaluate(remarl::envs::Smax& env, Policy& policy, std::int64_t episodes,
                                     std::uint64_t seed) {
    return remarl::evaluate_episodes(env, policy, episodes, seed, remarl_examples::SmaxLost{});
  }
  // One greedy episode on a single copy that keeps its final frame, one JSON Lines frame per step.
  template <class Policy>
  static void record(const std::string& map, Policy& policy, const std::filesystem::path& file, std::uint64_t seed) {
    remarl_examples::write_smax_episode(map, policy, file, seed);
  }
};

namespace {

template <class Inner>
using PpoSmaxSession = PpoSession<Inner, remarl::envs::Smax>;

struct Registrar {
  Registrar() {
    Registry& reg = Registry::global();
    reg.add_algorithm(
        {"mappo", "MAPPO: PPO with a centralised critic V(s) (paper eq. 5)", 1, 1, 1, ppo_settings(), {}, true, true});
    reg.add_algorithm({"remappo", "ReMAPPO: K levels of recursive reasoning over MAPPO (paper eq. 8)", 2, 1, 16,
                       ppo_settings(), {}, true, true});
    reg.add_algorithm({"ippo", "IPPO: PPO with per-agent critics V(o_i); K >= 2 recurses", 1, 1, 16, ppo_settings(),
                       {}, true, true});
    reg.add_algorithm({"happo",
                       "HAPPO (Kuba et al. 2022): per-agent actors updated in a random sequence, each weighted by the "
                       "already-updated agents' ratios; K >= 2 recurses (docs/algorithms/happo.md)",
                       1, 1, 16, ppo_settings(), {}});
    std::vector<SettingSpec> pola = ppo_settings();
    const std::string g = "pola";
    pola.push_back(make_spec("lr_in", Kind::kFloat, 0.5,
                             "POLA: step size of the others' lookahead (one plain gradient step on the team surrogate)",
                             {}, 0, 100, g));
    pola.push_back(make_spec("beta_out", Kind::kFloat, 2.0,
                             "POLA: weight of the outer KL(pre-update policy || policy) penalty", {}, 0, 1e6, g));
    pola.push_back(make_spec("jvp_step", Kind::kFloat, 1e-2,
                             "POLA: parameter-space length of the central differences for the lookahead's "
                             "Jacobian- and Hessian-vector products", {}, 1e-9, 10, g));
    pola.push_back(make_spec("inner_steps", Kind::kInt, std::int64_t{1},
                             "POLA: the others' lookahead steps (each further step costs 3 gradient passes of "
                             "every other agent)", {}, 1, 64, g));
    pola.push_back(make_spec("beta_in", Kind::kFloat, 0.1,
                             "POLA: weight of the others' inner KL(pre-update policy || policy) penalty (enters "
                             "from the second inner step on)", {}, 0, 1e6, g));
    reg.add_algorithm({"pola",
                       "POLA-PG (Zhao et al. 2022), outer POLA with advantage estimation: per-agent actors, each "
                       "shaped against the others' one-step lookahead (docs/algorithms/pola.md)",
                       1, 1, 16, pola, {}});
    reg.add_family(SmaxEnvFactory::family());
    using remarl::HappoLearner;
    using remarl::PolaLearner;
    using remarl::PpoLearner;
    using remarl::RecurrentPpoLearner;
    // --recurrent true picks the recurrent actor (the harness rejects it for the other algorithms).
    const auto ppo_session = [](const SessionRequest& r, bool ippo) -> std::unique_ptr<remarl::TrainingSession> {
      if (r.settings.get_bool("recurrent"))
        return std::make_unique<PpoSmaxSession<RecurrentPpoLearner>>(r.settings, r.task, r.seed, r.threads, ippo,
                                                                     r.comm);
      return std::make_unique<PpoSmaxSession<PpoLearner>>(r.settings, r.task, r.seed, r.threads, ippo, r.comm);
    };
    for (const char* algo : {"mappo", "remappo"})
      reg.add_factory(algo, "smax", [ppo_session](const SessionRequest& r) { return ppo_session(r, false); });
    reg.add_factory("ippo", "smax", [ppo_session](const SessionRequest& r) { return ppo_session(r, true); });
    reg.add_factory("happo", "smax", [](const SessionRequest& r) -> std::unique_ptr<remarl::TrainingSession> {
      return std::make_unique<PpoSmaxSession<HappoLearner>>(r.settings, r.task, r.seed, r.threads, false, r.comm);
    });
    reg.add_factory("pola", "smax", [](const SessionRequest& r) -> std::unique_ptr<remarl::TrainingSession> {
      return std::make_unique<PpoSmaxSession<PolaLearner>>(r.settings, r.task, r.seed, r.threads, false, r.comm);
    });
  }
};
const Registrar registrar;

}  // namespace
}  // namespace remarl_train
