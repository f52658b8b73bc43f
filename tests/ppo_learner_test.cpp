// Tests of PpoLearner / Mappo / ReMappo: K = 1 against a hand-written plain MAPPO loop (bit for bit),
// recursion levels, thread-count independence, dead agents, settings validation, no allocation.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "alloc_counter.hpp"
#include "coordination_game.hpp"
#include "coordination_ppo.hpp"
#include "remarl/algorithms/ppo.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "remarl/nn/linear_schedule.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/train.hpp"
#include "remarl/train/checkpoint.hpp"

using remarl::FlagMatrix;
using remarl::Flags;
using remarl::Index;
using remarl::Matrix;
using remarl::PpoConfig;
using remarl::PpoLearner;
using remarl::Vector;
using remarl_test::CoordinationGame;

namespace {

CoordinationGame::Config game_config(Index dead = -1) { return remarl_test::small_game_config(dead); }

PpoConfig small_config(int chunks = 1, int threads = 1) { return remarl_test::small_ppo_config(5, chunks, threads); }

bool same(const Vector& a, const Vector& b) { return a.size() == b.size() && (a.array() == b.array()).all(); }

// GAE on the team reward (the mean over the agents) with the buffer's stored values: what a
// centralised V(s) learns, written from compute_gae alone.
void team_gae(const remarl::RolloutBuffer& b, const PpoConfig& cfg, Matrix& adv, Matrix& ret) {
  const Index N = b.spec().num_agents, E = b.spec().num_envs, T = b.spec().num_steps;
  Matrix team(E, T);
  for (Index t = 0; t < T; ++t)
    for (Index e = 0; e < E; ++e) {
      double r = 0.0;
      for (Index i = 0; i < N; ++i) r += b.rewards(e * N + i, t);
      team(e, t) = static_cast<float>(r / static_cast<double>(N));
    }
  remarl::compute_gae(team, b.values, b.bootstrap_values, b.last_values, b.terminated, b.truncated,
                      {.gamma = cfg.gamma, .lambda = cfg.gae_lambda}, adv, ret);
}

// Collects one batch from the coordination game with the learner's own policy.
void collect(PpoLearner& learner, remarl::RolloutBuffer& buf, Index dead = -1, std::uint64_t seed = 3) {
  CoordinationGame game(game_config(dead));
  remarl::OnPolicyRunner runner(game, learner.config().num_steps, seed);
  runner.collect(learner, buf);
}

}  // namespace

TEST_CASE("Mappo as Recursion K 1 equals a hand-written plain MAPPO loop bit for bit", "[unit][algo][recursion]") {
  // The reference below is written from the primitives only (Mlp, Adam, clip_grad_norm, GAE, the
  // losses) with the interleaved actor/critic minibatch loop of plain MAPPO. It shares none of
  // the learner's batching, ImportanceRatio, chunking, State/restore or Recursion code; only
  // the minibatch permutation is read from the learner (the shuffle is not what is tested).
  const PpoConfig cfg = small_config();
  remarl::Mappo mappo(cfg);
  PpoLearner& learner = mappo.learner();
  remarl::RolloutBuffer buf(learner.rollout_spec());
  collect(learner, buf);
  Vector theta = learner.actor_parameters(), phi = learner.critic_parameters();
  const Vector theta0 = theta;
  learner.set_batch(buf);
  mappo.update();

  const Index N = 2, E = 4, T = 8, S = E * T, M = S / 2, A = 4;
  remarl::nn::Mlp actor({cfg.obs_dim + N, 16, 16, A}), critic({cfg.state_dim, 16, 16, 1});
  remarl::nn::Adam adam(theta.size(), {.lr = cfg.lr, .eps = cfg.adam_eps});
  remarl::nn::Adam cadam(phi.size(), {.lr = cfg.critic_lr, .eps = cfg.adam_eps});
  Matrix adv, ret;
  team_gae(buf, cfg, adv, ret);
  const auto lr = static_cast<float>(remarl::nn::LinearSchedule{.start = cfg.lr, .end = 0.0, .total_steps = 10}.at(0));
  const auto clr =
      static_cast<float>(remarl::nn::LinearSchedule{.start = cfg.critic_lr, .end = 0.0, .total_steps = 10}.at(0));
  remarl::nn::Mlp::Cache ca, cc;
  for (int ep = 0; ep < 2; ++ep) {
    const auto& perm = learner.permutation(ep);
    for (int mb = 0; mb < 2; ++mb) {
      // Actor minibatch: agent-major columns (agent i, sample q) -> i * M + q.
      Matrix x = Matrix::Zero(cfg.obs_dim + N, N * M), dy(A, N * M);
      Vector a_adv(N * M);
      Flags live(N * M);
      std::vector<Index> src(static_cast<std::size_t>(N * M));
      for (Index i = 0; i < N; ++i)
        for (Index q = 0; q < M; ++q) {
          const Index s = perm[static_cast<std::size_t>(mb * M + q)], col = s * N + i, j = i * M + q;
          src[static_cast<std::size_t>(j)] = col;
          x.col(j).head(cfg.obs_dim) = buf.observations.col(col);
          x(cfg.obs_dim + i, j) = 1.0f;
          a_adv(j) = adv(s % E, s / E);
          live(j) = buf.active(col);
        }
      remarl::normalize_advantages(a_adv, &live);
      Index n_live = 0;
      for (Index j = 0; j < N * M; ++j) n_live += live(j);
      const float w = 1.0f / static_cast<float>(n_live);
      const Matrix& logits = actor.forward(theta, x, ca);
      FlagMatrix masks(A, N * M);
      remarl::VectorI acts(N * M);
      for (Index j = 0; j < N * M; ++j) {
        masks.col(j) = buf.action_masks.col(src[static_cast<std::size_t>(j)]);
        acts(j) = buf.actions(src[static_cast<std::size_t>(j)]);
      }
      Vector lold(N * M);
      for (Index j = 0; j < N * M; ++j) lold(j) = buf.log_probs(src[static_cast<std::size_t>(j)]);
      remarl_test::reference_actor_step(actor, theta, ca, logits, masks, acts, lold, a_adv, live, w, dy, adam, lr);
      // Critic minibatch (interleaved, as plain MAPPO does): samples in minibatch order.
      remarl_test::reference_critic_step(critic, phi, cc, buf, perm, mb, M, E, ret, cadam, clr);
    }
  }
  CHECK(!same(theta, theta0));  // the update moved the actor, so equality below means something
  CHECK(same(learner.actor_parameters(), theta));
  CHECK(same(learner.critic_parameters(), phi));
  CHECK(learner.iteration() == 1);
}

