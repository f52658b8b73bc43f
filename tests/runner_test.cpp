// Tests of the on-policy runner and greedy evaluation on the bundled coordination game.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include "coordination_game.hpp"
#include "remarl/train.hpp"

using remarl::FlagMatrix;
using remarl::Index;
using remarl::Matrix;
using remarl::Rng;
using remarl::Vector;
using remarl::VectorI;
using remarl_test::CoordinationGame;

namespace {

/// Scripted policy: reads the context from the one-hot observation and plays target(c)
/// (cooperative) or agent-index-dependent actions (miscoordination). Its critic is a fixed
/// linear function of the state, so bootstrap values can be recomputed by hand.
struct ScriptedPolicy {
  const CoordinationGame* game;
  bool cooperate = true;
  Index contexts = 3;
  bool per_agent = false;

  [[nodiscard]] bool per_agent_values() const { return per_agent; }
  static float value_of(const Matrix& state, Index e) {
    float v = 0.0f;
    for (Index r = 0; r < state.rows(); ++r) v += static_cast<float>(r + 1) * state(r, e);
    return v;
  }
  void values(const Matrix& /*obs*/, const Matrix& state, Vector& out) const {
    out.resize(per_agent ? state.cols() * game->num_agents() : state.cols());
    for (Index e = 0; e < state.cols(); ++e) {
      if (per_agent) {
        for (Index i = 0; i < game->num_agents(); ++i) out(e * game->num_agents() + i) = value_of(state, e) + i;
      } else {
        out(e) = value_of(state, e);
      }
    }
  }
  void act(const Matrix& obs, const FlagMatrix& masks, Rng& /*rng*/, VectorI& a, Vector& lp) const {
    act_greedy(obs, masks, a);
    lp.setConstant(obs.cols(), -0.5f);
  }
  void act_greedy(const Matrix& obs, const FlagMatrix& /*masks*/, VectorI& a) const {
    a.resize(obs.cols());
    for (Index c = 0; c < obs.cols(); ++c) {
      Index ctx = 0;
      obs.col(c).head(contexts).maxCoeff(&ctx);
      a(c) = cooperate ? static_cast<int>(game->target(ctx)) : static_cast<int>(1 + c % game->num_agents());
    }
  }
};
static_assert(remarl::DiscreteRolloutPolicy<ScriptedPolicy>);

}  // namespace

TEST_CASE("OnPolicyRunner records the batched layout, truncations and bootstrap values", "[unit][train]") {
  CoordinationGame game({.num_envs = 3, .num_agents = 2, .contexts = 3, .n_actions = 4, .horizon = 4});
  remarl::OnPolicyRunner runner(game, 10, 7);
  ScriptedPolicy policy{&game, true, 3, false};
  remarl::RolloutBuffer buf(runner.spec(false));
  // The first step's observations are the reset's.
  const Matrix obs0 = game.observations();
  const auto stats = runner.collect(policy, buf);
  CHECK(buf.observations.leftCols(6) == obs0);
  // Perfect coordination: reward 1 every step, never terminated, truncated every 4 steps.
  CHECK((buf.rewards.array() == 1.0f).all());
  CHECK(buf.terminated.cast<int>().sum() == 0);
  for (Index t = 0; t < 10; ++t)
    for (Index e = 0; e < 3; ++e) CHECK(buf.truncated(e, t) == ((t + 1) % 4 == 0 ? 1 : 0));
  // Episodes that ended: steps 3 and 7 for each of 3 copies; each with return 4 and success.
  CHECK(stats.episodes == 6);
  CHECK(stats.mean_return == Approx(4.0));
  CHECK(stats.win_rate == Approx(1.0));
  CHECK(stats.env_steps == 30);
  // Values are the critic's at the observed state; bootstrap values use the state just before
  // the auto-reset: elapsed fraction 4/4 = 1 and the last reward 1.
  for (Index t = 0; t < 10; ++t)
    for (Index e = 0; e < 3; ++e) {
      CHECK(buf.values(e, t) == Approx(ScriptedPolicy::value_of(buf.states, t * 3 + e)));
      if (buf.truncated(e, t)) {
        // state rows: one-hot context (weights 1..3), fraction (weight 4), last reward (weight 5)
        const float v = buf.bootstrap_values(e, t);
        CHECK((v == Approx(1 + 4 + 5) || v == Approx(2 + 4 + 5) || v == Approx(3 + 4 + 5)));
      } else {
        CHECK(buf.bootstrap_values(e, t) == 0.0f);
      }
    }
  CHECK(buf.last_values(0) == Approx(ScriptedPolicy::value_of(game.state(), 0)));
  // Agent-column layout: the action of (t, e, i) is target(context of that column's observation).
  for (Index col = 0; col < buf.num_agent_columns(); ++col) {
    Index ctx = 0;
    buf.observations.col(col).head(3).maxCoeff(&ctx);
    CHECK(buf.actions(col) == game.target(ctx));
  }
  CHECK((buf.log_probs.array() == -0.5f).all());
}

