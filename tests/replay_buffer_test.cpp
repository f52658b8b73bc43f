// Tests of remarl/buffers/replay_buffer.hpp: ring wrap-around, contents, uniform sampling, flags,
// spec errors, save/load and no allocation after construction.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "alloc_counter.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/train/checkpoint.hpp"

using remarl::Flags;
using remarl::FlagMatrix;
using remarl::Index;
using remarl::Matrix;
using remarl::ReplayBatch;
using remarl::ReplayBuffer;
using remarl::ReplaySpec;
using remarl::Rng;
using remarl::Vector;
using remarl::VectorI;

namespace {

// Transition k (the k-th added, counting from 0) is built from k alone, so its expected contents
// in the ring or a batch are written from the formula, never read back from the buffer.
float rb_obs(Index k, Index agent, Index row, bool next) {
  return static_cast<float>(1000 * k + 100 * agent + row) + (next ? 0.5f : 0.0f);
}
float rb_state(Index k, Index row, bool next) { return static_cast<float>(-1000 * k - row) - (next ? 0.25f : 0.0f); }
float rb_action(Index k, Index agent, Index row) { return 0.001f * static_cast<float>(k) + 0.1f * agent + row; }
int rb_discrete_action(Index k, Index agent, Index n_actions) { return static_cast<int>((k + agent) % n_actions); }
std::uint8_t rb_mask(Index k, Index agent, Index a, bool next) {
  return static_cast<std::uint8_t>((k + agent + a + (next ? 1 : 0)) % 2);
}
float rb_reward(Index k) { return 0.5f * static_cast<float>(k) - 3.0f; }
std::uint8_t rb_terminated(Index k) { return k % 3 == 0 ? 1 : 0; }
std::uint8_t rb_truncated(Index k) { return k % 2 == 0 ? 1 : 0; }  // k % 6 == 0: both set

/// One batched env step's inputs, holding transitions first .. first+E−1.
struct RbStep {
  Matrix obs, next_obs, state, next_state, actions;
  VectorI discrete_actions;
  FlagMatrix masks, next_masks;
  Vector rewards;
  Flags terminated, truncated;

  RbStep(const ReplaySpec& s, Index first) {
    const Index E = s.num_envs, N = s.num_agents;
    obs.resize(s.obs_dim, E * N);
    next_obs.resize(s.obs_dim, E * N);
    state.resize(s.state_dim, E);
    next_state.resize(s.state_dim, E);
    actions.resize(std::max<Index>(s.action_dim, 1), E * N);
    discrete_actions.resize(E * N);
    masks.resize(std::max<Index>(s.n_actions, 1), E * N);
    next_masks.resize(std::max<Index>(s.n_actions, 1), E * N);
    rewards.resize(E);
    terminated.resize(E);
    truncated.resize(E);
    fill(s, first);
  }
  void fill(const ReplaySpec& s, Index first) {
    const Index N = s.num_agents;
    for (Index e = 0; e < s.num_envs; ++e) {
      const Index k = first + e;
      for (Index r = 0; r < s.state_dim; ++r) {
        state(r, e) = rb_state(k, r, false);
        next_state(r, e) = rb_state(k, r, true);
      }
      rewards(e) = rb_reward(k);
      terminated(e) = rb_terminated(k);
      truncated(e) = rb_truncated(k);
      for (Index i = 0; i < N; ++i) {
        for (Index r = 0; r < s.obs_dim; ++r) {
          obs(r, e * N + i) = rb_obs(k, i, r, false);
          next_obs(r, e * N + i) = rb_obs(k, i, r, true);
        }
        for (Index r = 0; r < s.action_dim; ++r) actions(r, e * N + i) = rb_action(k, i, r);
        discrete_actions(e * N + i) = rb_discrete_action(k, i, std::max<Index>(s.n_actions, 1));
        for (Index a = 0; a < s.n_actions; ++a) {
          masks(a, e * N + i) = rb_mask(k, i, a, false);
          next_masks(a, e * N + i) = rb_mask(k, i, a, true);
        }
      }
    }
  }
  void add_to(ReplayBuffer& buf) const {
    if (buf.spec().discrete())
      buf.add(obs, state, discrete_actions, masks, rewards, terminated, truncated, next_obs, next_state, next_masks);
    else
      buf.add(obs, state, actions, rewards, terminated, truncated, next_obs, next_state);
  }
};

/// Checks that column `col` (agent columns col·N + i) of `t` holds transition k, from the formulas.
void rb_require_transition(const remarl::TransitionColumns& t, const ReplaySpec& s, Index col, Index k) {
  const Index N = s.num_agents;
  for (Index r = 0; r < s.state_dim; ++r) {
    REQUIRE(t.states(r, col) == rb_state(k, r, false));
    REQUIRE(t.next_states(r, col) == rb_state(k, r, true));
  }
  REQUIRE(t.rewards(col) == rb_reward(k));
  REQUIRE(t.terminated(col) == rb_terminated(k));
  REQUIRE(t.truncated(col) == rb_truncated(k));
  for (Index i = 0; i < N; ++i) {
    for (Index r = 0; r < s.obs_dim; ++r) {
      REQUIRE(t.observations(r, col * N + i) == rb_obs(k, i, r, false));
      REQUIRE(t.next_observations(r, col * N + i) == rb_obs(k, i, r, true));
    }
    if (s.discrete()) {
      REQUIRE(t.actions(col * N + i) == rb_discrete_action(k, i, s.n_actions));
      for (Index a = 0; a < s.n_actions; ++a) {
        REQUIRE(t.action_masks(a, col * N + i) == rb_mask(k, i, a, false));
        REQUIRE(t.next_action_masks(a, col * N + i) == rb_mask(k, i, a, true));
      }
    } else {
      for (Index r = 0; r < s.action_dim; ++r) REQUIRE(t.continuous_actions(r, col * N + i) == rb_action(k, i, r));
    }
  }
}

ReplaySpec rb_continuous_spec() {
  return {.capacity = 7, .num_envs = 3, .num_agents = 2, .obs_dim = 3, .state_dim = 2, .action_dim = 2};
}
ReplaySpec rb_discrete_spec() {
  return {.capacity = 7, .num_envs = 3, .num_agents = 2, .obs_dim = 3, .state_dim = 2, .n_actions = 4};
}

}  // namespace

