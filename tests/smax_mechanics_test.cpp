// Tests of envs/smax: one mechanic per test on hand-built states, each against a hand computation.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include "remarl/envs/smax.hpp"

using remarl::Index;
using remarl::VectorI;
using namespace remarl::envs;

namespace {

/// Every unit of copy e dead except the ones placed afterwards (a clean hand-built board).
void clear_board(Smax& env, Index e = 0) {
  for (Index u = 0; u < env.n_units(); ++u) env.set_unit(e, u, {1.0f + static_cast<float>(u), 1.0f, 0.0f, 0.0f, kMarine});
}
void place(Smax& env, Index u, float x, float y, float hp, float cd = 0.0f, int type = kMarine, Index e = 0) {
  env.set_unit(e, u, {x, y, hp, cd, type});
}
VectorI constant(Index n, int a) { return VectorI::Constant(n, a); }

SmaxOptions ticks(int t) {
  SmaxOptions o;
  o.ticks_per_step = t;
  o.auto_reset = false;
  return o;
}

}  // namespace

TEST_CASE("smax sizes of every built-in map match the spec table", "[unit][env][smax]") {
  struct Row {
    const char* map;
    Index agents, obs, state, actions;
  };
  // obs = 13*(N-1)+10, state = 12*N, |A| = 5 + n_enemies (specs/smax.md §2), e.g. 3m: N = 6,
  // obs = 13*5+10 = 75, state = 72, |A| = 8; 27m_vs_30m: N = 57, obs = 13*56+10 = 738, state = 684.
  const Row rows[] = {
      {"3m", 3, 75, 72, 8},           {"8m", 8, 205, 192, 13},
      {"25m", 25, 647, 600, 30},      {"2s3z", 5, 127, 120, 10},
      {"3s5z", 8, 205, 192, 13},      {"5m_vs_6m", 5, 140, 132, 11},
      {"10m_vs_11m", 10, 270, 252, 16}, {"27m_vs_30m", 27, 738, 684, 35},
      {"3s5z_vs_3s6z", 8, 218, 204, 14}, {"3s_vs_5z", 3, 101, 96, 10},
      {"6h_vs_8z", 6, 179, 168, 13},  {"smacv2_5_units", 5, 127, 120, 10},
      {"smacv2_10_units", 10, 257, 240, 15}, {"smacv2_20_units", 20, 517, 480, 25},
  };
  for (const Row& r : rows) {
    INFO(r.map);
    Smax env(r.map, 2);
    CHECK(env.num_agents() == r.agents);
    CHECK(env.obs_dim() == r.obs);
    CHECK(env.state_dim() == r.state);
    CHECK(env.n_actions() == r.actions);
    CHECK(env.observations().rows() == r.obs);
    CHECK(env.observations().cols() == 2 * r.agents);
    CHECK(env.state().rows() == r.state);
    CHECK(env.action_masks().rows() == r.actions);
    CHECK(env.rewards().rows() == r.agents);
  }
  // The 14 maps of the table are built in.
  CHECK(smax_scenario_names().size() >= 14);
}

TEST_CASE("smax unknown map is a remarl::Error listing the known maps and registration adds one", "[unit][env][smax]") {
  try {
    Smax env("4m_vs_nothing", 1);
    FAIL("no throw");
  } catch (const remarl::Error& e) {
    const std::string msg = e.what();
    CHECK(msg.find("unknown map '4m_vs_nothing'") != std::string::npos);
    CHECK(msg.find("27m_vs_30m") != std::string::npos);
    CHECK(msg.find("smacv2_10_units") != std::string::npos);
  }
  register_smax_scenario("test_2m_vs_1M", {.ally_types = {kMarine, kMarine}, .enemy_types = {kMarauder}});
  Smax env("test_2m_vs_1M", 1);
  CHECK(env.num_agents() == 2);
  CHECK(env.n_actions() == 6);       // 5 + 1 enemy
  CHECK(env.obs_dim() == 13 * 2 + 10);
  CHECK(env.unit(0, 2).type == kMarauder);
  CHECK(env.unit(0, 2).health == 125.0f);
  CHECK_THROWS_AS(register_smax_scenario("bad", {.ally_types = {7}, .enemy_types = {0}}), remarl::Error);
}

