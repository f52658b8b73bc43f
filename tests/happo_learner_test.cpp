// Tests of HappoLearner: one agent is PPO bit for bit; with two agents the second agent's weight is
// the first agent's ratio after its update (recomputed independently); Recursion<K, HappoLearner>;
// checkpoints; settings.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <set>
#include <vector>

#include "coordination_game.hpp"
#include "coordination_ppo.hpp"
#include "remarl/algorithms/happo.hpp"
#include "remarl/algorithms/pola.hpp"
#include "remarl/algorithms/re.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/recursion/recursion.hpp"
#include "remarl/train/checkpoint.hpp"
#include "remarl/train/on_policy_runner.hpp"

namespace happo_test {

using remarl::HappoLearner;
using remarl::Index;
using remarl::Matrix;
using remarl::PpoConfig;
using remarl::Vector;
using remarl_test::CoordinationGame;

bool same_bits(const Vector& a, const Vector& b) { return a.size() == b.size() && (a.array() == b.array()).all(); }

CoordinationGame::Config game(Index agents, Index dead = -1) {
  CoordinationGame::Config g = remarl_test::small_game_config(dead);
  g.num_agents = agents;
  return g;
}

PpoConfig config(Index agents, int chunks = 2) {
  PpoConfig c = remarl_test::small_ppo_config(11, chunks);
  c.num_agents = agents;
  c.share_actor = false;  // HAPPO's per-agent actors
  return c;
}

template <class L>
void collect(L& learner, remarl::RolloutBuffer& buf, Index agents, std::uint64_t seed, Index dead = -1) {
  CoordinationGame g(game(agents, dead));
  remarl::OnPolicyRunner runner(g, learner.config().num_steps, seed);
  runner.collect(learner, buf);
}

}  // namespace happo_test

using namespace happo_test;

TEST_CASE("HAPPO with one agent is PPO bit for bit", "[unit][algo]") {
  // One agent: the order is (0), the weight M is exactly 1, the per-agent optimiser and clip see
  // the whole actor: every float operation is PpoLearner's on the same unshared actor.
  const PpoConfig cfg = config(1);
  remarl::Recursion<1, remarl::PpoLearner> ppo(cfg);
  remarl::Recursion<1, HappoLearner> happo(cfg);
  REQUIRE(same_bits(ppo.learner().actor_parameters(), happo.learner().actor_parameters()));
  remarl::RolloutBuffer buf_a(ppo.learner().rollout_spec()), buf_b(happo.learner().rollout_spec());
  const Vector theta0 = ppo.learner().actor_parameters();
  for (int it = 0; it < 3; ++it) {
    collect(ppo.learner(), buf_a, 1, 20 + static_cast<std::uint64_t>(it));
    collect(happo.learner(), buf_b, 1, 20 + static_cast<std::uint64_t>(it));
    REQUIRE(same_bits(buf_a.log_probs, buf_b.log_probs));
    ppo.learner().set_batch(buf_a);
    happo.learner().set_batch(buf_b);
    const auto& ra = ppo.update();
    const auto& rb = happo.update();
    CHECK(ra.stats.back().policy_loss == rb.stats.back().policy_loss);
    CHECK(ra.stats.back().grad_norm == rb.stats.back().grad_norm);
    CHECK(ra.end_stats.value_loss == rb.end_stats.value_loss);
  }
  CHECK(!same_bits(theta0, happo.learner().actor_parameters()));
  CHECK(same_bits(ppo.learner().actor_parameters(), happo.learner().actor_parameters()));
  CHECK(same_bits(ppo.learner().critic_parameters(), happo.learner().critic_parameters()));
  CHECK(happo.learner().agent_optimizer(0).state().step == ppo.learner().state().adam.step);
  CHECK(same_bits(happo.learner().agent_optimizer(0).state().m, ppo.learner().state().adam.m));
}