TEST_CASE("ReplayBuffer wraps around: size, cursor and the surviving transitions", "[unit][offpolicy]") {
  for (const ReplaySpec& spec : {rb_continuous_spec(), rb_discrete_spec()}) {
    ReplayBuffer buf(spec);
    REQUIRE(buf.size() == 0);
    RbStep(spec, 0).add_to(buf);
    RbStep(spec, 3).add_to(buf);
    REQUIRE(buf.size() == 6);
    REQUIRE(buf.cursor() == 6);
    REQUIRE_FALSE(buf.full());
    RbStep(spec, 6).add_to(buf);  // transitions 6, 7, 8 go to slots 6, 0, 1
    REQUIRE(buf.size() == 7);
    REQUIRE(buf.full());
    REQUIRE(buf.cursor() == 2);
    REQUIRE(buf.num_added() == 9);
    // Slot s holds transition s + 7 for s < 2 (overwritten) and s otherwise.
    for (Index slot = 0; slot < 7; ++slot) rb_require_transition(buf, spec, slot, slot < 2 ? slot + 7 : slot);
    buf.clear();
    REQUIRE(buf.size() == 0);
    REQUIRE(buf.cursor() == 0);
  }
}

TEST_CASE("ReplayBuffer sample copies exactly the sampled transitions, terminated and truncated apart",
          "[unit][offpolicy]") {
  for (const ReplaySpec& spec : {rb_continuous_spec(), rb_discrete_spec()}) {
    ReplayBuffer buf(spec);
    for (Index k = 0; k < 12; k += 3) RbStep(spec, k).add_to(buf);  // 12 transitions, ring of 7
    ReplayBatch batch(spec, 40);
    Rng rng(5);
    buf.sample(rng, batch);
    bool seen_term_only = false, seen_trunc_only = false, seen_both = false;
    for (Index b = 0; b < 40; ++b) {
      const Index slot = batch.indices(b);
      REQUIRE(slot >= 0);
      REQUIRE(slot < 7);
      // 12 added into 7 slots: slots 0..4 hold transitions 7..11, slots 5, 6 hold 5, 6.
      const Index k = slot < 5 ? slot + 7 : slot;
      rb_require_transition(batch, spec, b, k);
      seen_term_only |= batch.terminated(b) == 1 && batch.truncated(b) == 0;
      seen_trunc_only |= batch.terminated(b) == 0 && batch.truncated(b) == 1;
      seen_both |= batch.terminated(b) == 1 && batch.truncated(b) == 1;
    }
    CHECK(seen_term_only);
    CHECK(seen_trunc_only);
    CHECK(seen_both);
  }
}