TEST_CASE("smax a marine at distance 4 kills a stationary marine after exactly 5 shots", "[unit][env][smax]") {
  // One tick per env step, so every shot is seen. 45 HP / 9 damage = 5 shots. cd starts at 0, so
  // shot 1 is on tick 1. After a shot at tick t, cd = c = 0.61 + U(-1/16, 2/16) in [0.5475, 0.735);
  // at the start of tick t+k it is c - (k-1)/16, which is <= 0 first for k = ceil(16 c) + 1: the
  // gap is 10..13 ticks (16 c in [8.76, 11.76)).
  Smax env("3m", 1, ticks(1));
  env.reset(3);
  clear_board(env);
  place(env, 0, 10.0f, 16.0f, 45.0f);  // ally 0
  place(env, 3, 14.0f, 16.0f, 45.0f);  // enemy 0, distance 4 < range 5
  const VectorI attack = (VectorI(3) << 5, 4, 4).finished();  // ally 0 attacks enemy 0
  const VectorI enemy_stop = constant(3, 4);
  int shots = 0, tick = 0, next_expected = 1;
  while (shots < 5 && tick < 80) {
    const float before = env.unit(0, 3).health;
    env.step(attack, enemy_stop);
    ++tick;
    const float after = env.unit(0, 3).health;
    CHECK(env.unit(0, 3).x == 14.0f);  // stationary
    if (after < before) {
      ++shots;
      CHECK(before - after == 9.0f);
      CHECK(tick == next_expected);
      const float c = env.unit(0, 0).cooldown;  // fresh cooldown of this shot
      CHECK(c >= 0.61f - 1.0f / 16.0f);
      CHECK(c < 0.61f + 2.0f / 16.0f);
      const int gap = static_cast<int>(std::ceil(16.0f * c)) + 1;
      CHECK(gap >= 10);
      CHECK(gap <= 13);
      next_expected = tick + gap;
      CHECK(after == 45.0f - 9.0f * static_cast<float>(shots));
    } else {
      CHECK(tick != next_expected);
    }
    CHECK(static_cast<bool>(env.terminated()[0]) == (shots == 5));
  }
  CHECK(shots == 5);
  CHECK(env.unit(0, 3).health == 0.0f);
  CHECK(env.success()[0] == 1);
  CHECK(tick >= 1 + 4 * 10);
  CHECK(tick <= 1 + 4 * 13);
}

TEST_CASE("smax an out-of-range attack does nothing and the unit does not walk into range", "[unit][env][smax]") {
  Smax env("3m", 1, ticks(8));
  clear_board(env);
  place(env, 0, 10.0f, 16.0f, 45.0f);
  place(env, 3, 15.0f, 16.0f, 45.0f);  // distance exactly 5 = range: strict < fails
  CHECK(env.action_masks()(5, 0) == 0);
  env.step((VectorI(3) << 5, 4, 4).finished(), constant(3, 4));
  CHECK(env.unit(0, 3).health == 45.0f);
  CHECK(env.unit(0, 0).x == 10.0f);  // an attack action never moves
  CHECK(env.unit(0, 0).y == 16.0f);
  CHECK(env.unit(0, 0).cooldown == -0.5f);  // 0 - 8/16, no floor on a negative cooldown
  CHECK(env.fired_target(0, 0) == -1);
  CHECK(env.rewards()(0, 0) == 0.0f);
}

