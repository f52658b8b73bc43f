// Tests of envs/smax as a batched environment: the concept, determinism across threads, no
// allocation per step, auto-reset outputs, SMACv2 spawns, episode returns.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <set>
#include <vector>

#include "alloc_counter.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/envs/smax.hpp"
#include "remarl/envs/state_with_observations.hpp"

using remarl::Index;
using remarl::VectorI;
using namespace remarl::envs;

static_assert(remarl::DiscreteMultiAgentEnv<Smax>, "Smax must model remarl::DiscreteMultiAgentEnv");
static_assert(!remarl::ContinuousMultiAgentEnv<Smax>);

namespace {

/// Uniform random available action per agent column (what a random masked policy does).
void random_masked(const Smax& env, remarl::Rng& rng, VectorI& out) {
  const auto& m = env.action_masks();
  for (Index col = 0; col < m.cols(); ++col) {
    int count = 0;
    for (Index a = 0; a < m.rows(); ++a) count += m(a, col);
    int pick = static_cast<int>(rng.below(static_cast<std::uint64_t>(count)));
    for (Index a = 0; a < m.rows(); ++a)
      if (m(a, col) && pick-- == 0) {
        out[col] = static_cast<int>(a);
        break;
      }
  }
}

}  // namespace

TEST_CASE("smax 1 and 2 threads give bit-identical trajectories", "[unit][env][smax]") {
  for (const char* map : {"3m", "smacv2_10_units", "3s5z_vs_3s6z"}) {
    INFO(map);
    remarl::ThreadPool pool(2);
    Smax serial(map, 7, {}, nullptr);
    Smax threaded(map, 7, {}, &pool);
    serial.reset(11);
    threaded.reset(11);
    remarl::Rng rng(5);
    VectorI a(serial.num_envs() * serial.num_agents());
    long ended = 0;
    for (int t = 0; t < 250; ++t) {
      random_masked(serial, rng, a);
      serial.step(a);
      threaded.step(a);
      REQUIRE(serial.observations() == threaded.observations());
      REQUIRE(serial.state() == threaded.state());
      REQUIRE(serial.rewards() == threaded.rewards());
      REQUIRE(serial.action_masks() == threaded.action_masks());
      REQUIRE(serial.terminated() == threaded.terminated());
      REQUIRE(serial.truncated() == threaded.truncated());
      REQUIRE(serial.success() == threaded.success());
      REQUIRE(serial.agent_active() == threaded.agent_active());
      for (Index e = 0; e < serial.num_envs(); ++e)
        if (serial.terminated()[e] || serial.truncated()[e]) {
          ++ended;
          REQUIRE(serial.final_state().col(e) == threaded.final_state().col(e));
        }
    }
    CHECK(ended > 7);  // auto-resets happened
  }
}

TEST_CASE("smax the same seed gives the same episodes and copy e depends only on seed and e", "[unit][env][smax]") {
  Smax a("2s3z", 4), b("2s3z", 9);
  a.reset(77);
  b.reset(77);
  // Copy 2 of a 4-copy batch equals copy 2 of a 9-copy batch.
  for (Index u = 0; u < a.n_units(); ++u) {
    CHECK(a.unit(2, u).x == b.unit(2, u).x);
    CHECK(a.unit(2, u).y == b.unit(2, u).y);
  }
  CHECK(a.unit(1, 0).x != a.unit(2, 0).x);
}

TEST_CASE("smax step allocates nothing after warm-up", "[unit][env][smax][no-malloc]") {
  remarl::ThreadPool pool(2);
  for (remarl::ThreadPool* p : {static_cast<remarl::ThreadPool*>(nullptr), &pool}) {
    Smax env("smacv2_5_units", 16, {}, p);
    env.reset(1);
    remarl::Rng rng(2);
    VectorI a(env.num_envs() * env.num_agents()), h;
    random_masked(env, rng, a);
    env.step(a);
    env.heuristic_actions(SmaxTeam::kAllies, h);  // sizes h once
    remarl_test::AllocationScope scope;
    for (int t = 0; t < 300; ++t) {  // several auto-resets included
      random_masked(env, rng, a);
      env.step(a);
      env.heuristic_actions(SmaxTeam::kAllies, h);
    }
    CHECK(scope.count() == 0);
  }
}