TEST_CASE("ReMappo level 2 restarts from the same state and responds through the factor with one critic step",
          "[unit][algo][recursion]") {
  const PpoConfig cfg = small_config();
  remarl::Mappo mappo(cfg);
  remarl::ReMappo<2> remappo(cfg);
  remarl::RolloutBuffer b1(mappo.learner().rollout_spec()), b2(remappo.learner().rollout_spec());
  collect(mappo.learner(), b1);
  collect(remappo.learner(), b2);
  REQUIRE(same(mappo.learner().actor_parameters(), remappo.learner().actor_parameters()));
  mappo.learner().set_batch(b1);
  remappo.learner().set_batch(b2);
  const auto& r1 = mappo.update();
  const auto& r2 = remappo.update();
  REQUIRE(r2.stats.size() == 2);
  CHECK(r1.stats[0].max_abs_log_factor == 0.0);
  CHECK(r2.stats[0].max_abs_log_factor == 0.0);  // level 1: the factor is exactly 1
  CHECK(r2.stats[1].max_abs_log_factor > 0.0);   // level 2 responds to the level-1 actor
  CHECK(r2.stats[1].finite);
  // Level 1 of ReMAPPO is MAPPO's update: its step equals MAPPO's whole step.
  CHECK(r2.step_sizes[0] == r1.step_sizes[0]);
  // The critic is trained once per iteration, identically for K = 1 and K = 2.
  CHECK(same(mappo.learner().critic_parameters(), remappo.learner().critic_parameters()));
  // Level 2 restarted from the same Adam state: one level's worth of steps, one iteration.
  CHECK(remappo.learner().state().adam.step == mappo.learner().state().adam.step);
  CHECK(remappo.learner().state().adam.step == 4);
  CHECK(remappo.learner().iteration() == 1);
  // ... but it moved elsewhere: the joint ratio changed the gradient.
  CHECK(!same(mappo.learner().actor_parameters(), remappo.learner().actor_parameters()));
}

TEST_CASE("PpoLearner results do not depend on the thread count", "[unit][algo]") {
  remarl::ReMappo<2> one(small_config(4, 1)), two(small_config(4, 2));
  remarl::RolloutBuffer b1(one.learner().rollout_spec()), b2(two.learner().rollout_spec());
  for (int it = 0; it < 2; ++it) {
    collect(one.learner(), b1, -1, 10 + it);
    collect(two.learner(), b2, -1, 10 + it);
    one.learner().set_batch(b1);
    two.learner().set_batch(b2);
    one.update();
    two.update();
  }
  CHECK(same(one.learner().actor_parameters(), two.learner().actor_parameters()));
  CHECK(same(one.learner().critic_parameters(), two.learner().critic_parameters()));
}

TEST_CASE("Dead agents contribute no loss and no factor", "[unit][algo][recursion]") {
  // Agent 1 is dead in odd copies. Scrambling everything recorded for its dead columns (taken
  // action, behaviour log-prob) must not change the update, at level 1 or 2.
  const PpoConfig cfg = small_config();
  remarl::ReMappo<2> a(cfg), b(cfg);
  remarl::RolloutBuffer ba(a.learner().rollout_spec());
  collect(a.learner(), ba, 1);
  remarl::RolloutBuffer bb = ba;
  Index dead = 0;
  for (Index c = 0; c < bb.num_agent_columns(); ++c)
    if (!bb.active(c)) {
      ++dead;
      bb.log_probs(c) = -7.0f;
      bb.actions(c) = 2;
    }
  REQUIRE(dead == 8 * 2);  // 8 steps x 2 odd copies
  a.learner().set_batch(ba);
  b.learner().set_batch(bb);
  const auto& ra = a.update();
  b.update();
  CHECK(ra.stats[1].max_abs_log_factor > 0.0);
  CHECK(same(a.learner().actor_parameters(), b.learner().actor_parameters()));
}

TEST_CASE("PpoConfig validates every setting and names it", "[unit][algo]") {
  auto bad = [](auto edit, const char* name) {
    PpoConfig c = small_config();
    edit(c);
    try {
      PpoLearner l(c);
      FAIL("no throw for " << name);
    } catch (const remarl::Error& e) {
      CHECK_THAT(std::string(e.what()), Catch::Contains(name));
    }
  };
  bad([](PpoConfig& c) { c.clip_eps = 0.0; }, "clip_eps");
  bad([](PpoConfig& c) { c.clip_eps = -0.1; }, "clip_eps");
  bad([](PpoConfig& c) { c.lr = -1e-3; }, "lr");
  bad([](PpoConfig& c) { c.critic_lr = -1.0; }, "critic_lr");
  bad([](PpoConfig& c) { c.num_minibatches = 3; }, "num_minibatches");  // 32 samples
  bad([](PpoConfig& c) { c.num_minibatches = 0; }, "num_minibatches");
  bad([](PpoConfig& c) { c.num_epochs = 0; }, "num_epochs");
  bad([](PpoConfig& c) { c.gamma = 1.5; }, "gamma");
  bad([](PpoConfig& c) { c.gae_lambda = -0.1; }, "gae_lambda");
  bad([](PpoConfig& c) { c.max_grad_norm = 0.0; }, "max_grad_norm");
  bad([](PpoConfig& c) { c.vf_coef = -1.0; }, "vf_coef");
  bad([](PpoConfig& c) { c.ent_coef = -0.1; }, "ent_coef");
  bad([](PpoConfig& c) { c.value_clip_eps = -0.2; }, "value_clip_eps");
  bad([](PpoConfig& c) { c.n_actions = 0; }, "n_actions");
  bad([](PpoConfig& c) { c.action_dim = 2; }, "action_dim");
  bad([](PpoConfig& c) { c.hidden = {}; }, "hidden");
  bad([](PpoConfig& c) { c.hidden = {16, 0}; }, "hidden[1]");
  bad([](PpoConfig& c) { c.num_agents = 0; }, "num_agents");
  bad([](PpoConfig& c) { c.total_iterations = 0; }, "total_iterations");
  bad([](PpoConfig& c) { c.gradient_chunks = 0; }, "gradient_chunks");
  bad([](PpoConfig& c) { c.num_threads = 0; }, "num_threads");
  bad([](PpoConfig& c) { c.adam_eps = 0.0; }, "adam_eps");
  // K < 1: the run-time level count of Recursion<Dynamic, PpoLearner>.
  CHECK_THROWS_WITH((remarl::Recursion<remarl::Dynamic, PpoLearner>(0, small_config())),
                    Catch::Contains("level count"));
  // Defaults are the paper's section 5.1 settings.
  const PpoConfig d{};
  CHECK(d.lr == 4e-3);
  CHECK(d.anneal_lr);
  CHECK(d.hidden == std::vector<Index>{128, 128});
  CHECK(d.num_minibatches == 2);
  CHECK(d.num_epochs == 2);
  CHECK(d.max_grad_norm == 0.5);
  CHECK(d.gae_lambda == 0.95);
  CHECK(d.clip_eps == 0.2);
  CHECK(d.vf_coef == 0.5);
  CHECK(d.ent_coef == 0.0);
  CHECK(d.gamma == 0.99);
  CHECK(d.num_envs == 64);
  CHECK(d.num_steps == 128);
}

