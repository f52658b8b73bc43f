// examples/common/smax_replay.hpp — one SMAX frame as the JSON object tools/render_smax.py reads.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_COMMON_SMAX_REPLAY_HPP
#define REMARL_EXAMPLES_COMMON_SMAX_REPLAY_HPP

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "remarl/envs/smax.hpp"

namespace remarl_examples {

/// Copy 0 of `env` as one replay frame (one JSON Lines record): positions, health, types, teams
/// and, after step 0, the shots fired during the step and the step's outcome. Shared by
/// `remarl-env smax:MAP --record` (a random policy) and `remarl-train --play DIR --record` (a
/// trained one), so both write what tools/render_smax.py reads.
inline nlohmann::json smax_frame(const remarl::envs::Smax& env, const std::string& map, long step) {
  using remarl::Index;
  nlohmann::json units = nlohmann::json::array();
  for (Index u = 0; u < env.n_units(); ++u) {
    const auto s = env.unit(0, u);
    const auto& t = remarl::envs::kSmaxUnitTypes[static_cast<std::size_t>(s.type)];
    units.push_back({{"id", u},
                     {"team", u < env.n_allies() ? 0 : 1},
                     {"type", s.type},
                     {"type_name", std::string(t.name)},
                     {"x", s.x},
                     {"y", s.y},
                     {"health", std::max(s.health, 0.0f)},
                     {"max_health", t.health},
                     {"radius", t.radius},
                     {"attack_range", t.attack_range},
                     {"cooldown", s.cooldown}});
  }
  nlohmann::json attacks = nlohmann::json::array();
  if (step > 0)
    for (Index u = 0; u < env.n_units(); ++u)
      if (const int t = env.fired_target(0, u); t >= 0) attacks.push_back({{"from", u}, {"to", t}});
  nlohmann::json j{{"step", step},
                   {"map", map},
                   {"width", env.scenario().width},
                   {"height", env.scenario().height},
                   {"n_allies", env.n_allies()},
                   {"units", units},
                   {"attacks", attacks}};
  if (step > 0) {
    j["reward"] = env.rewards()(0, 0);
    j["terminated"] = env.terminated()[0] != 0;
    j["truncated"] = env.truncated()[0] != 0;
    j["won"] = env.success()[0] != 0;
  }
  return j;
}

/// The loss test of a SMAX evaluation (remarl::evaluate_episodes): an episode is lost when at its
/// end no ally is alive and an enemy is (a timeout with both sides alive is a draw). Reads the
/// final state: unit u's health fraction is row 10·u (layout in envs/smax/smax.hpp).
struct SmaxLost {
  bool operator()(const remarl::envs::Smax& env, remarl::Index e, bool /*won*/) const {
    const remarl::Index na = env.n_allies(), n = env.n_units();
    bool allies_alive = false, enemies_alive = false;
    for (remarl::Index u = 0; u < n; ++u) (u < na ? allies_alive : enemies_alive) |= env.final_state()(10 * u, e) > 0;
    return !allies_alive && enemies_alive;
  }
};

/// Plays one greedy episode of `policy` (`act_greedy(obs, masks, actions)`) on a single copy of
/// `map` that keeps its final frame, from a reset with `seed`, and writes one frame per step to
/// `file` (tools/render_smax.py). Shared by the PPO and off-policy plug-ins of remarl-train.
template <class Policy>
void write_smax_episode(const std::string& map, Policy& policy, const std::filesystem::path& file, std::uint64_t seed) {
  remarl::envs::SmaxOptions so;
  so.auto_reset = false;
  remarl::envs::Smax env(map, 1, so);
  env.reset(seed);
  if constexpr (requires { policy.reset_memory(); }) policy.reset_memory();  // a recurrent policy starts afresh
  std::ofstream out(file);
  REMARL_CHECK(out.good(), "remarl-train: cannot write the replay file '", file.string(), "'");
  remarl::VectorI actions = remarl::VectorI::Zero(env.num_agents());
  out << smax_frame(env, map, 0).dump() << '\n';
  for (long step = 1; !(env.terminated()[0] || env.truncated()[0]); ++step) {
    policy.act_greedy(env.observations(), env.action_masks(), actions);
    env.step(actions);
    out << smax_frame(env, map, step).dump() << '\n';
  }
  REMARL_CHECK(out.good(), "remarl-train: writing the replay file '", file.string(), "' failed");
}

}  // namespace remarl_examples

#endif  // REMARL_EXAMPLES_COMMON_SMAX_REPLAY_HPP