TEST_CASE("smax final observations and state are the last ones before the automatic reset", "[unit][env][smax]") {
  SmaxOptions keep;
  keep.auto_reset = false;
  Smax automatic("3m", 3), manual("3m", 3, keep);
  automatic.reset(9);
  manual.reset(9);
  remarl::Rng rng(4);
  VectorI a(9);
  int checked = 0;
  for (int t = 0; t < 200 && checked < 3; ++t) {
    random_masked(automatic, rng, a);
    automatic.step(a);
    manual.step(a);
    for (Index e = 0; e < 3; ++e) {
      if (!(automatic.terminated()[e] || automatic.truncated()[e])) continue;
      CHECK(automatic.final_state().col(e) == manual.state().col(e));
      CHECK(automatic.final_observations().middleCols(e * 3, 3) == manual.observations().middleCols(e * 3, 3));
      CHECK(automatic.episode_step(e) == 0);
      CHECK(automatic.agent_active().segment(e * 3, 3).cast<int>().sum() == 3);  // fresh episode
      ++checked;
      break;
    }
    if (checked) break;  // the two envs diverge after the first reset (different streams use)
  }
  CHECK(checked == 1);
}

TEST_CASE("smax bad actions are rejected once per call with a clear message", "[unit][env][smax]") {
  Smax env("3m", 2);
  CHECK_THROWS_WITH(env.step(VectorI::Constant(5, 4)),
                    Catch::Contains("actions has 5 entries, expected num_envs * 3 = 6"));
  VectorI a = VectorI::Constant(6, 4);
  a[4] = 8;
  CHECK_THROWS_WITH(env.step(a), Catch::Contains("actions[4] = 8 is not an action (expected 0..7"));
  CHECK_THROWS_AS(Smax("3m", 0), remarl::Error);
  SmaxOptions bad;
  bad.ticks_per_step = 0;
  CHECK_THROWS_AS(Smax("3m", 1, bad), remarl::Error);
}

TEST_CASE("smax SMACv2 spawns are reflect or surround with enemy i typed like ally i and reproducible", "[unit][env][smax]") {
  const Index copies = 64;
  Smax env("smacv2_10_units", copies), again("smacv2_10_units", copies);
  env.reset(123);
  again.reset(123);
  int reflect = 0, surround = 0;
  std::set<int> types;
  const float w = 32.0f, h = 32.0f;
  for (Index e = 0; e < copies; ++e) {
    int mirrored = 0, ally_centre = 0, enemy_centre = 0;
    for (Index k = 0; k < 10; ++k) {
      const SmaxUnit al = env.unit(e, k), en = env.unit(e, 10 + k);
      CHECK(al.type == en.type);
      types.insert(al.type);
      CHECK(al.x == again.unit(e, k).x);  // same seed, same spawn
      CHECK(en.y == again.unit(e, 10 + k).y);
      // Reflect: enemy k at (W - x_k, y_k) (up to the spawn push, which is mirror-symmetric
      // except for pairs across the middle line).
      if (std::abs(en.x - (w - al.x)) < 1e-4f && std::abs(en.y - al.y) < 1e-4f) ++mirrored;
      // Surround: the inside team within (W/2, H/2) + [-2, 2]^2 (plus the spawn push, at most 1 here).
      if (std::abs(al.x - w / 2) < 3.0f && std::abs(al.y - h / 2) < 3.0f) ++ally_centre;
      if (std::abs(en.x - w / 2) < 3.0f && std::abs(en.y - h / 2) < 3.0f) ++enemy_centre;
    }
    const bool is_reflect = mirrored >= 8;
    const bool is_surround = ally_centre == 10 || enemy_centre == 10;
    INFO("copy " << e << " mirrored " << mirrored << " centre " << ally_centre << "/" << enemy_centre);
    CHECK((is_reflect || is_surround));
    reflect += is_reflect;
    surround += is_surround && !is_reflect;
  }
  // 64 copies, each layout with probability 1/2: 32 +- 4 (sd); far tails excluded.
  CHECK(reflect > 14);
  CHECK(surround > 14);
  CHECK(types.size() >= 5);  // 640 uniform draws over 6 types
  // A different seed spawns differently.
  again.reset(124);
  CHECK(env.unit(0, 0).x != again.unit(0, 0).x);
}

TEST_CASE("smax episode returns lie in 0..2 and equal 1 + damage fraction = 2 on a win", "[unit][env][smax]") {
  // Heuristic allies against the heuristic enemy win about half of 3m games, so both kinds occur.
  Smax env("3m", 32);
  env.reset(2024);
  VectorI a;
  std::vector<double> ret(32, 0.0);
  int wins = 0, others = 0;
  for (int t = 0; t < 400; ++t) {
    env.heuristic_actions(SmaxTeam::kAllies, a);
    env.step(a);
    for (Index e = 0; e < 32; ++e) {
      ret[static_cast<std::size_t>(e)] += env.rewards()(0, e);
      for (Index i = 1; i < 3; ++i) REQUIRE(env.rewards()(i, e) == env.rewards()(0, e));
      if (!(env.terminated()[e] || env.truncated()[e])) continue;
      const double r = ret[static_cast<std::size_t>(e)];
      CHECK(r >= 0.0);
      CHECK(r <= 2.0 + 1e-5);
      if (env.success()[e]) {
        ++wins;
        CHECK(r == Approx(2.0).margin(1e-5));  // all 3 enemies from full HP: damage fraction 1
      } else {
        ++others;
        CHECK(r <= 1.0 + 1e-5);
      }
      ret[static_cast<std::size_t>(e)] = 0.0;
    }
  }
  CHECK(wins > 10);
  CHECK(others > 10);
}