TEST_CASE("PpoLearner rejects a buffer of another shape", "[unit][algo]") {
  PpoLearner l(small_config());
  remarl::RolloutSpec s = l.rollout_spec();
  s.num_steps = 9;
  remarl::RolloutBuffer b(s);
  CHECK_THROWS_WITH(l.set_batch(b), Catch::Contains("does not match"));
  CHECK_THROWS_WITH(l.begin_update(), Catch::Contains("set_batch"));
}

TEST_CASE("IPPO and unshared actors update and stay finite", "[unit][algo]") {
  PpoConfig c = remarl::ippo_config(small_config());
  c.share_actor = false;
  remarl::ReMappo<2> algo(c);
  CHECK(algo.learner().per_agent_values());
  CHECK(algo.learner().num_actor_networks() == 2);
  remarl::RolloutBuffer buf(algo.learner().rollout_spec());
  CHECK(buf.values.rows() == 8);  // E * N value rows
  collect(algo.learner(), buf, 1);
  algo.learner().set_batch(buf);
  const auto& r = algo.update();
  CHECK(r.stats[0].finite);
  CHECK(r.stats[1].finite);
  CHECK(r.stats[1].max_abs_log_factor > 0.0);
  CHECK(r.end_stats.finite);
  CHECK(algo.learner().actor_parameters().allFinite());
}

namespace {
/// A 1-step continuous game: reward = -(a_0 - 0.5)^2 - (a_1 + 0.5)^2 summed over both agents' dims.
struct ReachGame {
  using Actions = Matrix;
  Index E = 8;
  Matrix obs = Matrix::Ones(2, 16), st = Matrix::Ones(3, 8), r = Matrix::Zero(2, 8);
  Flags term = Flags::Ones(8), trunc = Flags::Zero(8), succ = Flags::Zero(8), act = Flags::Ones(16);
  Index num_envs() const { return 8; }
  Index num_agents() const { return 2; }
  Index obs_dim() const { return 2; }
  Index state_dim() const { return 3; }
  Index action_dim() const { return 2; }
  void reset(std::uint64_t) {}
  void step(const Matrix& a) {
    for (Index e = 0; e < 8; ++e) {
      double v = 0.0;
      for (Index i = 0; i < 2; ++i)
        for (Index d = 0; d < 2; ++d) v -= std::pow(a(d, e * 2 + i) - (i == 0 ? 0.5 : -0.5), 2);
      r.col(e).setConstant(static_cast<float>(v));
    }
  }
  const Matrix& observations() const { return obs; }
  const Matrix& state() const { return st; }
  const Matrix& rewards() const { return r; }
  const Flags& terminated() const { return term; }
  const Flags& truncated() const { return trunc; }
  const Flags& success() const { return succ; }
  const Flags& agent_active() const { return act; }
  const Matrix& final_observations() const { return obs; }
  const Matrix& final_state() const { return st; }
};
static_assert(remarl::ContinuousMultiAgentEnv<ReachGame>);
}  // namespace

TEST_CASE("Continuous Gaussian actions: log-probs are the density and the learner improves", "[unit][algo]") {
  ReachGame game;
  PpoConfig c{.num_agents = 2, .obs_dim = 2, .state_dim = 3, .action_dim = 2, .num_envs = 8, .num_steps = 16,
              .hidden = {16}, .init_log_std = -0.5, .lr = 1e-2, .critic_lr = 1e-2, .anneal_lr = false,
              .num_minibatches = 1, .seed = 3};
  remarl::ReMappo<2> algo(c);
  // The sampled action's log-prob is the diagonal Gaussian density (double, by hand).
  remarl::Rng rng(1);
  Matrix a;
  Vector lp;
  algo.learner().act(game.obs, rng, a, lp);
  Matrix mean;
  algo.learner().act_greedy(game.obs, mean);
  const Vector& th = algo.learner().actor_parameters();
  for (Index col = 0; col < 4; ++col) {
    double ref = 0.0;
    for (Index d = 0; d < 2; ++d) {
      const double ls = th(th.size() - 2 + d), z = (double(a(d, col)) - mean(d, col)) / std::exp(ls);
      ref += -0.5 * z * z - ls - 0.5 * std::log(2 * M_PI);
    }
    CHECK(lp(col) == Approx(ref).margin(1e-4));
  }
  remarl::OnPolicyRunner runner(game, 16, 2);
  remarl::RolloutBuffer buf(algo.learner().rollout_spec());
  double first = 0.0, last = 0.0;
  for (int it = 0; it < 40; ++it) {
    runner.collect(algo.learner(), buf);
    const double mean_r = buf.rewards.cast<double>().mean();
    if (it == 0) first = mean_r;
    last = mean_r;
    algo.learner().set_batch(buf);
    const auto& r = algo.update();
    REQUIRE(r.stats[1].finite);
  }
  CHECK(last > first + 0.3);  // from about -0.5 - 2*sigma^2 towards 0
}

TEST_CASE("ReMappo update allocates nothing after warm-up", "[unit][algo][no-malloc]") {
  remarl::ReMappo<2> algo(small_config(2, 1));
  remarl::RolloutBuffer buf(algo.learner().rollout_spec());
  collect(algo.learner(), buf);
  algo.learner().set_batch(buf);
  algo.update();
  algo.learner().set_batch(buf);
  algo.update();
  remarl_test::AllocationScope scope;
  algo.learner().set_batch(buf);
  algo.update();
  CHECK(scope.count() == 0);
}

TEST_CASE("set_critic_iteration puts a restored learner back on the critic's lr schedule", "[unit][algo]") {
  // A runs 3 iterations; B is a fresh learner given A's State, critic parameters and critic Adam
  // state. The critic's annealed lr depends on its update count, which State does not carry:
  // only with set_critic_iteration(3) does B's next update equal A's.
  remarl::Mappo a(small_config());
  remarl::RolloutBuffer buf(a.learner().rollout_spec());
  for (int it = 0; it < 3; ++it) {
    collect(a.learner(), buf, -1, 20 + static_cast<std::uint64_t>(it));
    a.learner().set_batch(buf);
    a.update();
  }
  REQUIRE(a.learner().critic_iteration() == 3);
  auto restored = [&](bool set) {
    auto b = std::make_unique<remarl::Mappo>(small_config());
    b->learner().restore(a.learner().state());
    b->learner().critic_parameters() = a.learner().critic_parameters();
    b->learner().critic_optimizer().restore(a.learner().critic_optimizer().state());
    if (set) b->learner().set_critic_iteration(a.learner().critic_iteration());
    return b;
  };
  auto with = restored(true), without = restored(false);
  collect(a.learner(), buf, -1, 30);
  for (remarl::Mappo* m : {&a, with.get(), without.get()}) {
    m->learner().set_batch(buf);
    m->update();
  }
  CHECK(same(with->learner().critic_parameters(), a.learner().critic_parameters()));
  CHECK(same(with->learner().actor_parameters(), a.learner().actor_parameters()));
  CHECK_FALSE(same(without->learner().critic_parameters(), a.learner().critic_parameters()));
  CHECK_THROWS_WITH(a.learner().set_critic_iteration(-1),
                    Catch::Contains("set_critic_iteration") && Catch::Contains(">= 0"));
}