TEST_CASE("smax moving into a wall kills the unit", "[unit][env][smax]") {
  Smax env("3m", 1, ticks(1));
  clear_board(env);
  place(env, 0, 0.1f, 16.0f, 45.0f);   // -x: 0.1 - 3.15/16 = -0.096875, clamped to 0 -> x <= 0 dies
  place(env, 1, 31.9f, 16.0f, 45.0f);  // +x: 31.9 + 0.196875 > 32, clamped to 32 -> x >= W dies
  place(env, 2, 16.0f, 0.5f, 45.0f);   // -y: 0.303125, 0.10625, then -0.090625 -> dies on tick 3
  place(env, 3, 28.0f, 28.0f, 45.0f);  // an enemy far away, so the game goes on
  const VectorI moves = (VectorI(3) << 3, 1, 2).finished();
  env.step(moves, constant(3, 4));
  CHECK(env.unit(0, 0).health == 0.0f);
  CHECK(env.unit(0, 0).x == 0.0f);
  CHECK(env.unit(0, 1).health == 0.0f);
  CHECK(env.unit(0, 1).x == 32.0f);
  CHECK(env.unit(0, 2).health == 45.0f);
  CHECK(env.unit(0, 2).y == Approx(0.5 - 3.15 / 16).epsilon(1e-6));
  CHECK(env.agent_active()[0] == 0);
  CHECK(env.agent_active()[1] == 0);
  CHECK(env.agent_active()[2] == 1);
  env.step(moves, constant(3, 4));
  CHECK(env.unit(0, 2).health == 45.0f);
  env.step(moves, constant(3, 4));
  CHECK(env.unit(0, 2).health == 0.0f);
  CHECK(env.terminated()[0] == 1);  // all allies dead: a loss
  CHECK(env.success()[0] == 0);
}

TEST_CASE("smax overlapping units are pushed apart by half the penetration each", "[unit][env][smax]") {
  Smax env("3m", 4, ticks(1));
  for (Index e = 0; e < 4; ++e) {
    clear_board(env, e);
    place(env, 5, 30.0f, 30.0f, 45.0f, 0.0f, kMarine, e);  // keep an enemy alive, far away
  }
  // Copy 0: marines (r = 0.375) at distance 0.5 on x: penetration 0.75 - 0.5 = 0.25, each 0.125.
  place(env, 0, 10.0f, 16.0f, 45.0f, 0.0f, kMarine, 0);
  place(env, 1, 10.5f, 16.0f, 45.0f, 0.0f, kMarine, 0);
  // Copy 1: stalker (0.625) at (10, 10), marine at (10.3, 10.4): distance 0.5, penetration
  // 1.0 - 0.5 = 0.5, each 0.25 along (0.6, 0.8): (9.85, 9.8) and (10.45, 10.6).
  place(env, 0, 10.0f, 10.0f, 160.0f, 0.0f, kStalker, 1);
  place(env, 1, 10.3f, 10.4f, 45.0f, 0.0f, kMarine, 1);
  // Copy 2: coincident marines separate along x by 0.75 / 2 each (lower id to -x).
  place(env, 0, 20.0f, 20.0f, 45.0f, 0.0f, kMarine, 2);
  place(env, 1, 20.0f, 20.0f, 45.0f, 0.0f, kMarine, 2);
  // Copy 3: a dead unit overlapping a live one pushes nothing and is not pushed.
  place(env, 0, 20.0f, 20.0f, 45.0f, 0.0f, kMarine, 3);
  place(env, 1, 20.2f, 20.0f, 0.0f, 0.0f, kMarine, 3);
  env.step(constant(12, 4), constant(12, 4));
  CHECK(env.unit(0, 0).x == 9.875f);
  CHECK(env.unit(0, 1).x == 10.625f);
  CHECK(env.unit(0, 0).y == 16.0f);
  CHECK(env.unit(1, 0).x == Approx(9.85).epsilon(1e-5));
  CHECK(env.unit(1, 0).y == Approx(9.8).epsilon(1e-5));
  CHECK(env.unit(1, 1).x == Approx(10.45).epsilon(1e-5));
  CHECK(env.unit(1, 1).y == Approx(10.6).epsilon(1e-5));
  CHECK(env.unit(2, 0).x == 19.625f);
  CHECK(env.unit(2, 1).x == 20.375f);
  CHECK(env.unit(3, 0).x == 20.0f);
  CHECK(env.unit(3, 1).x == 20.2f);
  // Touching exactly (distance 0.75 = r1 + r2) is no overlap: a second tick moves nothing more.
  env.step(constant(12, 4), constant(12, 4));
  CHECK(env.unit(0, 0).x == 9.875f);
  CHECK(env.unit(0, 1).x == 10.625f);
}