TEST_CASE("ReplayBuffer samples slots uniformly (chi-square, fixed seed) and only filled ones", "[unit][offpolicy]") {
  const ReplaySpec spec{.capacity = 64, .num_envs = 2, .num_agents = 1, .obs_dim = 1, .state_dim = 1, .action_dim = 1};
  ReplayBuffer buf(spec);
  for (Index k = 0; k < 50; k += 2) RbStep(spec, k).add_to(buf);  // 50 of 64 slots filled
  REQUIRE(buf.size() == 50);
  ReplayBatch batch(spec, 500);
  Rng rng = Rng::stream(2024, 7);
  std::vector<double> counts(50, 0.0);
  const int draws = 100;
  for (int d = 0; d < draws; ++d) {
    buf.sample(rng, batch);
    for (Index b = 0; b < batch.batch_size(); ++b) {
      REQUIRE(batch.indices(b) < 50);  // never an unfilled slot
      counts[static_cast<std::size_t>(batch.indices(b))] += 1;
    }
  }
  const double expected = draws * 500.0 / 50.0;
  double chi2 = 0;
  for (double c : counts) chi2 += (c - expected) * (c - expected) / expected;
  // Under uniformity chi2 ~ chi-square(df = 49): mean df, sd sqrt(2 df). Six sd above the mean is
  // exceeded with probability < 1e-6, so this fails only for a real bias.
  const double df = 49.0;
  CHECK(chi2 < df + 6.0 * std::sqrt(2.0 * df));
  // A grossly non-uniform sampler (e.g. only the newest slots) gives chi2 in the thousands.
  CHECK(chi2 > 0.0);
}

TEST_CASE("ReplaySpec and ReplayBuffer name the bad field or shape", "[unit][offpolicy]") {
  using Catch::Matchers::Contains;
  const ReplaySpec ok = rb_continuous_spec();
  auto bad = [&](auto edit) {
    ReplaySpec s = ok;
    edit(s);
    return s;
  };
  REQUIRE_NOTHROW(ok.validate());
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.capacity = 0; }).validate(), Contains("capacity is 0"));
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.num_envs = 0; }).validate(), Contains("num_envs is 0"));
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.num_envs = 8; }).validate(), Contains("num_envs <= capacity"));
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.num_agents = 0; }).validate(), Contains("num_agents is 0"));
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.obs_dim = -1; }).validate(), Contains("obs_dim is -1"));
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.state_dim = 0; }).validate(), Contains("state_dim is 0"));
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.n_actions = 3; }).validate(), Contains("exactly one > 0"));
  REQUIRE_THROWS_WITH(bad([](ReplaySpec& s) { s.action_dim = 0; }).validate(), Contains("exactly one > 0"));
  REQUIRE_THROWS_AS(ReplayBuffer(bad([](ReplaySpec& s) { s.capacity = 0; })), remarl::Error);
  REQUIRE_THROWS_WITH(ReplayBatch(ok, 0), Contains("batch_size is 0"));

  ReplayBuffer buf(ok);
  RbStep step(ok, 0);
  Matrix short_obs = step.obs.leftCols(5);
  REQUIRE_THROWS_WITH(buf.add(short_obs, step.state, step.actions, step.rewards, step.terminated, step.truncated,
                              step.next_obs, step.next_state),
                      Contains("observations has shape 3 x 5, expected 3 x 6"));
  Vector per_agent_rewards(6);
  per_agent_rewards.setZero();
  REQUIRE_THROWS_WITH(buf.add(step.obs, step.state, step.actions, per_agent_rewards, step.terminated, step.truncated,
                              step.next_obs, step.next_state),
                      Contains("rewards has shape 6 x 1, expected 3 x 1"));
  REQUIRE_THROWS_WITH(buf.add(step.obs, step.state, step.discrete_actions, step.masks, step.rewards, step.terminated,
                              step.truncated, step.next_obs, step.next_state, step.next_masks),
                      Contains("holds continuous actions"));
  ReplayBatch batch(ok, 4);
  Rng rng(1);
  REQUIRE_THROWS_WITH(buf.sample(rng, batch), Contains("empty"));
  step.add_to(buf);
  ReplayBatch other(rb_discrete_spec(), 4);
  REQUIRE_THROWS_WITH(buf.sample(rng, other), Contains("another ReplaySpec"));
}