TEST_CASE("ValueNormStats is the debiased moving average of batch moments", "[unit][algo]") {
  remarl::ValueNormStats s;
  CHECK(s.mu() == 0.0);
  CHECK(s.sigma() == 1.0);  // before any batch: the identity
  const double beta = 0.9;
  s.update(2.0, 5.0, beta);  // one batch: exactly its moments, var = 5 - 4 = 1
  CHECK(s.mu() == Approx(2.0).epsilon(1e-12));
  CHECK(s.sigma() == Approx(1.0).epsilon(1e-12));
  s.update(4.0, 17.0, beta);  // weights beta(1-beta) and (1-beta), over 1 - beta^2
  const double w1 = beta * (1 - beta), w2 = 1 - beta, d = 1 - beta * beta;
  const double mu = (w1 * 2.0 + w2 * 4.0) / d, msq = (w1 * 5.0 + w2 * 17.0) / d;
  CHECK(s.mu() == Approx(mu).epsilon(1e-12));
  CHECK(s.sigma() == Approx(std::sqrt(msq - mu * mu)).epsilon(1e-12));
  remarl::ValueNormStats flat;
  flat.update(3.0, 9.0, beta);  // zero variance: MAPPO's floor 1e-2 on the variance
  CHECK(flat.sigma() == Approx(0.1).epsilon(1e-12));
}

TEST_CASE("ValueNorm: values are de-standardised and the critic learns standardised returns", "[unit][algo]") {
  // Two iterations of MAPPO with value_norm. Iteration 2's critic update is re-done by hand from
  // the primitives: targets standardised with the statistics after both batches (computed here
  // from the GAE returns of both buffers), old values with the statistics after batch 1 only.
  PpoConfig cfg = small_config();
  cfg.value_norm = true;
  cfg.value_norm_beta = 0.9;
  cfg.value_clip_eps = 0.02;  // small, so the clip (where the old values enter) is active
  remarl::Mappo mappo(cfg);
  PpoLearner& learner = mappo.learner();
  const Index E = 4, T = 8, S = E * T, M = S / 2;
  auto team_returns = [&](const remarl::RolloutBuffer& b) {
    Matrix adv, ret;
    team_gae(b, cfg, adv, ret);
    return ret;
  };
  auto moments = [](const Matrix& r) {
    const double m = r.cast<double>().mean();
    return std::pair<double, double>{m, r.cast<double>().array().square().mean()};
  };
  remarl::RolloutBuffer b1(learner.rollout_spec()), b2(learner.rollout_spec());
  collect(learner, b1, -1, 40);
  learner.set_batch(b1);
  mappo.update();
  const auto [m1, q1] = moments(team_returns(b1));
  const double mu1 = m1, sigma1 = std::sqrt(std::max(q1 - m1 * m1, 1e-2));
  CHECK(learner.value_norm_stats().mu() == Approx(mu1).epsilon(1e-6));
  CHECK(learner.value_norm_stats().sigma() == Approx(sigma1).epsilon(1e-6));

  // values() = mu + sigma * critic(state).
  remarl::nn::Mlp critic({cfg.state_dim, 16, 16, 1});
  remarl::nn::Mlp::Cache cc;
  CoordinationGame game(game_config());
  game.reset(7);
  Vector v;
  learner.values(game.observations(), game.state(), v);
  const Matrix& raw = critic.forward(learner.critic_parameters(), game.state(), cc);
  for (Index e = 0; e < E; ++e) CHECK(v(e) == Approx(mu1 + sigma1 * raw(0, e)).epsilon(1e-5));

  collect(learner, b2, -1, 41);
  Vector phi = learner.critic_parameters();
  const Vector phi0 = phi;
  remarl::nn::Adam cadam(phi.size(), {.lr = cfg.critic_lr, .eps = cfg.adam_eps});
  cadam.restore(learner.critic_optimizer().state());
  learner.set_batch(b2);
  mappo.update();
  const Matrix ret2 = team_returns(b2);
  const auto [m2, q2] = moments(ret2);
  const double w1 = 0.9 * 0.1, w2 = 0.1, d = w1 + w2;
  const double mu2 = (w1 * m1 + w2 * m2) / d, msq2 = (w1 * q1 + w2 * q2) / d;
  const double sigma2 = std::sqrt(std::max(msq2 - mu2 * mu2, 1e-2));
  CHECK(learner.value_norm_stats().mu() == Approx(mu2).epsilon(1e-6));
  const auto clr =
      static_cast<float>(remarl::nn::LinearSchedule{.start = cfg.critic_lr, .end = 0.0, .total_steps = 10}.at(1));
  for (int ep = 0; ep < 2; ++ep) {
    const auto& perm = learner.permutation(ep);
    for (int mb = 0; mb < 2; ++mb) {
      Matrix xs(cfg.state_dim, M), dv(1, M);
      for (Index q = 0; q < M; ++q) xs.col(q) = b2.states.col(perm[static_cast<std::size_t>(mb * M + q)]);
      const Matrix& out = critic.forward(phi, xs, cc);
      for (Index q = 0; q < M; ++q) {
        const Index s = perm[static_cast<std::size_t>(mb * M + q)], e = s % E, t = s / E;
        const auto vold = static_cast<float>((b2.values(e, t) - mu1) / sigma1);
        const auto target = static_cast<float>((ret2(e, t) - mu2) / sigma2);
        dv(0, q) = remarl::clipped_value_loss(out(0, q), vold, target, static_cast<float>(cfg.value_clip_eps)).dloss_dv *
                  (static_cast<float>(cfg.vf_coef) / static_cast<float>(M));
      }
      Vector cgrad = Vector::Zero(phi.size());
      critic.backward(phi, cc, dv, cgrad);
      remarl::nn::clip_grad_norm({cgrad}, cfg.max_grad_norm);
      cadam.step(phi, cgrad, clr);
    }
  }
  // Float rounding of the standardisation may differ in the last bit from the learner's.
  CHECK((learner.critic_parameters() - phi).cwiseAbs().maxCoeff() < 1e-5f);
  // Not vacuous: the standardisation is far from the identity and the update moved the critic.
  CHECK((std::abs(mu2) > 0.05 || std::abs(sigma2 - 1.0) > 0.05));
  CHECK((learner.critic_parameters() - phi0).cwiseAbs().maxCoeff() > 1e-4f);
  CHECK_THROWS_WITH(learner.set_value_norm_stats({.mean = 1.0, .mean_sq = -1.0, .debias = 0.5}),
                    Catch::Contains("set_value_norm_stats") && Catch::Contains("mean_sq >= 0"));
  PpoConfig bad = small_config();
  bad.value_norm_beta = 1.0;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("value_norm_beta") && Catch::Contains("(0, 1)"));
}

