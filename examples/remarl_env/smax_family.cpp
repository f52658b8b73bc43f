// remarl-env, SMAX family: `smax:MAP --info | --random-episodes N | --record FILE`.
// SPDX-License-Identifier: MIT
#include <nlohmann/json.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "../common/smax_env.hpp"
#include "../common/smax_replay.hpp"
#include "family.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"

namespace remarl_env {
namespace {

using remarl::Index;
using remarl::envs::Smax;
using remarl_examples::SmaxEnvFactory;

/// Uniformly random available action per agent column.
void random_masked(const Smax& env, remarl::Rng& rng, remarl::VectorI& out) {
  const auto& m = env.action_masks();
  for (Index col = 0; col < m.cols(); ++col) {
    const std::uint8_t* mask = m.data() + col * m.rows();
    int count = 0;
    for (Index a = 0; a < m.rows(); ++a) count += mask[a];
    int pick = static_cast<int>(rng.below(static_cast<std::uint64_t>(count)));
    Index a = 0;
    for (;; ++a)
      if (mask[a] && pick-- == 0) break;
    out[col] = static_cast<int>(a);
  }
}

int info(const std::string& map) {
  const auto env_ptr = SmaxEnvFactory::make({.task = map, .copies = 1});
  const Smax& env = *env_ptr;
  nlohmann::json j{{"n_agents", env.num_agents()},
                   {"obs_dim", env.obs_dim()},
                   {"state_dim", env.state_dim()},
                   {"n_actions", env.n_actions()},
                   {"n_enemies", env.n_enemies()}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

/// Plays `episodes` episodes of a uniformly random masked ally policy against the heuristic;
/// counts the first `episodes` that end, in (step, copy) order, so the result depends only on
/// the seed and num_envs (not on the thread count).
int random_episodes(const std::string& map, const Options& opt) {
  std::unique_ptr<remarl::ThreadPool> pool;
  if (opt.threads > 1) pool = std::make_unique<remarl::ThreadPool>(opt.threads);
  const auto env_ptr = SmaxEnvFactory::make({.task = map, .copies = opt.num_envs, .seed = opt.seed, .pool = pool.get()});
  Smax& env = *env_ptr;
  remarl::Rng rng = remarl::Rng::stream(opt.seed, 0xAC7105);
  remarl::VectorI actions(env.num_envs() * env.num_agents());
  long done = 0, wins = 0, draws = 0, losses = 0, timeouts = 0;
  double length_sum = 0.0;
  std::vector<long> length(static_cast<std::size_t>(env.num_envs()), 0);
  const Index na = env.n_allies(), n = env.n_units();
  while (done < opt.random_episodes) {
    random_masked(env, rng, actions);
    env.step(actions);
    for (Index e = 0; e < env.num_envs() && done < opt.random_episodes; ++e) {
      long& len = length[static_cast<std::size_t>(e)];
      ++len;
      if (!(env.terminated()[e] || env.truncated()[e])) continue;
      // Health of each unit is entry 10·u of the final state (0 when dead).
      bool enemy_alive = false;
      for (Index u = na; u < n; ++u) enemy_alive = enemy_alive || env.final_state()(10 * u, e) > 0.0f;
      if (env.success()[e]) {
        ++wins;
      } else if (env.truncated()[e]) {
        ++timeouts;
      } else if (!enemy_alive) {
        ++draws;  // both teams wiped out on the same tick
      } else {
        ++losses;
      }
      length_sum += static_cast<double>(len);
      len = 0;
      ++done;
    }
  }
  const double d = static_cast<double>(done);
  nlohmann::json j{{"map", map},
                   {"episodes", done},
                   {"seed", opt.seed},
                   {"win_rate", static_cast<double>(wins) / d},
                   {"draw_rate", static_cast<double>(draws) / d},
                   {"loss_rate", static_cast<double>(losses) / d},
                   {"timeout_rate", static_cast<double>(timeouts) / d},
                   {"mean_episode_length", length_sum / d}};
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

/// Records one random episode: one JSON object per line, the reset state first, then one per
/// env step (positions, health, types, teams, the shots fired during that step).
int record(const std::string& map, const Options& opt) {
  remarl::envs::SmaxOptions so;
  so.auto_reset = false;  // keep the final frame
  const auto env_ptr = SmaxEnvFactory::make({.task = map, .copies = 1, .options = so, .seed = opt.seed});
  Smax& env = *env_ptr;
  remarl::Rng rng = remarl::Rng::stream(opt.seed, 0xAC7105);
  remarl::VectorI actions(env.num_agents());
  std::ofstream out(opt.record);
  if (!out) {
    std::fprintf(stderr, "remarl-env: cannot write '%s': %s\n", opt.record.c_str(), std::strerror(errno));
    return 2;
  }
  out << remarl_examples::smax_frame(env, map, 0).dump() << '\n';
  long step = 0;
  for (;;) {
    random_masked(env, rng, actions);
    env.step(actions);
    ++step;
    out << remarl_examples::smax_frame(env, map, step).dump() << '\n';
    if (env.terminated()[0] || env.truncated()[0]) break;
  }
  out.flush();
  if (!out) {  // e.g. a full disk or a file-size limit
    std::fprintf(stderr, "remarl-env: cannot write '%s': %s\n", opt.record.c_str(), std::strerror(errno));
    return 2;
  }
  std::fprintf(stderr, "remarl-env: recorded %ld steps of smax:%s to %s (%s)\n", step, map.c_str(),
               opt.record.c_str(),
               env.success()[0] ? "won" : (env.truncated()[0] ? "time out" : "lost or draw"));
  return 0;
}

int run(const std::string& map, const Options& opt) {
  int rc = 0;
  if (opt.info) rc = info(map);
  if (rc == 0 && opt.random_episodes > 0) rc = random_episodes(map, opt);
  if (rc == 0 && !opt.record.empty()) rc = record(map, opt);
  return rc;
}

}  // namespace

Family smax_family() { return {SmaxEnvFactory::family(), &run}; }

}  // namespace remarl_env