TEST_CASE("HAPPO with two agents: the second agent's weight is the first agent's updated ratio", "[unit][algo]") {
  // Hand computation: after the update, agent i_1's network is final (only i_2 moves after it).
  // Its log-probabilities of the stored actions, recomputed here with a separate Mlp and
  // Categorical from its parameters, minus the stored behaviour log-probs, must be the log
  // weight log M that agent i_2's columns carried (dead columns: 0).
  const Index N = 2;
  const PpoConfig cfg = config(N);
  remarl::Recursion<1, HappoLearner> happo(cfg);
  HappoLearner& l = happo.learner();
  remarl::RolloutBuffer buf(l.rollout_spec());
  std::set<Index> firsts;
  for (int it = 0; it < 4; ++it) {
    collect(l, buf, N, 70 + static_cast<std::uint64_t>(it), /*dead=*/1);
    const Vector before = l.actor_parameters();
    l.set_batch(buf);
    happo.update();
    const Index first = l.last_order()[0], second = l.last_order()[1];
    firsts.insert(first);
    REQUIRE(first != second);
    remarl::nn::Mlp net(remarl::nn::layer_sizes(cfg.obs_dim, cfg.hidden, cfg.n_actions));
    const Index P = net.num_parameters();
    const Vector theta_first = l.actor_parameters().segment(first * P, P);
    CHECK(!same_bits(theta_first, before.segment(first * P, P)));  // it moved
    const Index S = cfg.num_envs * cfg.num_steps;
    Matrix obs(cfg.obs_dim, S);
    remarl::FlagMatrix masks(cfg.n_actions, S);
    remarl::VectorI acts(S);
    for (Index s = 0; s < S; ++s) {
      obs.col(s) = buf.observations.col(s * N + first);
      masks.col(s) = buf.action_masks.col(s * N + first);
      acts(s) = buf.actions(s * N + first);
    }
    remarl::nn::Mlp::Cache cache;
    remarl::nn::Categorical pi;
    pi.compute(net.forward(theta_first, obs, cache), masks);
    Vector logp(S);
    pi.log_prob(acts, logp);
    Index checked = 0;
    for (int ep = 0; ep < cfg.num_epochs; ++ep) {
      const auto& src = l.layout().source(ep);
      const Vector& lf = l.log_factor(ep);
      for (std::size_t j = 0; j < src.size(); ++j) {
        const Index col = src[j], s = col / N, agent = col % N;
        if (agent != second) continue;
        double expected = 0.0;  // a dead first agent took no action: factor 1
        if (buf.active(s * N + first) && buf.active(col))
          expected = static_cast<double>(logp(s)) - static_cast<double>(buf.log_probs(s * N + first));
        CHECK(static_cast<double>(lf(static_cast<Index>(j))) == Approx(expected).margin(2e-6));
        ++checked;
      }
    }
    CHECK(checked == cfg.num_epochs * S);
  }
  CHECK(firsts.size() == 2);  // the order is drawn afresh: both agents went first at least once
}

TEST_CASE("Recursion<K, HappoLearner> runs, restarts every level from one state, and checkpoints whole",
          "[unit][algo][recursion]") {
  static_assert(remarl::Learner<HappoLearner> && remarl::SavableLearner<HappoLearner>);
  const PpoConfig cfg = config(2);
  remarl::Recursion<2, HappoLearner> a(cfg);
  remarl::RolloutBuffer buf(a.learner().rollout_spec());
  collect(a.learner(), buf, 2, 5);
  a.learner().set_batch(buf);
  const auto s0 = a.learner().state();
  const auto& r = a.update();
  REQUIRE(r.levels == 2);
  CHECK(r.stats[0].finite);
  CHECK(r.stats[1].finite);
  CHECK(r.stats[0].max_abs_log_factor > 0.0);  // level 1's second agent carried M != 1
  CHECK(r.step_sizes[1] > 0.0);
  CHECK(r.stats[1].max_abs_log_factor > 0.0);
  // Level 2 restarted from s0: same Adam step count per agent as one level.
  for (Index i = 0; i < 2; ++i)
    CHECK(a.learner().agent_optimizer(i).state().step ==
          s0.agent_adam[static_cast<std::size_t>(i)].step + cfg.num_epochs * cfg.num_minibatches);
  // Checkpoint round trip: a fresh learner loads the whole state and then updates identically.
  remarl::CheckpointWriter w;
  remarl::save_learner(w, "happo/", a);
  const remarl::CheckpointReader rd(w.bytes(), "memory");
  remarl::Recursion<2, HappoLearner> b(config(2));
  remarl::load_learner(rd, "happo/", b);
  collect(a.learner(), buf, 2, 9);
  for (auto* m : {&a, &b}) {
    m->learner().set_batch(buf);
    m->update();
  }
  CHECK(a.learner().last_order() == b.learner().last_order());
  CHECK(same_bits(a.learner().actor_parameters(), b.learner().actor_parameters()));
  CHECK(same_bits(a.learner().critic_parameters(), b.learner().critic_parameters()));
}