TEST_CASE("ValueNorm with per-agent critics counts live agent columns only", "[unit][algo]") {
  // IPPO, agent 1 dead in odd copies: after one batch μ and σ are the moments of the per-agent
  // GAE returns over the live (agent, step) columns, computed here from the buffer.
  PpoConfig cfg = remarl::ippo_config(small_config());
  cfg.value_norm = true;
  remarl::Mappo ippo(cfg);
  remarl::RolloutBuffer buf(ippo.learner().rollout_spec());
  collect(ippo.learner(), buf, 1, 50);
  Matrix adv, ret;
  remarl::compute_gae(buf.rewards, buf.values, buf.bootstrap_values, buf.last_values, buf.terminated, buf.truncated,
                      {.gamma = cfg.gamma, .lambda = cfg.gae_lambda}, adv, ret);
  double sum = 0, sq = 0, n = 0, all = 0;
  for (Index t = 0; t < ret.cols(); ++t)
    for (Index r = 0; r < ret.rows(); ++r) {
      all += ret(r, t);
      if (!buf.active(t * ret.rows() + r)) continue;
      sum += ret(r, t);
      sq += double(ret(r, t)) * ret(r, t);
      n += 1;
    }
  REQUIRE(n < static_cast<double>(ret.size()));  // some columns are dead
  ippo.learner().set_batch(buf);
  ippo.update();
  const double mu = sum / n;
  CHECK(ippo.learner().value_norm_stats().mu() == Approx(mu).epsilon(1e-6));
  CHECK(ippo.learner().value_norm_stats().sigma() == Approx(std::sqrt(std::max(sq / n - mu * mu, 1e-2))).epsilon(1e-6));
  CHECK(std::abs(all / static_cast<double>(ret.size()) - mu) > 1e-4);  // counting dead columns would differ
}

// ---- An independent reference of ReMAPPO's level 2 (paper eq. 7-8) ------------------------------------

namespace {

using remarl::VectorD;

// Masked log-softmax of one logit column, in double: log π(b) = z_b − log Σ_{avail} exp z.
VectorD masked_log_softmax(const Matrix& logits, Index col, const FlagMatrix& masks, Index mask_col) {
  const Index A = logits.rows();
  double zmax = -std::numeric_limits<double>::infinity();
  for (Index b = 0; b < A; ++b)
    if (masks(b, mask_col)) zmax = std::max(zmax, static_cast<double>(logits(b, col)));
  double sum = 0.0;
  for (Index b = 0; b < A; ++b)
    if (masks(b, mask_col)) sum += std::exp(static_cast<double>(logits(b, col)) - zmax);
  VectorD out(A);
  for (Index b = 0; b < A; ++b)
    out(b) = masks(b, mask_col) ? static_cast<double>(logits(b, col)) - zmax - std::log(sum)
                                : -std::numeric_limits<double>::infinity();
  return out;
}

// log π_θ(a|o) of every buffer agent column (column s·N + i), from the shared actor on [o_i ; e_i].
VectorD reference_log_probs(const remarl::nn::Mlp& actor, const Vector& theta, const remarl::RolloutBuffer& buf) {
  const Index N = buf.spec().num_agents, cols = buf.observations.cols(), d = buf.spec().obs_dim;
  Matrix x = Matrix::Zero(d + N, cols);
  for (Index c = 0; c < cols; ++c) {
    x.col(c).head(d) = buf.observations.col(c);
    x(d + c % N, c) = 1.0f;
  }
  remarl::nn::Mlp::Cache cache;
  const Matrix logits = actor.forward(theta, x, cache);
  VectorD lp(cols);
  for (Index c = 0; c < cols; ++c) lp(c) = masked_log_softmax(logits, c, buf.action_masks, c)(buf.actions(c));
  return lp;
}

// The non-self log factor of eq. 8 per buffer column (s, i): Σ_{j≠i} log π^(1)_j(a_j|o_j) − log π_j(a_j|o_j).
VectorD reference_log_factor(const VectorD& logp_prev, const remarl::RolloutBuffer& buf) {
  const Index N = buf.spec().num_agents, S = logp_prev.size() / N;
  VectorD f = VectorD::Zero(logp_prev.size());
  for (Index s = 0; s < S; ++s)
    for (Index i = 0; i < N; ++i)
      for (Index j = 0; j < N; ++j)
        if (j != i) f(s * N + i) += logp_prev(s * N + j) - static_cast<double>(buf.log_probs(s * N + j));
  return f;
}

// One level of MAPPO's actor update (all epochs × minibatches) from theta0 with a fresh Adam, in
// double wherever the production code is float: the joint ratio r = exp(log π − log π_old + log f),
// the clipped surrogate, the entropy bonus and its gradient through the masked softmax, advantage
// normalisation, the global norm clip and Adam are written out here. Only Mlp forward/backward are
// the library's. The minibatches are perm[mb·M, (mb+1)·M) of each epoch, as the learner's layout.
// The joint ratio's health over one level, counted by reference_level in double: the fractions of
// live sample visits (all epochs) with |r − 1| > ε and with the clipped branch taken.
struct ReferenceHealth {
  double out_of_clip = 0.0, no_grad = 0.0;
  Index visits = 0;
};

Vector reference_level(const PpoConfig& cfg, const remarl::RolloutBuffer& buf, const Matrix& adv,
                       const std::vector<std::vector<Index>>& perms, const Vector& theta0, const VectorD& log_factor,
                       ReferenceHealth* health = nullptr, double factor_clip = -1.0) {
  const Index N = cfg.num_agents, E = cfg.num_envs, S = E * cfg.num_steps, M = S / cfg.num_minibatches;
  const Index A = cfg.n_actions, d = cfg.obs_dim;
  remarl::nn::Mlp actor({d + N, 16, 16, A});
  VectorD theta = theta0.cast<double>(), m = VectorD::Zero(theta.size()), v = VectorD::Zero(theta.size());
  int t = 0;
  for (int ep = 0; ep < cfg.num_epochs; ++ep)
    for (int mb = 0; mb < cfg.num_minibatches; ++mb) {
      Matrix x = Matrix::Zero(d + N, N * M);
      std::vector<Index> src(static_cast<std::size_t>(N * M));
      VectorD a(N * M);
      for (Index q = 0; q < M; ++q)
        for (Index i = 0; i < N; ++i) {
          const Index s = perms[static_cast<std::size_t>(ep)][static_cast<std::size_t>(mb * M + q)];
          const Index j = q * N + i;
          src[static_cast<std::size_t>(j)] = s * N + i;
          x.col(j).head(d) = buf.observations.col(s * N + i);
          x(d + i, j) = 1.0f;
          a(j) = adv(s % E, s / E);
        }
      const double mean = a.mean(), sd = std::sqrt((a.array() - mean).square().mean());
      a = ((a.array() - mean) / (sd + 1e-8)).matrix();
      const Vector theta_f = theta.cast<float>();
      remarl::nn::Mlp::Cache cache;
      const Matrix logits = actor.forward(theta_f, x, cache);
      Matrix dy = Matrix::Zero(A, N * M);
      const double w = 1.0 / static_cast<double>(N * M), eps = cfg.clip_eps;
      for (Index j = 0; j < N * M; ++j) {
        const Index c = src[static_cast<std::size_t>(j)];
        const VectorD lp = masked_log_softmax(logits, j, buf.action_masks, c);
        VectorD p = lp.array().exp().matrix();
        double h = 0.0;
        for (Index b = 0; b < A; ++b)
          if (p(b) > 0) h -= p(b) * lp(b);
        const Index act = buf.actions(c);
        // factor_clip < 0: eq. 8, the clip on the joint ratio. Else our variant: the clip on the
        // self ratio, the factor a weight truncated to [1 − δ, 1 + δ].
        const bool joint = factor_clip < 0.0;
        const double r = std::exp(lp(act) - static_cast<double>(buf.log_probs(c)) + (joint ? log_factor(c) : 0.0));
        const double weight = joint ? 1.0 : std::clamp(std::exp(log_factor(c)), 1.0 - factor_clip, 1.0 + factor_clip);
        // −min(r A, clip(r, 1−ε, 1+ε) A): the gradient flows only through the unclipped branch.
        const bool unclipped = r * a(j) <= std::clamp(r, 1.0 - eps, 1.0 + eps) * a(j);
        const double dloss_dlogp = unclipped ? -weight * r * a(j) : 0.0;
        if (health != nullptr) {
          health->out_of_clip += std::abs(r - 1.0) > eps ? 1.0 : 0.0;
          health->no_grad += unclipped ? 0.0 : 1.0;
          ++health->visits;
        }
        for (Index b = 0; b < A; ++b) {
          if (p(b) == 0) continue;
          const double dlogp = (b == act ? 1.0 : 0.0) - p(b);  // ∂ log π(act) / ∂ z_b
          const double dh = -p(b) * (lp(b) + h);                // ∂ H / ∂ z_b
          dy(b, j) = static_cast<float>(w * (dloss_dlogp * dlogp - cfg.ent_coef * dh));
        }
      }
      Vector g_f = Vector::Zero(theta.size());
      actor.backward(theta_f, cache, dy, g_f);
      VectorD g = g_f.cast<double>();
      const double norm = g.norm(), coef = cfg.max_grad_norm / (norm + 1e-6);
      if (coef < 1.0) g *= coef;
      ++t;  // Adam (Kingma & Ba), bias-corrected, lr annealed: iteration 0 of total_iterations
      const double lr = cfg.lr, b1 = 0.9, b2 = 0.999;
      m = b1 * m + (1.0 - b1) * g;
      v = b2 * v + (1.0 - b2) * g.cwiseAbs2();
      const double step = lr / (1.0 - std::pow(b1, t)), bc2 = std::sqrt(1.0 - std::pow(b2, t));
      theta.array() -= step * m.array() / (v.array().sqrt() / bc2 + cfg.adam_eps);
    }
  if (health != nullptr && health->visits > 0) {
    health->out_of_clip /= static_cast<double>(health->visits);
    health->no_grad /= static_cast<double>(health->visits);
  }
  return theta.cast<float>();
}

}  // namespace

