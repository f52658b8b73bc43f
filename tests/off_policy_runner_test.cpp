// Tests of remarl/train/off_policy_runner.hpp on a scripted continuous environment whose
// observations are a formula of (copy, agent, step): what lands in the replay buffer (final
// observations of finished copies, terminated apart from truncated), the exploration phases and
// the training schedule.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>

#include "remarl/algorithms/facmac.hpp"
#include "remarl/train/off_policy_runner.hpp"
#include "remarl/train/checkpoint.hpp"

using remarl::Flags;
using remarl::Index;
using remarl::Matrix;

namespace {

/// E copies of N agents. Copy e at episode step t: agent i observes [e + 0.01 i, t], the state
/// is [e, t, 1]. Every step pays reward e + t; copy 0 terminates at t = 3, the others are
/// truncated at t = 5; a finished copy resets to t = 0 (final_* keep the last step's outputs).
struct ScriptedContinuousEnv {
  using Actions = Matrix;
  Index E = 2, N = 2;
  std::vector<int> t;
  Matrix obs, final_obs, st, final_st, rew;
  Flags term, trunc, succ, active;
  ScriptedContinuousEnv() { reset(0); }
  Index num_envs() const { return E; }
  Index num_agents() const { return N; }
  Index obs_dim() const { return 2; }
  Index state_dim() const { return 3; }
  Index action_dim() const { return 2; }
  void write(Index e) {
    for (Index i = 0; i < N; ++i) {
      obs(0, e * N + i) = static_cast<float>(e) + 0.01f * static_cast<float>(i);
      obs(1, e * N + i) = static_cast<float>(t[static_cast<std::size_t>(e)]);
    }
    st.col(e) << static_cast<float>(e), static_cast<float>(t[static_cast<std::size_t>(e)]), 1.0f;
  }
  void reset(std::uint64_t) {
    t.assign(static_cast<std::size_t>(E), 0);
    obs.setZero(2, E * N);
    final_obs = obs;
    st.setZero(3, E);
    final_st = st;
    rew.setZero(N, E);
    term.setZero(E);
    trunc.setZero(E);
    succ.setZero(E);
    active.setOnes(E * N);
    for (Index e = 0; e < E; ++e) write(e);
  }
  void step(const Matrix& a) {
    REQUIRE(a.cwiseAbs().maxCoeff() <= 1.0f);
    for (Index e = 0; e < E; ++e) {
      int& te = t[static_cast<std::size_t>(e)];
      rew.col(e).setConstant(static_cast<float>(e + te));
      ++te;
      term(e) = (e == 0 && te == 3) ? 1 : 0;
      trunc(e) = (e != 0 && te == 5) ? 1 : 0;
      write(e);
      if (term(e) || trunc(e)) {
        final_obs.middleCols(e * N, N) = obs.middleCols(e * N, N);
        final_st.col(e) = st.col(e);
        te = 0;
        write(e);
      }
    }
  }
  const Matrix& observations() const { return obs; }
  const Matrix& state() const { return st; }
  const Matrix& rewards() const { return rew; }
  const Flags& terminated() const { return term; }
  const Flags& truncated() const { return trunc; }
  const Flags& success() const { return succ; }
  const Flags& agent_active() const { return active; }
  const Matrix& final_observations() const { return final_obs; }
  const Matrix& final_state() const { return final_st; }
};
static_assert(remarl::ContinuousMultiAgentEnv<ScriptedContinuousEnv>);

remarl::OffPolicyConfig opr_config() {
  remarl::OffPolicyConfig c;
  c.num_agents = 2;
  c.obs_dim = 2;
  c.state_dim = 3;
  c.action_dim = 2;
  c.actor_hidden = {4};
  c.critic_hidden = {4};
  c.batch_size = 4;
  c.buffer_capacity = 64;
  c.start_steps = 6;      // 3 batched steps of uniform actions
  c.learning_starts = 9;  // train once more than 9 transitions are stored
  c.noise = 0.0;          // after start_steps the actions are exactly μ(o)
  return c;
}

}  // namespace