TEST_CASE("smax masks - a dead unit may only stop and attacks need an alive target in range", "[unit][env][smax]") {
  Smax env("3m", 1, ticks(1));
  clear_board(env);
  place(env, 0, 10.0f, 16.0f, 45.0f);  // ally 0
  place(env, 2, 20.0f, 16.0f, 45.0f);  // ally 2; ally 1 stays dead
  place(env, 3, 14.0f, 16.0f, 45.0f);  // enemy 0: 4 from ally 0 (in range), 6 from ally 2
  place(env, 4, 16.0f, 16.0f, 45.0f);  // enemy 1: 6 from ally 0, 4 from ally 2
  place(env, 5, 12.0f, 16.0f, 0.0f);   // enemy 2: dead, 2 from ally 0
  const auto& m = env.action_masks();
  const int ally0[8] = {1, 1, 1, 1, 1, 1, 0, 0};
  const int ally1[8] = {0, 0, 0, 0, 1, 0, 0, 0};
  const int ally2[8] = {1, 1, 1, 1, 1, 0, 1, 0};
  for (int a = 0; a < 8; ++a) {
    INFO("action " << a);
    CHECK(m(a, 0) == ally0[a]);
    CHECK(m(a, 1) == ally1[a]);
    CHECK(m(a, 2) == ally2[a]);
  }
  CHECK(env.agent_active()[0] == 1);
  CHECK(env.agent_active()[1] == 0);
}