TEST_CASE("smax observation slots follow sight and health over random play", "[unit][env][smax]") {
  // Independent recomputation from unit(): slot j of ally i is zero iff i or j is dead or
  // dist >= sight(i); otherwise feature 0 = health_j / max HP_j and 1-2 = offset / sight(i).
  Smax env("3s5z_vs_3s6z", 4);
  env.reset(31);
  remarl::Rng rng(6);
  VectorI a(env.num_envs() * env.num_agents());
  long visible = 0, hidden = 0;
  for (int t = 0; t < 150; ++t) {
    random_masked(env, rng, a);
    env.step(a);
    for (Index e = 0; e < env.num_envs(); ++e)
      for (Index i = 0; i < env.num_agents(); ++i) {
        const SmaxUnit me = env.unit(e, i);
        const float sight = kSmaxUnitTypes[static_cast<std::size_t>(me.type)].sight_range;
        const auto o = env.observations().col(e * env.num_agents() + i);
        Index slot = 0;
        for (Index j = 0; j < env.n_units(); ++j) {
          if (j == i) continue;
          const SmaxUnit u = env.unit(e, j);
          const float dx = u.x - me.x, dy = u.y - me.y;
          const bool seen = me.health > 0 && u.health > 0 && dx * dx + dy * dy < sight * sight;
          float mag = 0.0f;
          for (Index f = 0; f < 13; ++f) mag += std::abs(o[13 * slot + f]);
          if (seen) {
            ++visible;
            REQUIRE(o[13 * slot] == Approx(u.health / kSmaxUnitTypes[static_cast<std::size_t>(u.type)].health));
            REQUIRE(o[13 * slot + 1] == Approx(dx / sight).margin(1e-6));
            REQUIRE(o[13 * slot + 2] == Approx(dy / sight).margin(1e-6));
          } else {
            ++hidden;
            REQUIRE(mag == 0.0f);
          }
          ++slot;
        }
      }
  }
  CHECK(visible > 1000);
  CHECK(hidden > 1000);
}

static_assert(remarl::DiscreteMultiAgentEnv<remarl::StateWithObservations<Smax>>,
              "StateWithObservations<Smax> must stay a DiscreteMultiAgentEnv");

TEST_CASE("StateWithObservations appends every agent's observation to the state, also at episode ends",
          "[unit][env][smax]") {
  // Reference: the unwrapped env stepped identically alongside; the wrapped state must be
  // [state_e ; o_e0 ; o_e1 ; o_e2] element by element, and at an episode end the final state
  // must be built from the final state and final observations.
  Smax plain("3m", 4), inner("3m", 4);
  remarl::StateWithObservations env(inner);
  const Index S = plain.state_dim(), O = plain.obs_dim(), N = plain.num_agents();
  REQUIRE(env.state_dim() == S + N * O);
  REQUIRE(env.state_dim() == 72 + 3 * 75);
  plain.reset(9);
  env.reset(9);
  remarl::Rng rng(4);
  VectorI a = VectorI::Zero(4 * N);
  int ended = 0;
  auto check = [&](const remarl::Matrix& got, const remarl::Matrix& state, const remarl::Matrix& obs, Index e) {
    for (Index r = 0; r < S; ++r) REQUIRE(got(r, e) == state(r, e));
    for (Index i = 0; i < N; ++i)
      for (Index r = 0; r < O; ++r) REQUIRE(got(S + i * O + r, e) == obs(r, e * N + i));
  };
  for (int t = 0; t < 300; ++t) {
    for (Index e = 0; e < 4; ++e) check(env.state(), plain.state(), plain.observations(), e);
    random_masked(plain, rng, a);
    plain.step(a);
    env.step(a);
    for (Index e = 0; e < 4; ++e)
      if (plain.terminated()(e) || plain.truncated()(e)) {
        check(env.final_state(), plain.final_state(), plain.final_observations(), e);
        ++ended;
      }
  }
  CHECK(ended > 10);  // episode ends were exercised
  CHECK(&env.observations() == &inner.observations());
  CHECK(env.n_actions() == plain.n_actions());
}
