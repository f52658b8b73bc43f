// The off-policy level step as an option (issue 36 items 1, 2, 4): LevelStep::kGradient (the
// paper's eq. 2 for the levels below K, the optimiser's step at K) against a hand-sequenced
// optimiser-mode learner, bit for bit; K = 1 unchanged; the level diagnostics (grad_change,
// others_change, effect) against their definitions; MaddpgOthers::kPolicy.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <utility>

#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/train/checkpoint.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::OffPolicyConfig;
using remarl::ReplayBatch;
using remarl::Rng;
using remarl::Vector;

namespace {

constexpr Index kOlsN = 2, kOlsO = 3, kOlsS = 4, kOlsA = 2, kOlsB = 8;

OffPolicyConfig ols_config(remarl::LevelStep step) {
  OffPolicyConfig c;
  c.num_agents = kOlsN;
  c.obs_dim = kOlsO;
  c.state_dim = kOlsS;
  c.action_dim = kOlsA;
  c.actor_hidden = {8, 6};
  c.critic_hidden = {8, 6};
  c.batch_size = kOlsB;
  c.max_grad_norm = 0.5;
  c.tau = 0.1;
  c.seed = 19;
  c.level_step = step;
  c.level_lr = 0.3;
  return remarl::facmac_config(c);
}

ReplayBatch ols_batch(std::uint64_t seed) {
  const remarl::ReplaySpec spec{.capacity = 100, .num_envs = 1, .num_agents = kOlsN, .obs_dim = kOlsO,
                                .state_dim = kOlsS, .n_actions = 0, .action_dim = kOlsA};
  ReplayBatch b(spec, kOlsB);
  Rng rng(seed);
  for (Matrix* m : {&b.observations, &b.next_observations, &b.states, &b.next_states, &b.continuous_actions})
    for (Index i = 0; i < m->size(); ++i) m->data()[i] = static_cast<float>(rng.uniform(-1, 1));
  for (Index t = 0; t < kOlsB; ++t) {
    b.rewards(t) = static_cast<float>(rng.uniform(-1, 1));
    b.terminated(t) = t % 3 == 0 ? 1 : 0;
  }
  return b;
}

/// MADDPG's configs under the gradient and the optimizer level step, both with max_grad_norm = `clip`.
std::pair<OffPolicyConfig, OffPolicyConfig> ols_maddpg_clipped(double clip) {
  OffPolicyConfig cg = remarl::maddpg_config(ols_config(remarl::LevelStep::kGradient));
  OffPolicyConfig co = remarl::maddpg_config(ols_config(remarl::LevelStep::kOptimizer));
  cg.max_grad_norm = co.max_grad_norm = clip;
  return {cg, co};
}

remarl::FacmacLearner<> ols_learner(const OffPolicyConfig& c) { return {c, remarl::make_facmac_critic(c, 4, 5)}; }

double ols_norm(const Vector& v) {
  double sq = 0;
  for (Index j = 0; j < v.size(); ++j) sq += static_cast<double>(v(j)) * static_cast<double>(v(j));
  return std::sqrt(sq);
}

}  // namespace

TEST_CASE("Level step 'gradient' with K = 1 is the optimiser's step, bit for bit", "[unit][offpolicy]") {
  remarl::Recursion<1, remarl::FacmacLearner<>> opt(ols_config(remarl::LevelStep::kOptimizer),
                                                     remarl::make_facmac_critic(ols_config(remarl::LevelStep::kOptimizer), 4, 5));
  remarl::Recursion<1, remarl::FacmacLearner<>> grad(ols_config(remarl::LevelStep::kGradient),
                                                      remarl::make_facmac_critic(ols_config(remarl::LevelStep::kGradient), 4, 5));
  for (std::uint64_t it = 0; it < 3; ++it) {
    const ReplayBatch b = ols_batch(it);
    opt.learner().set_batch(b);
    grad.learner().set_batch(b);
    opt.update();
    grad.update();
  }
  CHECK(opt.learner().actor_parameters() == grad.learner().actor_parameters());
  CHECK(opt.learner().critic_parameters() == grad.learner().critic_parameters());
}