TEST_CASE("smax observation of a hand-built state feature by feature", "[unit][env][smax]") {
  Smax env("3m", 1, ticks(1));
  clear_board(env);
  place(env, 0, 10.0f, 16.0f, 45.0f);           // observer
  place(env, 1, 12.0f, 16.0f, 27.0f, 0.305f);   // ally 1: health 27/45 = 0.6, cd 0.305/0.61 = 0.5
  place(env, 2, 25.0f, 16.0f, 45.0f);           // ally 2: distance 15 >= sight 9, unseen
  place(env, 3, 10.0f, 20.0f, 9.0f);            // enemy 0: distance 4, health 0.2
  place(env, 4, 19.5f, 16.0f, 160.0f, 0.0f, kStalker);  // enemy 1: distance 9.5, unseen
  // enemy 2 stays dead
  remarl::Vector o = env.observations().col(0);
  REQUIRE(o.size() == 75);
  const float slot0[13] = {0.6f, 2.0f / 9.0f, 0, 0, 0, 0, 0.5f, 1, 0, 0, 0, 0, 0};
  const float slot2[13] = {0.2f, 0, 4.0f / 9.0f, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0};
  for (int f = 0; f < 13; ++f) {
    INFO("feature " << f);
    CHECK(o[f] == Approx(slot0[f]));                // ally 1
    CHECK(o[13 + f] == 0.0f);                       // ally 2 (too far)
    CHECK(o[26 + f] == Approx(slot2[f]));           // enemy 0
    CHECK(o[39 + f] == 0.0f);                       // enemy 1 (too far)
    CHECK(o[52 + f] == 0.0f);                       // enemy 2 (dead)
  }
  const float own[10] = {1.0f, 10.0f / 32.0f, 0.5f, 0.0f, 1, 0, 0, 0, 0, 0};
  for (int f = 0; f < 10; ++f) CHECK(o[65 + f] == Approx(own[f]));
  CHECK(env.observations().col(1).norm() > 0.0f);  // ally 1 alive
  // State (12 N = 72): unit blocks of 10, then team flags, then type id / 5.
  const remarl::Vector s = env.state().col(0);
  const float u0[10] = {1.0f, 10.0f / 32.0f, 0.5f, 0.0f, 1, 0, 0, 0, 0, 0};
  const float u4[10] = {1.0f, 19.5f / 32.0f, 0.5f, 0.0f, 0, 0, 1, 0, 0, 0};
  for (int f = 0; f < 10; ++f) {
    CHECK(s[f] == Approx(u0[f]));
    CHECK(s[40 + f] == Approx(u4[f]));
    CHECK(s[50 + f] == 0.0f);  // enemy 2 dead
  }
  const float teams[6] = {0, 0, 0, 1, 1, 1};
  const float types[6] = {0, 0, 0, 0, 0.4f, 0};  // stalker = type 2, 2/5 = 0.4
  for (int u = 0; u < 6; ++u) {
    CHECK(s[60 + u] == teams[u]);
    CHECK(s[66 + u] == Approx(types[u]));
  }

  // One tick: ally 1 attacks enemy 0 (cd 0.305 > 0, so no shot: cd 0.305 - 1/16 = 0.2425); enemy
  // 0 attacks ally 0 (distance 4, cd 0: hits, ally 0 health 36/45 = 0.8). Ally 1's attack feature
  // is its action / (|A| - 1) = 5/7; enemy 0's is SMAX's enemy action id 5 + (3 - 1 - 0) = 7, / 7.
  env.step((VectorI(3) << 4, 5, 4).finished(), (VectorI(3) << 5, 4, 4).finished());
  o = env.observations().col(0);
  CHECK(o[0] == Approx(0.6f));
  CHECK(o[3] == 0.0f);
  CHECK(o[4] == 0.0f);
  CHECK(o[5] == Approx(5.0f / 7.0f));
  CHECK(o[6] == Approx(0.2425f / 0.61f));
  CHECK(o[26 + 5] == Approx(1.0f));
  CHECK(o[26 + 6] == Approx(std::clamp(env.unit(0, 3).cooldown / 0.61f, 0.0f, 1.0f)));
  CHECK(o[65] == Approx(0.8f));
  // Moves show up as unit vectors: ally 1 moves +x (action 1).
  env.step((VectorI(3) << 4, 1, 4).finished(), constant(3, 4));
  o = env.observations().col(0);
  CHECK(o[3] == 1.0f);
  CHECK(o[4] == 0.0f);
  CHECK(o[5] == 0.0f);
  CHECK(o[1] == Approx((12.0f + 3.15f / 16.0f - 10.0f) / 9.0f));
  // A dead ally's observation is all zeros.
  place(env, 0, 10.0f, 16.0f, 0.0f);
  int nonzero = 0;
  for (Index f = 0; f < env.obs_dim(); ++f) nonzero += env.observations()(f, 0) != 0.0f;
  CHECK(nonzero == 0);
}

TEST_CASE("smax see_enemy_actions false hides the move and attack features of enemies", "[unit][env][smax]") {
  SmaxOptions opt = ticks(1);
  opt.see_enemy_actions = false;
  Smax env("3m", 1, opt);
  clear_board(env);
  place(env, 0, 10.0f, 16.0f, 45.0f);
  place(env, 3, 10.0f, 20.0f, 45.0f);
  env.step(constant(3, 4), (VectorI(3) << 1, 4, 4).finished());  // enemy 0 moves +x
  const remarl::Vector o = env.observations().col(0);
  CHECK(o[26] == 1.0f);  // health still visible
  CHECK(o[26 + 1] == Approx(3.15f / 16.0f / 9.0f));
  CHECK(o[26 + 3] == 0.0f);
  CHECK(o[26 + 4] == 0.0f);
  CHECK(o[26 + 5] == 0.0f);
}