TEST_CASE("ReMappo level 2 matches an independent reference of eq. 8, term by term and in its parameters",
          "[unit][algo][recursion]") {
  // 2 epochs x 2 minibatches with a shuffled layout (the permutations are read from the learner;
  // the shuffle is not what is tested). The reference computes level 1 (MAPPO) and level 2 from
  // θ0, the joint factor Π_{j≠i} π^(1)_j/π_j from the level-1 actor, in double, with its own
  // layout arithmetic. A change that gathered every epoch's factor with epoch 0's index map, or
  // flipped the factor's sign, fails here (checked by hand when the test was written).
  const PpoConfig cfg = small_config();
  REQUIRE(cfg.num_epochs == 2);
  REQUIRE(cfg.num_minibatches == 2);
  remarl::Mappo mappo(cfg);
  remarl::ReMappo<2> remappo(cfg);
  remarl::RolloutBuffer buf(remappo.learner().rollout_spec());
  collect(remappo.learner(), buf);
  const Vector theta0 = remappo.learner().actor_parameters();
  mappo.learner().set_batch(buf);
  remappo.learner().set_batch(buf);
  mappo.update();
  const auto& report = remappo.update();
  REQUIRE(report.stats.size() == 2);
  const PpoLearner& l = remappo.learner();
  const Index N = 2, S = 32, M = S / 2;
  std::vector<std::vector<Index>> perms{l.permutation(0), l.permutation(1)};
  REQUIRE(perms[0] != perms[1]);  // the epochs' layouts differ: an index-map mix-up shows

  Matrix adv, ret;
  team_gae(buf, cfg, adv, ret);
  // Level 1 of the reference is MAPPO (factor 1); it validates the reference itself.
  ReferenceHealth h1, h2;
  const Vector ref1 = reference_level(cfg, buf, adv, perms, theta0, VectorD::Zero(S * N), &h1);
  const Vector& theta1 = mappo.learner().actor_parameters();
  CHECK((ref1 - theta1).cwiseAbs().maxCoeff() < 2e-6);

  // The joint factor from the level-1 actor (MAPPO's result, which is level 1 bit for bit).
  const VectorD log_f = reference_log_factor(reference_log_probs(mappo.learner().actor_network(), theta1, buf), buf);
  REQUIRE(log_f.cwiseAbs().maxCoeff() > 1e-3);  // the level-1 actor moved: the factor is not 1
  // Term by term, in each epoch's layout: chunk c = 0 (gradient_chunks = 1) holds agent i's
  // sample q of minibatch mb at column mb·M·N + i·M + q; it is sample perm[mb·M + q].
  double max_term_err = 0.0;
  for (int ep = 0; ep < 2; ++ep)
    for (int mb = 0; mb < 2; ++mb)
      for (Index i = 0; i < N; ++i)
        for (Index q = 0; q < M; ++q) {
          const Index s = perms[static_cast<std::size_t>(ep)][static_cast<std::size_t>(mb * M + q)];
          const double prod = l.log_factor(ep)(mb * M * N + i * M + q);
          max_term_err = std::max(max_term_err, std::abs(prod - log_f(s * N + i)));
        }
  CHECK(max_term_err < 2e-6);
  CHECK(report.stats[1].max_abs_log_factor == Approx(log_f.cwiseAbs().maxCoeff()).margin(1e-5));

  // The resulting parameters: level 2 restarts from θ0 and the same Adam state.
  const Vector ref2 = reference_level(cfg, buf, adv, perms, theta0, log_f, &h2);
  // Measured: ~1.2e-7 for level 1, the factor terms and level 2 (float vs double rounding).
  CHECK((ref2 - l.actor_parameters()).cwiseAbs().maxCoeff() < 2e-6);
  // ... and level 2 is far from level 1 compared with that tolerance, so the check means something.
  CHECK((ref2 - ref1).cwiseAbs().maxCoeff() > 1e-3);

  // The joint ratio's health (remarl-train's clip_frac_k / no_grad_frac_k columns) against the
  // reference's own count. Float vs double could flip a sample lying within ~1e-6 of 1 ± ε, so
  // one visit of slack (1/128 here); the counts are not trivially 0.
  REQUIRE(h1.visits == 2 * S * N);
  const double one = 1.0 / static_cast<double>(h1.visits);
  CHECK(report.stats[0].clip_fraction == Approx(h1.out_of_clip).margin(one * 1.01));
  CHECK(report.stats[0].no_grad_fraction == Approx(h1.no_grad).margin(one * 1.01));
  CHECK(report.stats[1].clip_fraction == Approx(h2.out_of_clip).margin(one * 1.01));
  CHECK(report.stats[1].no_grad_fraction == Approx(h2.no_grad).margin(one * 1.01));
  CHECK(h2.out_of_clip > h1.out_of_clip);  // the level-1 factor pushes joint ratios out of range
  CHECK(h2.no_grad > 0.0);
  CHECK(report.stats[0].nonfinite == 0);
  CHECK(report.stats[1].nonfinite == 0);
  CHECK(report.stats[1].clamped_log_ratios == 0);
}

