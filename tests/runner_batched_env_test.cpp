// remarl::BatchedEnv (envs/single_env_adapter.hpp): a user-style single-copy game, batched and
// auto-reset by the adapter, against the hand-batched CoordinationGame of the tests, step by step.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cstdint>

#include "coordination_game.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/envs/single_env_adapter.hpp"

using remarl::EnvStep;
using remarl::FlagMatrix;
using remarl::Flags;
using remarl::Index;
using remarl::Matrix;
using remarl::Rng;
using remarl::Vector;
using remarl::VectorI;

namespace {

/// ONE copy of the coordination game (tests/coordination_game.hpp, without dead agents), written as
/// a user would: its own episode state, no batch, no auto-reset, no final observations.
class OneCoordination {
 public:
  OneCoordination(Index agents, Index contexts, Index actions, Index horizon, bool terminate)
      : n_(agents), contexts_(contexts), actions_(actions), horizon_(horizon), terminate_(terminate) {}
  Index num_agents() const { return n_; }
  Index obs_dim() const { return contexts_ + 1; }
  Index state_dim() const { return contexts_ + 2; }
  Index n_actions() const { return actions_; }

  void reset(Rng& rng) {
    t_ = 0;
    score_ = 0;
    last_ = 0.0f;
    ctx_ = static_cast<Index>(rng.below(static_cast<std::uint64_t>(contexts_)));
  }
  void observe(Eigen::Ref<Matrix> obs, Eigen::Ref<Vector> state) const {
    const float frac = static_cast<float>(t_) / static_cast<float>(horizon_);
    obs.setZero();
    obs.row(ctx_).setOnes();
    obs.row(contexts_).setConstant(frac);
    state.setZero();
    state(ctx_) = 1.0f;
    state(contexts_) = frac;
    state(contexts_ + 1) = last_;
  }
  void action_masks(Eigen::Ref<FlagMatrix> m) const {
    m.setOnes();
    if (ctx_ % 2 == 1) m.row(0).setZero();
  }
  EnvStep step(const Eigen::Ref<const VectorI>& a, Eigen::Ref<Vector> rewards, Rng& rng) {
    const Index target = 1 + (ctx_ * 2) % (actions_ - 1);
    bool agree = true, hit = true;
    for (Index i = 0; i < n_; ++i) {
      agree &= a(i) == a(0);
      hit &= a(i) == target;
    }
    last_ = agree && hit ? 1.0f : 0.0f;
    rewards.setConstant(last_);
    score_ += last_ > 0 ? 1 : 0;
    ++t_;
    ctx_ = static_cast<Index>(rng.below(static_cast<std::uint64_t>(contexts_)));
    const bool term = terminate_ && !agree;
    const bool trunc = !term && t_ >= horizon_;
    return {.terminated = term, .truncated = trunc, .success = trunc && score_ == horizon_};
  }

 private:
  Index n_, contexts_, actions_, horizon_;
  bool terminate_;
  Index t_ = 0, score_ = 0, ctx_ = 0;
  float last_ = 0.0f;
};

static_assert(remarl::SingleCopyEnv<OneCoordination>);
static_assert(remarl::DiscreteMultiAgentEnv<remarl::BatchedEnv<OneCoordination>>);

template <class A, class B>
bool batched_same(const A& a, const B& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() && (a.array() == b.array()).all();
}

}  // namespace

TEST_CASE("BatchedEnv of a single-copy game equals the hand-batched game, final observations and masks included",
          "[unit][env]") {
  for (const bool terminate : {true, false}) {
    INFO("terminate_on_miscoordination " << terminate);
    const remarl_test::CoordinationGame::Config cfg{.num_envs = 5, .num_agents = 2, .contexts = 3, .n_actions = 4,
                                                    .horizon = 4, .terminate_on_miscoordination = terminate};
    remarl_test::CoordinationGame ref(cfg);
    remarl::BatchedEnv<OneCoordination> env(OneCoordination(2, 3, 4, 4, terminate), cfg.num_envs);
    ref.reset(17);
    env.reset(17);
    Rng pick(3);
    Index ended = 0, truncated = 0;
    for (int t = 0; t < 60; ++t) {
      INFO("step " << t);
      REQUIRE(batched_same(env.observations(), ref.observations()));
      REQUIRE(batched_same(env.state(), ref.state()));
      REQUIRE(batched_same(env.action_masks(), ref.action_masks()));
      VectorI a(cfg.num_envs * 2);
      for (Index c = 0; c < a.size(); ++c) {
        // Mostly the context's target (so episodes also run to the time limit), never a masked action.
        const Index target = ref.target(ref.context(c / 2));
        a(c) = pick.uniform() < 0.8 ? target : 1 + static_cast<Index>(pick.below(3));
      }
      ref.step(a);
      env.step(a);
      REQUIRE(batched_same(env.rewards(), ref.rewards()));
      REQUIRE(batched_same(env.terminated(), ref.terminated()));
      REQUIRE(batched_same(env.truncated(), ref.truncated()));
      REQUIRE(batched_same(env.success(), ref.success()));
      REQUIRE(batched_same(env.agent_active(), ref.agent_active()));
      for (Index e = 0; e < cfg.num_envs; ++e) {
        if (!ref.terminated()(e) && !ref.truncated()(e)) continue;
        ++ended;
        truncated += ref.truncated()(e);
        CHECK(batched_same(env.final_observations().middleCols(e * 2, 2), ref.final_observations().middleCols(e * 2, 2)));
        CHECK(batched_same(env.final_state().col(e), ref.final_state().col(e)));
      }
    }
    CHECK(ended > 10);  // both kinds of episode end were exercised
    CHECK(truncated > 3);
    if (terminate) CHECK(ended > truncated);
  }
}

TEST_CASE("BatchedEnv's time limit truncates, and bad settings are clear errors", "[unit][env][errors]") {
  // A never-ending copy (no terminate, horizon beyond the limit): the adapter's limit of 3 steps ends it.
  remarl::BatchedEnv<OneCoordination> env(OneCoordination(2, 3, 4, 100, false), 2, 3);
  env.reset(1);
  const VectorI a = VectorI::Ones(4);
  for (int t = 1; t <= 6; ++t) {
    const Matrix before = env.observations();
    env.step(a);
    const bool cut = t % 3 == 0;
    CHECK(env.truncated()(0) == (cut ? 1 : 0));
    CHECK(env.terminated()(0) == 0);
    if (cut) CHECK(env.observations()(3, 0) == 0.0f);  // elapsed fraction restarts: a new episode
  }
  using Catch::Contains;
  CHECK_THROWS_WITH((remarl::BatchedEnv<OneCoordination>(OneCoordination(2, 3, 4, 4, true), 0)),
                    Contains("num_envs = 0, expected >= 1"));
  CHECK_THROWS_WITH(env.step(VectorI::Ones(3)), Contains("remarl::BatchedEnv::step"));
}