TEST_CASE("smax reward is the damage fraction over n_enemies plus the win bonus", "[unit][env][smax]") {
  Smax env("3m", 1, ticks(8));
  clear_board(env);
  place(env, 0, 10.0f, 16.0f, 45.0f);
  place(env, 3, 14.0f, 16.0f, 45.0f);
  place(env, 4, 30.0f, 30.0f, 45.0f);
  // 8 ticks, cd 0: one shot on tick 1, the next not before tick 11. 9/45 = 0.2, / 3 enemies.
  env.step((VectorI(3) << 5, 4, 4).finished(), constant(3, 4));
  CHECK(env.rewards()(0, 0) == Approx(0.2 / 3.0));
  CHECK(env.rewards()(2, 0) == Approx(0.2 / 3.0));  // shared, dead agents included
  CHECK(env.terminated()[0] == 0);
  // Last enemy standing with 9 HP: the killing shot gives 0.2 / 3 + 1 and a win.
  clear_board(env);
  place(env, 0, 10.0f, 16.0f, 45.0f);
  place(env, 3, 14.0f, 16.0f, 9.0f);
  env.step((VectorI(3) << 5, 4, 4).finished(), constant(3, 4));
  CHECK(env.rewards()(0, 0) == Approx(0.2 / 3.0 + 1.0));
  CHECK(env.terminated()[0] == 1);
  CHECK(env.truncated()[0] == 0);
  CHECK(env.success()[0] == 1);
}

TEST_CASE("smax a draw - both last units die on the same tick - is not a win", "[unit][env][smax]") {
  register_smax_scenario("test_1m", {.ally_types = {kMarine}, .enemy_types = {kMarine}});
  Smax env("test_1m", 1, ticks(8));
  place(env, 0, 10.0f, 16.0f, 9.0f);
  place(env, 1, 14.0f, 16.0f, 9.0f);
  // Both fire on tick 1 from the start-of-tick state; both die; damage 9/45 = 0.2, no bonus.
  env.step((VectorI(1) << 5).finished(), (VectorI(1) << 5).finished());
  CHECK(env.unit(0, 0).health == 0.0f);
  CHECK(env.unit(0, 1).health == 0.0f);
  CHECK(env.terminated()[0] == 1);
  CHECK(env.success()[0] == 0);
  CHECK(env.rewards()(0, 0) == Approx(0.2));
}

TEST_CASE("smax an episode is truncated after exactly max_steps env steps", "[unit][env][smax]") {
  Smax env("3m", 2);  // auto_reset on
  env.reset(5);
  const VectorI stop = constant(6, 4);
  for (int t = 1; t <= 100; ++t) {
    env.step(stop, stop);  // nobody moves or shoots
    CHECK(env.terminated()[0] == 0);
    CHECK(static_cast<bool>(env.truncated()[0]) == (t == 100));
  }
  CHECK(env.episode_step(0) == 0);  // reset already happened
  CHECK(env.final_state().col(0).head(10).norm() > 0.0f);
}

TEST_CASE("smax heuristic keeps its closest target while it stays shootable", "[unit][env][smax]") {
  Smax env("3m", 1);
  clear_board(env);
  place(env, 3, 20.0f, 16.0f, 45.0f);  // enemy 0 (the heuristic unit)
  place(env, 0, 16.0f, 16.0f, 45.0f);  // ally 0 at distance 4
  place(env, 1, 17.0f, 16.0f, 45.0f);  // ally 1 at distance 3: closest
  VectorI a;
  env.heuristic_actions(SmaxTeam::kEnemies, a);
  REQUIRE(a.size() == 3);
  CHECK(a[0] == 5 + 1);  // attack ally 1
  CHECK(a[1] == 4);      // dead enemies stop
  place(env, 0, 18.0f, 16.0f, 45.0f);  // ally 0 now closer (2 < 3), ally 1 still shootable
  env.heuristic_actions(SmaxTeam::kEnemies, a);
  CHECK(a[0] == 5 + 1);  // sticky
  place(env, 1, 26.0f, 16.0f, 45.0f);  // ally 1 at 6 >= range 5: visible but not shootable
  env.heuristic_actions(SmaxTeam::kEnemies, a);
  CHECK(a[0] == 5 + 0);
}