TEST_CASE("the joint ratio's health counts non-finite factors and clamped log-ratios", "[unit][algo][recursion]") {
  const PpoConfig cfg = small_config();
  const Index N = 2, S = 32;
  // Behaviour log-probabilities lost to NaN for both agents of sample 0 (a NaN actor cannot get
  // this far: the categorical refuses NaN logits). Each agent's non-self factor then holds the
  // other agent's NaN, and each joint log-ratio its own NaN, while every other sample is finite.
  // A NaN ratio takes the clipped branch of the min (no gradient), so the update completes.
  for (int level : {1, 2}) {
    PpoLearner l(cfg);
    remarl::RolloutBuffer buf(l.rollout_spec());
    collect(l, buf);
    REQUIRE(buf.active.cast<int>().sum() == S * N);  // all alive: the counts below are exact
    buf.log_probs(0) = buf.log_probs(1) = std::numeric_limits<float>::quiet_NaN();  // sample 0, agents 0 and 1
    l.set_batch(buf);
    const Vector prev = l.actor_parameters();
    const remarl::PpoStats st = l.update(prev, level);
    // Level 2: 2 factor entries, plus 2 joint log-ratios in each of the 2 epochs; level 1 has no
    // factor, only the 2 x 2 log-ratios.
    CHECK(st.nonfinite == (level == 2 ? 2 + 2 * 2 : 2 * 2));
    CHECK(std::isfinite(st.max_abs_log_factor));
    CHECK_FALSE(st.finite);  // the loss is NaN: the trainer stops on it
    CHECK(l.actor_parameters().allFinite());
  }
  // A respond-to actor with its parameters scaled up (by 15-60): the logits grow by orders of magnitude
  // and many log-probabilities of the taken actions fall far below -30. The expected count is
  // written from the reference's log factor: each live column with |log f| > 30 is clamped once
  // per epoch, provided no column sits near the edge, where the self ratio (which moves a little
  // during the level) could decide (required: none lies in [28, 32]).
  {
    PpoLearner l(cfg);
    remarl::RolloutBuffer buf(l.rollout_spec());
    collect(l, buf);
    l.set_batch(buf);
    // The first scale (of a fixed list) at which no column lies near the edge.
    Vector prev;
    VectorD log_f;
    Index beyond = 0, edge = 1;
    for (float scale : {30.0f, 20.0f, 40.0f, 15.0f, 60.0f}) {
      prev = scale * l.actor_parameters();
      log_f = reference_log_factor(reference_log_probs(l.actor_network(), prev, buf), buf);
      beyond = edge = 0;
      for (Index c = 0; c < log_f.size(); ++c) {
        beyond += std::abs(log_f(c)) > 30.0 ? 1 : 0;
        edge += std::abs(std::abs(log_f(c)) - 30.0) < 2.0 ? 1 : 0;
      }
      if (edge == 0) break;
    }
    REQUIRE(edge == 0);
    REQUIRE(beyond > 0);
    REQUIRE(beyond < S * N);
    const remarl::PpoStats st = l.update(prev, 2);
    CHECK(st.clamped_log_ratios == 2 * beyond);
    CHECK(st.nonfinite == 0);
    CHECK(st.max_abs_log_factor == Approx(log_f.cwiseAbs().maxCoeff()).epsilon(1e-5));
  }
}