TEST_CASE("Level step 'gradient', K = 2: level 1 is theta - eta grad, level 2 the optimiser's step against it",
          "[unit][offpolicy]") {
  for (const int inner : {1, 2}) {
    CAPTURE(inner);
    OffPolicyConfig cg = ols_config(remarl::LevelStep::kGradient);
    cg.level_inner_steps = inner;
    remarl::Recursion<2, remarl::FacmacLearner<>> re(cg, remarl::make_facmac_critic(cg, 4, 5));
    remarl::FacmacLearner<> bare = ols_learner(ols_config(remarl::LevelStep::kOptimizer));  // the same init
    REQUIRE(bare.actor_parameters() == re.learner().actor_parameters());
    const ReplayBatch b = ols_batch(7);
    re.learner().set_batch(b);
    bare.set_batch(b);
    const auto& report = re.update();
    // By hand with the optimiser-mode learner: its level-1 gradient at θ (the pre-clip sum,
    // whatever step follows), θ^(1) = θ − η g(θ) (then, with two inner steps, − η g(θ')), with
    // FACMAC's level 1 at every θ' (every agent's current action), then level 2's Adam step.
    bare.begin_update();
    const auto s0 = bare.state();
    const auto eta = static_cast<float>(cg.level_lr);
    Vector theta1 = s0.actor;
    Vector g1;
    for (int k = 0; k < inner; ++k) {
      bare.restore(s0);
      bare.actor_parameters() = theta1;
      bare.update(bare.policies(), 1);
      if (k == 0) g1 = bare.actor_gradient();
      theta1.noalias() -= eta * bare.actor_gradient();
    }
    bare.restore(s0);
    bare.update(theta1, 2);
    const Vector g2 = bare.actor_gradient();
    bare.end_update();
    CHECK(re.learner().actor_parameters() == bare.actor_parameters());
    CHECK(re.learner().target_actor_parameters() == bare.target_actor_parameters());
    REQUIRE(report.step_sizes.size() == 2);
    Vector d1 = theta1 - s0.actor;
    CHECK(report.step_sizes[0] == Approx(ols_norm(d1)).epsilon(1e-5));
    // One Adam step in all (level 1 took none).
    CHECK(re.learner().state().adam.step == 1);
    // Diagnostics: ‖g_2 − g_1‖/‖g_1‖ and the RMS change of the others' actions, μ_θ1(o) − μ_θ(o).
    const auto& st = report.stats;
    CHECK(std::isnan(st[0].grad_change));
    CHECK(std::isnan(st[0].others_change));
    const Vector dg = g2 - g1;
    CHECK(st[1].grad_change == Approx(ols_norm(dg) / ols_norm(g1)).epsilon(1e-5));
    CHECK(st[1].grad_change > 0);
    auto actor = re.learner().actor();
    const Matrix mu0 = actor.forward(s0.actor, b.observations), mu1 = actor.forward(theta1, b.observations);
    const Matrix da = mu1 - mu0;
    CHECK(st[1].others_change == Approx(ols_norm(Eigen::Map<const Vector>(da.data(), da.size())) /
                                        std::sqrt(static_cast<double>(da.size())))
                                     .epsilon(1e-5));
    // The effect of recursion on the committed step: against the plain learner's step on this
    // batch, FACMAC's level 1 with the optimiser from the same θ and moments (g_1, clipped).
    // (A second optimiser-mode learner of the same init and batch: its critic step is bare's.)
    remarl::FacmacLearner<> fresh = ols_learner(ols_config(remarl::LevelStep::kOptimizer));
    fresh.set_batch(b);
    fresh.begin_update();
    fresh.update(fresh.policies(), 1);
    const Vector plain = fresh.actor_parameters();
    const Vector theta2 = re.learner().actor_parameters();
    CHECK(std::isnan(st[0].effect));
    const Vector gap = theta2 - plain, plain_step = plain - s0.actor;
    CHECK(st[1].effect == Approx(ols_norm(gap) / ols_norm(plain_step)).epsilon(1e-5));
    CHECK(st[1].effect > 0);
  }
}