TEST_CASE("OffPolicyRunner stores each step's transition with the final observation of finished copies",
          "[unit][offpolicy]") {
  ScriptedContinuousEnv env;
  remarl::ReFacmac<1> algo(opr_config());
  remarl::OffPolicyRunner<ScriptedContinuousEnv> runner(env, algo.learner(), 5);
  const auto stats = runner.run(algo, remarl::BatchedSteps{6});  // 12 transitions
  const remarl::ReplayBuffer& b = runner.buffer();
  REQUIRE(b.size() == 12);
  CHECK(runner.env_steps() == 12);
  for (Index k = 0; k < 12; ++k) {
    const Index step = k / 2, e = k % 2;                       // transition k: batched step, copy
    const int t = e == 0 ? static_cast<int>(step % 3) : static_cast<int>(step % 5);  // episode step before it
    const bool term = e == 0 && t == 2, trunc = e == 1 && t == 4;
    CHECK(b.observations(1, k * 2) == static_cast<float>(t));
    CHECK(b.observations(0, k * 2 + 1) == Approx(static_cast<float>(e) + 0.01f));
    CHECK(b.states(1, k) == static_cast<float>(t));
    CHECK(b.rewards(k) == static_cast<float>(e + t));
    CHECK(b.terminated(k) == (term ? 1 : 0));
    CHECK(b.truncated(k) == (trunc ? 1 : 0));
    // The next observation is the step's result, t + 1, also when the copy reset (final obs).
    CHECK(b.next_observations(1, k * 2) == static_cast<float>(t + 1));
    CHECK(b.next_states(1, k) == static_cast<float>(t + 1));
  }
  CHECK(b.continuous_actions.leftCols(24).cwiseAbs().maxCoeff() <= 1.0f);
  // Training: more than 9 stored after the 5th batched step (10 transitions): steps 5 and 6
  // train 2 iterations each (train_ratio 1 per transition).
  CHECK(stats.iterations == 4);
  CHECK(algo.learner().iterations() == 4);
  CHECK(stats.episodes.episodes == 3);  // copy 0 ended at steps 3 and 6, copy 1 at step 5
  CHECK(stats.episodes.mean_return == Approx(((0 + 1 + 2) * 2 + (1 + 2 + 3 + 4 + 5)) / 3.0));
}

TEST_CASE("OffPolicyRunner counts batched steps and transitions apart and rounds a transition budget up",
          "[unit][offpolicy]") {
  // batched_steps_for: ceil(n / num_envs).
  CHECK(remarl::batched_steps_for(remarl::Transitions{7}, 3).count == 3);
  CHECK(remarl::batched_steps_for(remarl::Transitions{6}, 3).count == 2);
  CHECK(remarl::batched_steps_for(remarl::Transitions{1}, 3).count == 1);
  CHECK(remarl::batched_steps_for(remarl::Transitions{5}, 1).count == 5);
  REQUIRE_THROWS_WITH(remarl::batched_steps_for(remarl::Transitions{0}, 3),
                      Catch::Matchers::Contains("0 transitions, expected >= 1"));
  ScriptedContinuousEnv env;
  env.E = 3;
  env.reset(0);
  remarl::ReFacmac<1> algo(opr_config());  // learning_starts 9: trains once 10 or more are stored
  remarl::OffPolicyRunner<ScriptedContinuousEnv> runner(env, algo.learner(), 5);
  // 7 transitions from 3 copies: ceil(7 / 3) = 3 batched steps, 9 transitions (2 over budget).
  auto st = runner.run(algo, remarl::Transitions{7});
  CHECK(runner.env_steps() == 9);
  CHECK(st.episodes.env_steps == 9);
  CHECK(runner.buffer().size() == 9);
  CHECK(st.iterations == 0);  // 9 stored, not more than learning_starts
  // 2 batched steps are 2 · 3 = 6 transitions; each step stores 12 then 15 (> 9): 3 + 3 iterations.
  st = runner.run(algo, remarl::BatchedSteps{2});
  CHECK(runner.env_steps() == 15);
  CHECK(st.episodes.env_steps == 6);
  CHECK(runner.buffer().size() == 15);
  CHECK(st.iterations == 6);
  // A budget that is a multiple of num_envs is met exactly.
  st = runner.run(algo, remarl::Transitions{3});
  CHECK(runner.env_steps() == 18);
  CHECK(st.iterations == 3);
  REQUIRE_THROWS_WITH(runner.run(algo, remarl::BatchedSteps{0}), Catch::Matchers::Contains("0 batched steps"));
}