TEST_CASE("ratio_clip kSelfWeighted: level 1 is MAPPO bit for bit, level 2 matches the reference of the variant",
          "[unit][algo][recursion]") {
  // Our variant (docs/algorithms/remappo.md#self-clip): the clip on the self ratio, the non-self
  // factor a weight truncated to [1 − δ, 1 + δ]. Same setting and reference as the eq. 8 test.
  PpoConfig cfg = small_config();
  remarl::Mappo mappo(cfg);
  remarl::ReMappo<2> joint(cfg);
  remarl::RolloutBuffer buf(joint.learner().rollout_spec());
  collect(joint.learner(), buf);
  const Vector theta0 = joint.learner().actor_parameters();
  mappo.learner().set_batch(buf);
  joint.learner().set_batch(buf);
  mappo.update();
  joint.update();
  const Index N = 2, S = 32;
  const Vector& theta1 = mappo.learner().actor_parameters();
  const VectorD log_f = reference_log_factor(reference_log_probs(mappo.learner().actor_network(), theta1, buf), buf);
  // δ = the median |w − 1| of this batch, so that about half of the weights are truncated and
  // half are not: both branches are exercised.
  std::vector<double> dev;
  for (Index c = 0; c < log_f.size(); ++c) dev.push_back(std::abs(std::exp(log_f(c)) - 1.0));
  std::sort(dev.begin(), dev.end());
  const double delta = 0.5 * (dev[dev.size() / 2 - 1] + dev[dev.size() / 2]);
  Index truncated = 0;
  for (double d : dev) truncated += d > delta ? 1 : 0;
  REQUIRE(truncated > 0);
  REQUIRE(truncated < S * N);
  cfg.ratio_clip = remarl::RatioClip::kSelfWeighted;
  cfg.factor_clip = delta;
  remarl::ReMappo<2> variant(cfg);
  REQUIRE(same(variant.learner().actor_parameters(), theta0));  // same seed: the same start
  variant.learner().set_batch(buf);
  const auto& report = variant.update();
  const PpoLearner& l = variant.learner();
  std::vector<std::vector<Index>> perms{l.permutation(0), l.permutation(1)};
  Matrix adv, ret;
  team_gae(buf, cfg, adv, ret);
  ReferenceHealth h;
  const Vector ref2 = reference_level(cfg, buf, adv, perms, theta0, log_f, &h, delta);
  CHECK((ref2 - l.actor_parameters()).cwiseAbs().maxCoeff() < 2e-6);
  // ... and it differs from eq. 8's level 2 and from MAPPO by far more than that.
  CHECK((l.actor_parameters() - joint.learner().actor_parameters()).cwiseAbs().maxCoeff() > 1e-3);
  CHECK((l.actor_parameters() - theta1).cwiseAbs().maxCoeff() > 1e-4);
  // clip_frac counts the self ratio under the variant.
  CHECK(report.stats[1].clip_fraction == Approx(h.out_of_clip).margin(1.01 / static_cast<double>(h.visits)));
  // Level 1 of the variant is MAPPO's update, bit for bit (the weight is exactly 1).
  remarl::ReMappo<1> variant1(cfg);
  variant1.learner().set_batch(buf);
  variant1.update();
  CHECK(same(variant1.learner().actor_parameters(), theta1));
  // δ = 0: every level is MAPPO's update.
  cfg.factor_clip = 0.0;
  remarl::ReMappo<2> delta0(cfg);
  delta0.learner().set_batch(buf);
  delta0.update();
  CHECK(same(delta0.learner().actor_parameters(), theta1));
  cfg.factor_clip = -0.1;
  CHECK_THROWS_WITH(remarl::ReMappo<2>(cfg), Catch::Contains("factor_clip is -0.1"));
}

TEST_CASE("save_learner / load_learner carry the whole PPO state, and the PPO types are distinct", "[unit][algo]") {
  PpoConfig cfg = small_config();
  cfg.value_norm = true;  // its statistics must travel too
  remarl::ReMappo<2> a(cfg);
  remarl::RolloutBuffer buf(a.learner().rollout_spec());
  for (int it = 0; it < 2; ++it) {
    collect(a.learner(), buf, -1, 40 + static_cast<std::uint64_t>(it));
    a.learner().set_batch(buf);
    a.update();
  }
  remarl::CheckpointWriter w;
  remarl::save_learner(w, "ppo/", a);
  const remarl::CheckpointReader r(w.bytes(), "memory");
  remarl::ReMappo<2> b(cfg);  // a fresh learner: differs in everything but the config
  remarl::load_learner(r, "ppo/", b);
  CHECK(b.learner().critic_iteration() == 2);
  CHECK(b.learner().value_norm_stats().debias == a.learner().value_norm_stats().debias);
  collect(a.learner(), buf, -1, 50);
  for (remarl::ReMappo<2>* m : {&a, &b}) {
    m->learner().set_batch(buf);
    m->update();
  }
  CHECK(same(a.learner().actor_parameters(), b.learner().actor_parameters()));
  CHECK(same(a.learner().critic_parameters(), b.learner().critic_parameters()));
  CHECK(a.learner().state().adam.step == b.learner().state().adam.step);
  // A learner of another shape is refused, naming the key; it is left unchanged.
  PpoConfig wide = small_config();
  wide.hidden = {8, 8};
  remarl::ReMappo<2> c(wide);
  const Vector before = c.learner().actor_parameters();
  CHECK_THROWS_WITH(remarl::load_learner(r, "ppo/", c), Catch::Contains("ppo/actor"));
  CHECK(same(c.learner().actor_parameters(), before));

  static_assert(!std::is_same_v<remarl::Mappo, remarl::ReMappo<1>> && !std::is_same_v<remarl::Mappo, remarl::Ippo>);
  static_assert(remarl::Mappo::kCentralizedCritic && !remarl::Ippo::kCentralizedCritic);
  static_assert(!remarl::Mappo::kRecursive && !remarl::ReMappo<1>::kRecursive && remarl::ReMappo<2>::kRecursive);
  static_assert(remarl::ReMappo<3>::kLevels == 3 && remarl::ReMappo<remarl::Dynamic>::kRecursive);
  static_assert(remarl::Mappo::kOnPolicy && remarl::Mappo::kDiscreteActions && remarl::Mappo::kContinuousActions);
  static_assert(remarl::HasLevelUpdate<PpoLearner> && remarl::SavableLearner<PpoLearner>);
  remarl::Ippo ippo(small_config());  // Ippo applies ippo_config itself
  CHECK(ippo.learner().per_agent_values());
}

TEST_CASE("approx_kl's per-sample term expm1(x) - x matches libm over the whole range", "[unit][algo]") {
  // The reference: std::expm1 in long double, minus x (independent of the polynomial). The
  // bound: the series' remainder x^10/10! over the result's x²/2 is 2 x^8 / 10! <= 8.4e-12 for
  // |x| <= 1/4, plus double rounding.
  for (double x = -3.0; x <= 3.0; x += 1.0 / 1024.0 + 1e-9) {
    const long double want = std::expm1(static_cast<long double>(x)) - static_cast<long double>(x);
    const double got = remarl::detail::expm1_minus_x(x);
    CHECK(std::abs(static_cast<long double>(got) - want) <= 1e-11L * want + 1e-300L);
  }
  // Small |x|: x²/2 + x³/6 + x⁴/24 + x⁵/120 (the rest is below a relative |x|⁴/360).
  for (double x : {1e-8, -1e-8, 1e-4, -3e-4}) {
    const double series = x * x / 2 + x * x * x / 6 + x * x * x * x / 24 + x * x * x * x * x / 120;
    CHECK(remarl::detail::expm1_minus_x(x) == Approx(series).epsilon(1e-14));
  }
  CHECK(remarl::detail::expm1_minus_x(0.0) == 0.0);
  CHECK(std::isnan(remarl::detail::expm1_minus_x(std::numeric_limits<double>::quiet_NaN())));
  CHECK(std::isinf(remarl::detail::expm1_minus_x(1000.0)));
}