TEST_CASE("smax heuristic without shooting chases a random visible opponent re-drawn each call", "[unit][env][smax]") {
  SmaxOptions opt;
  opt.enemy_shoots = false;
  Smax env("3m", 1, opt);
  clear_board(env);
  place(env, 3, 20.0f, 16.0f, 45.0f);
  place(env, 0, 18.0f, 16.0f, 45.0f);  // offset (-2, 0): best move -x = 3
  place(env, 1, 20.0f, 12.0f, 45.0f);  // offset (0, -4): best move -y = 2
  int count[5] = {0, 0, 0, 0, 0};
  VectorI a;
  for (int k = 0; k < 200; ++k) {
    env.heuristic_actions(SmaxTeam::kEnemies, a);
    ++count[a[0]];
  }
  CHECK(count[2] + count[3] == 200);
  CHECK(count[2] > 60);  // each about 100 (binomial sd 7)
  CHECK(count[3] > 60);
}

TEST_CASE("smax heuristic heads for the stored reflection of its first position", "[unit][env][smax]") {
  Smax env("3m", 1);
  clear_board(env);
  place(env, 0, 2.0f, 30.0f, 45.0f);   // the only ally, far out of sight
  place(env, 3, 20.0f, 10.0f, 45.0f);  // reflection through (16, 16): (12, 22); offset (-8, 12) -> +y
  VectorI a;
  env.heuristic_actions(SmaxTeam::kEnemies, a);
  CHECK(a[0] == 0);
  // Moved to (14, 22): the stored target (12, 22) is at (-2, 0) -> -x = 3; a fresh reflection
  // (18, 10) would give (4, -12) -> -y = 2.
  place(env, 3, 14.0f, 22.0f, 45.0f);
  env.heuristic_actions(SmaxTeam::kEnemies, a);
  CHECK(a[0] == 3);
  // Ties go to the lowest index, in the order +y, +x, -y, -x.
  CHECK(detail::smax_cardinal(3.0f, 3.0f) == 0);
  CHECK(detail::smax_cardinal(-3.0f, -3.0f) == 2);
  CHECK(detail::smax_cardinal(2.0f, -2.0f) == 1);
  CHECK(detail::smax_cardinal(0.0f, 0.0f) == 0);
}

TEST_CASE("smax heuristic attack_mode random picks uniformly among shootable opponents", "[unit][env][smax]") {
  // 200 copies of the same board: enemy 0 at (20, 16), ally 0 at distance 2, ally 1 at distance 4
  // (both shootable), ally 2 at distance 6 (visible, not shootable). Closest mode always picks
  // ally 0; random mode picks ally 0 or 1 with probability 1/2 each (binomial sd 7 over 200).
  for (auto mode : {SmaxAttackMode::kClosest, SmaxAttackMode::kRandom}) {
    SmaxOptions opt;
    opt.attack_mode = mode;
    Smax env("3m", 200, opt);
    env.reset(8);
    for (Index e = 0; e < 200; ++e) {
      clear_board(env, e);
      place(env, 3, 20.0f, 16.0f, 45.0f, 0.0f, kMarine, e);
      place(env, 0, 18.0f, 16.0f, 45.0f, 0.0f, kMarine, e);
      place(env, 1, 20.0f, 20.0f, 45.0f, 0.0f, kMarine, e);
      place(env, 2, 26.0f, 16.0f, 45.0f, 0.0f, kMarine, e);
    }
    VectorI a;
    env.heuristic_actions(SmaxTeam::kEnemies, a);
    int picks[3] = {0, 0, 0};
    for (Index e = 0; e < 200; ++e) {
      REQUIRE(a[e * 3] >= 5);
      ++picks[a[e * 3] - 5];
    }
    CHECK(picks[2] == 0);
    if (mode == SmaxAttackMode::kClosest) {
      CHECK(picks[0] == 200);
    } else {
      CHECK(picks[0] > 65);
      CHECK(picks[1] > 65);
    }
  }
}