TEST_CASE("Level effect under the optimiser rule is level_step_k / level_step_1 at K = 2, and K = 3's levels",
          "[unit][offpolicy]") {
  // With LevelStep::kOptimizer every level is the optimiser's step from θ and the same moments,
  // so θ^(1) is θ^plain: level 2's effect is ‖θ^(2) − θ^(1)‖ / ‖θ^(1) − θ‖ from Recursion's own
  // step sizes (summed independently, in double). At K = 3 level 3's effect is its distance to
  // θ^(1), which the triangle inequality bounds by level_step_2 + level_step_3. MADDPG's central
  // critic makes the levels differ by far more than float rounding.
  OffPolicyConfig co = remarl::maddpg_config(ols_config(remarl::LevelStep::kOptimizer));
  remarl::Recursion<3, remarl::MaddpgLearner> re(co, remarl::make_maddpg_critic(co));
  for (std::uint64_t it = 0; it < 2; ++it) {
    const ReplayBatch b = ols_batch(11 + it);
    re.learner().set_batch(b);
    const auto& report = re.update();
    REQUIRE(report.step_sizes.size() == 3);
    const auto& st = report.stats;
    CHECK(std::isnan(st[0].effect));
    CHECK(st[1].effect == Approx(report.step_sizes[1] / report.step_sizes[0]).epsilon(1e-5));
    CHECK(st[1].effect > 1e-3);
    CHECK(st[2].effect > 0);
    CHECK(st[2].effect * report.step_sizes[0] <= (report.step_sizes[1] + report.step_sizes[2]) * (1 + 1e-6));
  }
  // Recursion<2> under the optimiser rule: level 2 is the last level there.
  remarl::Recursion<2, remarl::MaddpgLearner> re2(co, remarl::make_maddpg_critic(co));
  const ReplayBatch b = ols_batch(3);
  re2.learner().set_batch(b);
  const auto& r2 = re2.update();
  CHECK(r2.stats[1].effect == Approx(r2.step_sizes[1] / r2.step_sizes[0]).epsilon(1e-5));
}

TEST_CASE("MADDPG's level 1 with the others' policy actions is level 2 against the current actors", "[unit][offpolicy]") {
  OffPolicyConfig c = remarl::maddpg_config(ols_config(remarl::LevelStep::kOptimizer));
  OffPolicyConfig cp = c;
  cp.maddpg_others = remarl::MaddpgOthers::kPolicy;
  remarl::MaddpgLearner buffer(c, remarl::make_maddpg_critic(c)), policy(cp, remarl::make_maddpg_critic(cp));
  const ReplayBatch b = ols_batch(3);
  buffer.set_batch(b);
  policy.set_batch(b);
  buffer.begin_update();
  policy.begin_update();
  const auto s0 = buffer.state();
  buffer.update(buffer.policies(), 1);
  const Vector g_buffer = buffer.actor_gradient();
  buffer.restore(s0);
  buffer.update(s0.actor, 2);  // level 2 against θ itself: a_-i = μ_θ(o_-i)
  policy.update(policy.policies(), 1);
  CHECK(policy.actor_gradient() == buffer.actor_gradient());
  CHECK(policy.actor_parameters() == buffer.actor_parameters());
  const Vector d = policy.actor_gradient() - g_buffer;
  CHECK(ols_norm(d) > 1e-3 * ols_norm(g_buffer));  // the buffer-to-policy switch changes the step
}