TEST_CASE("OnPolicyRunner: miscoordination terminates every step and continues across collections", "[unit][train]") {
  CoordinationGame game({.num_envs = 2, .num_agents = 3, .contexts = 3, .n_actions = 4, .horizon = 5});
  remarl::OnPolicyRunner runner(game, 4, 11);
  ScriptedPolicy policy{&game, false, 3, true};
  remarl::RolloutBuffer buf(runner.spec(true));
  const auto s1 = runner.collect(policy, buf);
  CHECK(buf.terminated.cast<int>().sum() == 8);
  CHECK(buf.truncated.cast<int>().sum() == 0);
  CHECK((buf.bootstrap_values.array() == 0.0f).all());
  CHECK((buf.rewards.array() == 0.0f).all());
  CHECK(s1.episodes == 8);
  CHECK(s1.mean_return == 0.0);
  CHECK(s1.win_rate == 0.0);
  CHECK(buf.values.rows() == 6);  // per-agent critic: E*N value rows
  CHECK(buf.values(4, 0) == Approx(ScriptedPolicy::value_of(buf.states, 1) + 1));
  // A second collection starts from where the first stopped (no reset).
  const Matrix before = game.observations();
  runner.collect(policy, buf);
  CHECK(buf.observations.leftCols(6) == before);
}

TEST_CASE("OnPolicyRunner rejects a buffer built for another environment", "[unit][train]") {
  CoordinationGame game({.num_envs = 2, .num_agents = 2});
  remarl::OnPolicyRunner runner(game, 4, 1);
  ScriptedPolicy policy{&game};
  auto spec = runner.spec(false);
  spec.num_envs = 3;
  remarl::RolloutBuffer buf(spec);
  CHECK_THROWS_WITH(runner.collect(policy, buf), Catch::Contains("does not match"));
  spec = runner.spec(true);  // per-agent values, but the policy has a V(s) critic
  remarl::RolloutBuffer buf2(spec);
  CHECK_THROWS_AS(runner.collect(policy, buf2), remarl::Error);
}

TEST_CASE("Greedy evaluation returns mean return and win rate over N episodes", "[unit][train]") {
  CoordinationGame game({.num_envs = 4, .num_agents = 2, .contexts = 3, .n_actions = 4, .horizon = 6});
  ScriptedPolicy good{&game, true, 3, false}, bad{&game, false, 3, false};
  const auto g = remarl::evaluate_greedy(game, good, 10, 3);
  CHECK(g.episodes == 10);
  CHECK(g.mean_return == Approx(6.0));
  CHECK(g.win_rate == Approx(1.0));
  const auto b = remarl::evaluate_greedy(game, bad, 10, 3);
  CHECK(b.episodes == 10);
  CHECK(b.mean_return == 0.0);
  CHECK(b.win_rate == 0.0);
  CHECK(b.env_steps == 12);  // 4 copies end every step: 3 steps give 10 of the 12 episodes
}
