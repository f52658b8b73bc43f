// Tests of remarl/buffers/episode_buffer.hpp: layout of committed and sampled episodes, padding,
// terminated vs truncated ends, the ring, sampling from an explicit Rng, bit-exact save / load.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/train/checkpoint.hpp"

namespace episode_buffer_test {

using remarl::EpisodeBatch;
using remarl::EpisodeBuffer;
using remarl::EpisodeSpec;
using remarl::FlagMatrix;
using remarl::Flags;
using remarl::Index;
using remarl::Matrix;
using remarl::Vector;
using remarl::VectorI;

constexpr Index kE = 2, kN = 2, kD = 3, kS = 2, kA = 4, kT = 3;

EpisodeSpec spec(Index capacity = 4) {
  return {.capacity = capacity, .max_steps = kT, .num_envs = kE, .num_agents = kN, .obs_dim = kD, .state_dim = kS,
          .n_actions = kA};
}

/// A recognisable value for (copy e, global step g, agent i, row r): obs 1000·e + 100·g + 10·i + r.
float obs_value(Index e, Index g, Index i, Index r) { return static_cast<float>(1000 * e + 100 * g + 10 * i + r); }

/// One batched step g: copy ends flags as given; final obs = obs_value(e, g + 50, ...).
void add(EpisodeBuffer& buf, Index g, Flags term, Flags trunc) {
  Matrix obs(kD, kE * kN), fin(kD, kE * kN), st(kS, kE), fst(kS, kE);
  FlagMatrix masks = FlagMatrix::Ones(kA, kE * kN), fmasks = FlagMatrix::Ones(kA, kE * kN);
  VectorI act(kE * kN);
  Vector rw(kE);
  for (Index e = 0; e < kE; ++e) {
    for (Index i = 0; i < kN; ++i) {
      for (Index r = 0; r < kD; ++r) {
        obs(r, e * kN + i) = obs_value(e, g, i, r);
        fin(r, e * kN + i) = obs_value(e, g + 50, i, r);
      }
      act(e * kN + i) = static_cast<int>((g + e + i) % kA);
      masks((g + i) % kA, e * kN + i) = 0;
      fmasks(0, e * kN + i) = 0;
    }
    for (Index r = 0; r < kS; ++r) {
      st(r, e) = static_cast<float>(-(1000 * e + 100 * g + r));
      fst(r, e) = static_cast<float>(-(1000 * e + 100 * (g + 50) + r));
    }
    rw(e) = static_cast<float>(0.5 * static_cast<double>(g) + static_cast<double>(e));
  }
  buf.add_step(obs, masks, st, act, rw, term, trunc, fin, fst, fmasks);
}

Flags flags(int a, int b) {
  Flags f(2);
  f << static_cast<std::uint8_t>(a), static_cast<std::uint8_t>(b);
  return f;
}


TEST_CASE("EpisodeBuffer commits padded episodes with the final observation at step L", "[unit][offpolicy]") {
  EpisodeBuffer buf(spec());
  // Copy 0: steps g = 0, 1, terminated at g = 1 (length 2). Copy 1: g = 0, 1, 2, truncated at g = 2 (length 3).
  add(buf, 0, flags(0, 0), flags(0, 0));
  add(buf, 1, flags(1, 0), flags(0, 0));
  REQUIRE(buf.size() == 1);
  REQUIRE(buf.open_steps(0) == 0);
  REQUIRE(buf.open_steps(1) == 2);
  add(buf, 2, flags(0, 0), flags(0, 1));
  REQUIRE(buf.size() == 2);
  REQUIRE(buf.open_steps(0) == 1);  // copy 0's next episode started at g = 2
  const Index t1 = kT + 1;
  // Slot 0 = copy 0's episode: obs at t = 0, 1 are steps 0, 1; t = 2 is the final obs of step 1; t = 3 padding.
  REQUIRE(buf.lengths(0) == 2);
  for (Index i = 0; i < kN; ++i)
    for (Index r = 0; r < kD; ++r) {
      CHECK(buf.observations(r, (0 * t1 + 0) * kN + i) == obs_value(0, 0, i, r));
      CHECK(buf.observations(r, (0 * t1 + 1) * kN + i) == obs_value(0, 1, i, r));
      CHECK(buf.observations(r, (0 * t1 + 2) * kN + i) == obs_value(0, 51, i, r));
      CHECK(buf.observations(r, (0 * t1 + 3) * kN + i) == 0.0f);
    }
  CHECK(buf.action_masks(0, (0 * t1 + 2) * kN) == 0);   // the final masks are stored at L
  CHECK(buf.action_masks(1, (0 * t1 + 1) * kN + 0) == 0);  // step 1, agent 0: action (1 + 0) % 4 masked
  CHECK(buf.states(1, 0 * t1 + 2) == -(0 + 100 * 51 + 1));
  CHECK(buf.rewards(0 * kT + 1) == 0.5f);
  CHECK(buf.terminated(0 * kT + 0) == 0);
  CHECK(buf.terminated(0 * kT + 1) == 1);
  CHECK(buf.filled(0 * kT + 1) == 1);
  CHECK(buf.filled(0 * kT + 2) == 0);
  CHECK(buf.actions((0 * kT + 1) * kN + 1) == (1 + 0 + 1) % kA);
  // Slot 1 = copy 1's truncated episode: no terminal flag anywhere, final obs at t = 3.
  REQUIRE(buf.lengths(1) == 3);
  for (Index t = 0; t < kT; ++t) CHECK(buf.terminated(1 * kT + t) == 0);
  CHECK(buf.observations(2, (1 * t1 + 3) * kN + 1) == obs_value(1, 52, 1, 2));

  // Sampling writes time-major: column (t·B + b)·N + i; the same Rng gives the same draws.
  EpisodeBatch batch(buf.spec(), 3), again(buf.spec(), 3);
  remarl::Rng rng(7), rng2(7);
  buf.sample(rng, batch);
  buf.sample(rng2, again);
  REQUIRE(batch.indices == again.indices);
  REQUIRE(batch.observations == again.observations);
  Index longest = 0;
  for (Index b = 0; b < 3; ++b) {
    const Index c = batch.indices(b);
    REQUIRE((c == 0 || c == 1));
    longest = std::max<Index>(longest, buf.lengths(c));
    for (Index t = 0; t < t1; ++t)
      for (Index i = 0; i < kN; ++i)
        CHECK(batch.observations(1, (t * 3 + b) * kN + i) == buf.observations(1, (c * t1 + t) * kN + i));
    for (Index t = 0; t < kT; ++t) {
      CHECK(batch.rewards(t * 3 + b) == buf.rewards(c * kT + t));
      CHECK(batch.filled(t * 3 + b) == (t < buf.lengths(c) ? 1 : 0));
      CHECK(batch.actions((t * 3 + b) * kN + 1) == buf.actions((c * kT + t) * kN + 1));
    }
  }
  CHECK(batch.max_length == longest);
}

TEST_CASE("EpisodeBuffer ring, episode limit, discard_open and errors", "[unit][offpolicy]") {
  EpisodeBuffer buf(spec(2));
  // Six one-step episodes (both copies end every step): the ring of 2 keeps the last two.
  for (Index g = 0; g < 3; ++g) add(buf, g, flags(1, 1), flags(0, 0));
  CHECK(buf.size() == 2);
  CHECK(buf.num_added() == 6);
  CHECK(buf.cursor() == 0);
  CHECK(buf.observations(0, 0) == obs_value(0, 2, 0, 0));           // slot 0: copy 0's episode of g = 2
  CHECK(buf.observations(0, (kT + 1) * kN) == obs_value(1, 2, 0, 0));  // slot 1: copy 1's
  EpisodeBuffer lim(spec());
  add(lim, 0, flags(0, 0), flags(0, 0));
  add(lim, 1, flags(0, 0), flags(0, 0));
  REQUIRE_THROWS_WITH(add(lim, 2, flags(0, 0), flags(0, 0)), Catch::Matchers::Contains("runs past max_steps = 3"));
  lim.discard_open();
  CHECK(lim.open_steps(0) == 0);
  EpisodeBatch b(lim.spec(), 2);
  remarl::Rng rng(1);
  REQUIRE_THROWS_WITH(lim.sample(rng, b), Catch::Matchers::Contains("no complete episode"));
  EpisodeSpec bad = spec();
  bad.max_steps = 0;
  REQUIRE_THROWS_WITH(EpisodeBuffer(bad), Catch::Matchers::Contains("max_steps is 0, expected >= 1"));
}

TEST_CASE("EpisodeBuffer save / load round-trips bit for bit and refuses another spec", "[unit][offpolicy]") {
  EpisodeBuffer a(spec(3));
  for (Index g = 0; g < 5; ++g) add(a, g, flags(g % 2, 0), flags(0, g == 2 ? 1 : 0));
  add(a, 5, flags(0, 0), flags(0, 1));  // copy 0's episode stays open: not saved
  remarl::CheckpointWriter w;
  a.save(w, "ep/");
  const remarl::CheckpointReader r(w.bytes(), "memory");
  EpisodeBuffer b(spec(3));
  b.load(r, "ep/");
  CHECK(b.size() == a.size());
  CHECK(b.cursor() == a.cursor());
  CHECK(b.num_added() == a.num_added());
  CHECK(b.open_steps(0) == 0);
  const Index n = a.size(), t1 = kT + 1;
  CHECK(b.observations.leftCols(n * t1 * kN) == a.observations.leftCols(n * t1 * kN));
  CHECK(b.action_masks.leftCols(n * t1 * kN) == a.action_masks.leftCols(n * t1 * kN));
  CHECK(b.states.leftCols(n * t1) == a.states.leftCols(n * t1));
  CHECK(b.actions.head(n * kT * kN) == a.actions.head(n * kT * kN));
  CHECK(b.rewards.head(n * kT) == a.rewards.head(n * kT));
  CHECK(b.terminated.head(n * kT) == a.terminated.head(n * kT));
  CHECK(b.lengths.head(n) == a.lengths.head(n));
  EpisodeBatch x(a.spec(), 4), y(a.spec(), 4);
  remarl::Rng r1(3), r2(3);
  a.sample(r1, x);
  b.sample(r2, y);
  CHECK(x.observations == y.observations);
  CHECK(x.states == y.states);
  EpisodeBuffer c(spec(4));
  REQUIRE_THROWS_WITH(c.load(r, "ep/"), Catch::Matchers::Contains("capacity' is 3 vs expected 4"));
}

}  // namespace episode_buffer_test