TEST_CASE("Level diagnostics compare pre-clip gradients when the clip is active", "[unit][offpolicy]") {
  // The clip scales the summed gradient in place; level 1 of `gradient` is never clipped and
  // level 2 (Adam's step) is: the diagnostics must compare the gradients before the clip.
  constexpr double kClip = 1e-4;
  // (MADDPG: its central critic makes g_2 differ from g_1 by O(1), far above the float rounding
  // of the pre-clip reconstruction below.)
  const auto [cg, co] = ols_maddpg_clipped(kClip);
  remarl::Recursion<2, remarl::MaddpgLearner> re(cg, remarl::make_maddpg_critic(cg));
  remarl::MaddpgLearner bare(co, remarl::make_maddpg_critic(co));
  const ReplayBatch b = ols_batch(5);
  re.learner().set_batch(b);
  bare.set_batch(b);
  const auto& report = re.update();
  // By hand: the pre-clip gradients are the clipped ones times grad_norm / max_grad_norm.
  bare.begin_update();
  const auto s0 = bare.state();
  const auto a1 = bare.update(bare.policies(), 1);
  REQUIRE(a1.grad_norm > 10 * kClip);  // the clip is active
  const Eigen::VectorXd g1 = bare.actor_gradient().cast<double>() * (a1.grad_norm / kClip);
  const Vector theta1 = (s0.actor.cast<double>() - cg.level_lr * g1).cast<float>();
  bare.restore(s0);
  const auto a2 = bare.update(theta1, 2);
  REQUIRE(a2.grad_norm > 10 * kClip);
  const Eigen::VectorXd g2 = bare.actor_gradient().cast<double>() * (a2.grad_norm / kClip);
  CHECK(report.stats[0].grad_norm == Approx(g1.norm()).epsilon(1e-4));
  CHECK(report.step_sizes[0] == Approx(cg.level_lr * g1.norm()).epsilon(1e-4));
  CHECK(report.stats[1].grad_change > 1e-2);
  CHECK(report.stats[1].grad_change == Approx((g2 - g1).norm() / g1.norm()).epsilon(1e-3));
}

TEST_CASE("Level effect against the plain learner's step mid-training, with the clip active", "[unit][offpolicy]") {
  // After two iterations Adam's moments are not zero, so its step depends on the gradient's
  // scale and the clip matters: θ^plain must be the optimiser's step with g_1 clipped by its own
  // norm. The plain learner here is an optimiser-mode MADDPG (K = 1) loaded from the recursive
  // learner's checkpoint before the third iteration (same critic step, same moments).
  constexpr double kClip = 1e-3;
  const auto [cg, co] = ols_maddpg_clipped(kClip);
  remarl::Recursion<2, remarl::MaddpgLearner> re(cg, remarl::make_maddpg_critic(cg));
  for (std::uint64_t it = 0; it < 2; ++it) {
    const ReplayBatch b = ols_batch(21 + it);
    re.learner().set_batch(b);
    re.update();
  }
  // The whole learner (critic, targets, both Adam states, counters) through a checkpoint.
  remarl::CheckpointWriter w;
  remarl::save_learner(w, "learner/", re);
  remarl::Recursion<1, remarl::MaddpgLearner> plain_learner(co, remarl::make_maddpg_critic(co));
  const remarl::CheckpointReader r(w.bytes(), "in-memory checkpoint");
  remarl::load_learner(r, "learner/", plain_learner);
  const ReplayBatch b = ols_batch(23);
  re.learner().set_batch(b);
  plain_learner.learner().set_batch(b);
  const Vector theta = re.learner().actor_parameters();
  const auto& report = re.update();
  const auto& p1 = plain_learner.update();
  REQUIRE(p1.stats[0].grad_norm > 10 * kClip);  // the clip is active
  // The same critic, batch and g_1 (level 1 of `gradient` takes its norm in float, the clip in double).
  CHECK(p1.stats[0].grad_norm == Approx(report.stats[0].grad_norm).epsilon(1e-6));
  const Vector plain = plain_learner.learner().actor_parameters();
  const Vector gap = re.learner().actor_parameters() - plain, plain_step = plain - theta;
  CHECK(report.stats[1].effect == Approx(ols_norm(gap) / ols_norm(plain_step)).epsilon(1e-5));
  CHECK(report.stats[1].effect > 1e-3);
}
