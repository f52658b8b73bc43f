// Statistical checks of envs/smax over 2000 episodes (label learning: Release CI only).
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cstdio>

#include "remarl/core/parallel.hpp"
#include "remarl/envs/smax.hpp"

using remarl::Index;
using remarl::VectorI;
using namespace remarl::envs;

namespace {

struct Outcomes {
  long wins = 0, losses = 0, draws = 0, timeouts = 0;
  double length = 0.0;
  [[nodiscard]] long episodes() const { return wins + losses + draws + timeouts; }
};

/// Plays `episodes` episodes; allies are the heuristic (`heuristic_allies`) or uniformly random
/// over their masks; enemies are the environment's heuristic.
Outcomes play(const char* map, long episodes, bool heuristic_allies, std::uint64_t seed) {
  remarl::ThreadPool pool(2);
  Smax env(map, 64, {}, &pool);
  env.reset(seed);
  remarl::Rng rng(seed + 1);
  VectorI a(env.num_envs() * env.num_agents());
  std::vector<long> len(64, 0);
  Outcomes out;
  while (out.episodes() < episodes) {
    if (heuristic_allies) {
      env.heuristic_actions(SmaxTeam::kAllies, a);
    } else {
      const auto& m = env.action_masks();
      for (Index col = 0; col < m.cols(); ++col) {
        int count = 0;
        for (Index k = 0; k < m.rows(); ++k) count += m(k, col);
        int pick = static_cast<int>(rng.below(static_cast<std::uint64_t>(count)));
        for (Index k = 0; k < m.rows(); ++k)
          if (m(k, col) && pick-- == 0) {
            a[col] = static_cast<int>(k);
            break;
          }
      }
    }
    env.step(a);
    for (Index e = 0; e < 64 && out.episodes() < episodes; ++e) {
      ++len[static_cast<std::size_t>(e)];
      if (!(env.terminated()[e] || env.truncated()[e])) continue;
      bool enemy_alive = false;
      for (Index u = env.n_allies(); u < env.n_units(); ++u)
        enemy_alive = enemy_alive || env.final_state()(10 * u, e) > 0.0f;  // health of unit u
      if (env.success()[e]) ++out.wins;
      else if (env.truncated()[e]) ++out.timeouts;
      else if (enemy_alive) ++out.losses;
      else ++out.draws;
      out.length += static_cast<double>(len[static_cast<std::size_t>(e)]);
      len[static_cast<std::size_t>(e)] = 0;
    }
  }
  out.length /= static_cast<double>(out.episodes());
  return out;
}

}  // namespace

TEST_CASE("smax heuristic against itself on mirrored maps wins half of the decided games", "[learning][env][smax]") {
  // The maps and the heuristic are symmetric under x -> W - x (teams swap), so the win share of
  // decided games is 1/2; over ~2000 decided games its standard deviation is about 0.011, and
  // the tolerance 0.07 is generous.
  for (const char* map : {"3m", "8m"}) {
    const Outcomes o = play(map, 2000, true, 2026);
    const double share = static_cast<double>(o.wins) / static_cast<double>(o.wins + o.losses);
    std::fprintf(stderr, "smax %s heuristic vs heuristic: %ld wins, %ld losses, %ld draws, %ld timeouts, "
                 "win share of decided %.3f, mean length %.1f\n", map, o.wins, o.losses, o.draws, o.timeouts,
                 share, o.length);
    INFO(map << ": wins " << o.wins << " losses " << o.losses);
    CHECK(o.wins + o.losses > 1000);
    CHECK(share > 0.43);
    CHECK(share < 0.57);
  }
}

TEST_CASE("smax random allies win under 5 percent of 3m games against the heuristic", "[learning][env][smax]") {
  const Outcomes o = play("3m", 2000, false, 7);
  const double rate = static_cast<double>(o.wins) / static_cast<double>(o.episodes());
  std::fprintf(stderr, "smax 3m random allies: win rate %.4f (%ld of %ld), mean length %.1f\n", rate, o.wins,
               o.episodes(), o.length);
  CHECK(rate < 0.05);
}