TEST_CASE("ReplaySpec bytes_per_transition counts every stored value", "[unit][offpolicy]") {
  // Continuous, N = 2, obs 3, state 2, action 2: floats 2·2·3 + 2·2 + 2·2 + 1 = 21 → 84 bytes, +2 flags.
  CHECK(rb_continuous_spec().bytes_per_transition() == 86);
  // Discrete, n_actions 4: floats 12 + 4 + 1 = 17 → 68, int32 actions 8, masks 2·2·4 = 16, flags 2.
  CHECK(rb_discrete_spec().bytes_per_transition() == 94);
  ReplayBuffer buf(rb_continuous_spec());
  CHECK(buf.bytes() == 7 * 86);
}

TEST_CASE("ReplayBuffer save/load round trip is bit-exact and continues identically", "[unit][offpolicy]") {
  for (const ReplaySpec& spec : {rb_continuous_spec(), rb_discrete_spec()}) {
    ReplayBuffer a(spec);
    for (Index k = 0; k < 9; k += 3) RbStep(spec, k).add_to(a);
    remarl::CheckpointWriter w;
    a.save(w, "replay/");
    const remarl::CheckpointReader r(w.bytes(), "memory");
    ReplayBuffer b(spec);
    RbStep(spec, 100).add_to(b);  // stale contents that load must replace
    b.load(r, "replay/");
    REQUIRE(b.size() == a.size());
    REQUIRE(b.cursor() == a.cursor());
    REQUIRE(b.num_added() == a.num_added());
    const Index n = a.size(), na = n * spec.num_agents;
    REQUIRE(b.observations.leftCols(na) == a.observations.leftCols(na));
    REQUIRE(b.next_observations.leftCols(na) == a.next_observations.leftCols(na));
    REQUIRE(b.states.leftCols(n) == a.states.leftCols(n));
    REQUIRE(b.next_states.leftCols(n) == a.next_states.leftCols(n));
    REQUIRE(b.rewards.head(n) == a.rewards.head(n));
    REQUIRE(b.terminated.head(n) == a.terminated.head(n));
    REQUIRE(b.truncated.head(n) == a.truncated.head(n));
    if (spec.discrete()) {
      REQUIRE(b.actions.head(na) == a.actions.head(na));
      REQUIRE(b.action_masks.leftCols(na) == a.action_masks.leftCols(na));
      REQUIRE(b.next_action_masks.leftCols(na) == a.next_action_masks.leftCols(na));
    } else {
      REQUIRE(b.continuous_actions.leftCols(na) == a.continuous_actions.leftCols(na));
    }
    // Resume: the same next add and the same sampler stream give the same batches.
    RbStep(spec, 9).add_to(a);
    RbStep(spec, 9).add_to(b);
    ReplayBatch ba(spec, 16), bb(spec, 16);
    Rng ra(3), rb(3);
    a.sample(ra, ba);
    b.sample(rb, bb);
    REQUIRE(ba.indices == bb.indices);
    REQUIRE(ba.observations == bb.observations);
    REQUIRE(ba.rewards == bb.rewards);

    ReplaySpec bigger = spec;
    bigger.capacity = 8;
    ReplayBuffer c(bigger);
    REQUIRE_THROWS_WITH(c.load(r, "replay/"), Catch::Matchers::Contains("capacity' is 7 vs expected 8"));
  }
}

TEST_CASE("ReplayBuffer add and sample allocate nothing after construction", "[unit][offpolicy][no-malloc]") {
  for (const ReplaySpec& spec : {rb_continuous_spec(), rb_discrete_spec()}) {
    ReplayBuffer buf(spec);
    ReplayBatch batch(spec, 32);
    const RbStep step(spec, 0);
    Rng rng(11);
    remarl_test::AllocationScope scope;
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(false);
#endif
    for (int s = 0; s < 5; ++s) {
      step.add_to(buf);
      buf.sample(rng, batch);
    }
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(true);
#endif
    REQUIRE(scope.count() == 0);
  }
}