TEST_CASE("HappoLearner refuses a shared actor, naming the fix", "[unit][algo]") {
  PpoConfig cfg = config(2);
  cfg.share_actor = true;
  CHECK_THROWS_WITH(HappoLearner(cfg), Catch::Contains("share_actor") && Catch::Contains("false"));
}

// ---- PolaLearner (the same per-agent pipeline; its gradient is checked in pola_gradient_test) ----

TEST_CASE("PolaLearner: Recursion<K, PolaLearner> runs, moves every agent from one start, and checkpoints whole",
          "[unit][algo][recursion]") {
  static_assert(remarl::Learner<remarl::PolaLearner> && remarl::SavableLearner<remarl::PolaLearner>);
  const PpoConfig cfg = config(2);
  const remarl::PolaSettings pola{.lr_in = 0.5, .beta_out = 1.0};
  remarl::Recursion<2, remarl::PolaLearner> a(cfg, pola);
  remarl::RolloutBuffer buf(a.learner().rollout_spec());
  collect(a.learner(), buf, 2, 5, /*dead=*/1);
  a.learner().set_batch(buf);
  const Vector theta0 = a.learner().actor_parameters();
  const auto& r = a.update();
  REQUIRE(r.levels == 2);
  for (const auto& st : r.stats) {
    CHECK(st.finite);
    CHECK(st.lookahead_norm > 0.0);
    CHECK(st.approx_kl >= 0.0);
  }
  const Index P = (theta0.size()) / 2;
  CHECK(!same_bits(theta0.head(P), a.learner().actor_parameters().head(P)));
  CHECK(!same_bits(theta0.tail(P), a.learner().actor_parameters().tail(P)));
  for (Index i = 0; i < 2; ++i)
    CHECK(a.learner().agent_optimizer(i).state().step == cfg.num_epochs * cfg.num_minibatches);
  CHECK(a.learner().gradient_evaluations_per_level() == cfg.num_epochs * cfg.num_minibatches * 3);
  remarl::CheckpointWriter w;
  remarl::save_learner(w, "pola/", a);
  const remarl::CheckpointReader rd(w.bytes(), "memory");
  remarl::Recursion<2, remarl::PolaLearner> b(config(2), pola);
  remarl::load_learner(rd, "pola/", b);
  collect(a.learner(), buf, 2, 9);
  for (auto* m : {&a, &b}) {
    m->learner().set_batch(buf);
    m->update();
  }
  CHECK(same_bits(a.learner().actor_parameters(), b.learner().actor_parameters()));
  CHECK(same_bits(a.learner().critic_parameters(), b.learner().critic_parameters()));
}

TEST_CASE("PolaLearner refuses shared actors, continuous actions and per-agent critics", "[unit][algo]") {
  PpoConfig shared = config(2);
  shared.share_actor = true;
  CHECK_THROWS_WITH(remarl::PolaLearner(shared), Catch::Contains("share_actor"));
  CHECK_THROWS_WITH(remarl::PolaLearner(remarl::ippo_config(config(2))), Catch::Contains("critic_input"));
  CHECK_THROWS_WITH(remarl::PolaLearner(config(2), remarl::PolaSettings{.jvp_step = -1}), Catch::Contains("jvp_step"));
}