TEST_CASE("OffPolicyRunner acts uniformly before start_steps and with μ(o) after it", "[unit][offpolicy]") {
  ScriptedContinuousEnv env;
  remarl::OffPolicyConfig c = opr_config();
  c.learning_starts = 1000;  // no training: the actor stays at its initial parameters
  remarl::ReFacmac<1> algo(c);
  remarl::OffPolicyRunner<ScriptedContinuousEnv> runner(env, algo.learner(), 5);
  runner.run(algo, remarl::BatchedSteps{6});
  const remarl::ReplayBuffer& b = runner.buffer();
  Matrix mu;
  algo.learner().act_greedy(b.observations.leftCols(24), mu);
  const Matrix acted = b.continuous_actions.leftCols(24);
  CHECK((acted.leftCols(12) - mu.leftCols(12)).cwiseAbs().maxCoeff() > 0.05f);  // uniform phase
  CHECK((acted.rightCols(12) - mu.rightCols(12)).cwiseAbs().maxCoeff() < 1e-6f);  // μ(o), noise 0
  CHECK(algo.learner().iterations() == 0);
}

TEST_CASE("OffPolicyRunner save/load restores counters, RNG streams and (optionally) the buffer",
          "[unit][offpolicy]") {
  ScriptedContinuousEnv env_a, env_b;
  remarl::ReFacmac<2> a(opr_config()), c(opr_config());
  remarl::OffPolicyRunner<ScriptedContinuousEnv> ra(env_a, a.learner(), 5), rc(env_b, c.learner(), 6);
  ra.run(a, remarl::BatchedSteps{7});
  remarl::CheckpointWriter w;
  remarl::save_learner(w, "l/", a);
  ra.save(w, "r/", true);
  const remarl::CheckpointReader r(w.bytes(), "mem");
  remarl::load_learner(r, "l/", c);
  rc.load(r, "r/");
  ra.reseed(9);
  rc.reseed(9);
  ra.run(a, remarl::BatchedSteps{5});
  rc.run(c, remarl::BatchedSteps{5});
  CHECK(a.learner().actor_parameters() == c.learner().actor_parameters());
  CHECK(a.learner().critic_parameters() == c.learner().critic_parameters());
  CHECK(rc.env_steps() == ra.env_steps());
  // Without the buffer: the resumed buffer is empty (the run refills it before training).
  remarl::CheckpointWriter w2;
  ra.save(w2, "r/", false);
  const remarl::CheckpointReader r2(w2.bytes(), "mem");
  rc.load(r2, "r/");
  CHECK(rc.buffer().size() == 0);
  CHECK(rc.env_steps() == ra.env_steps());
}

TEST_CASE("OffPolicyRunner::load rejects a hostile credit, env_steps and with_buffer", "[unit][offpolicy]") {
  ScriptedContinuousEnv env_a, env_b;
  remarl::ReFacmac<2> a(opr_config()), c(opr_config());
  remarl::OffPolicyRunner<ScriptedContinuousEnv> ra(env_a, a.learner(), 5), rc(env_b, c.learner(), 6);
  ra.run(a, remarl::BatchedSteps{3});
  // The runner's entries with one of them replaced (the checksum of the new image is valid).
  const auto crafted = [&](const std::string& key, double credit, std::int64_t env_steps, std::int64_t with_buffer) {
    remarl::CheckpointWriter w;
    w.put("r/env_steps", key == "env_steps" ? env_steps : ra.env_steps());
    w.put("r/credit", key == "credit" ? credit : 0.25);
    w.put("r/explore_rng", remarl::Rng(1));
    w.put("r/sample_rng", remarl::Rng(2));
    w.put("r/with_buffer", key == "with_buffer" ? with_buffer : std::int64_t{0});
    return remarl::CheckpointReader(w.bytes(), "crafted");
  };
  CHECK_NOTHROW(rc.load(crafted("", 0, 0, 0), "r/"));
  // A credit of 1e18 iterations would train for ever in the next update; NaN never trains.
  REQUIRE_THROWS_WITH(rc.load(crafted("credit", 1e18, 0, 0), "r/"),
                      Catch::Matchers::Contains("entry 'r/credit' is 1e+18, expected a finite value in [0,"));
  REQUIRE_THROWS_WITH(rc.load(crafted("credit", std::nan(""), 0, 0), "r/"),
                      Catch::Matchers::Contains("entry 'r/credit' is nan"));
  REQUIRE_THROWS_WITH(rc.load(crafted("env_steps", 0, -5, 0), "r/"),
                      Catch::Matchers::Contains("entry 'r/env_steps' is -5"));
  REQUIRE_THROWS_WITH(rc.load(crafted("with_buffer", 0, 0, 7), "r/"),
                      Catch::Matchers::Contains("entry 'r/with_buffer' is 7, expected 0..1"));
  // The run's own setting says the checkpoint holds the buffer: one that says otherwise is refused.
  REQUIRE_THROWS_WITH(rc.load(crafted("", 0, 0, 0), "r/", true),
                      Catch::Matchers::Contains("'r/with_buffer' is 0 but this run's settings say 1"));
}
