// Tests of evaluate_episodes: exactly one episode per evaluation env copy, outcomes and batches.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cstdint>

#include "remarl/train/evaluate.hpp"

using remarl::Index;

namespace {

// Copy e's episodes last e + 1 steps and pay 1 per step (return = length); even copies win.
struct Staircase {
  using Actions = remarl::VectorI;
  static constexpr Index kCopies = 4;
  remarl::Matrix obs = remarl::Matrix::Zero(1, kCopies), st = remarl::Matrix::Zero(1, kCopies);
  remarl::Matrix r = remarl::Matrix::Ones(1, kCopies);
  remarl::Flags term = remarl::Flags::Zero(kCopies), trunc = remarl::Flags::Zero(kCopies);
  remarl::Flags win = remarl::Flags::Zero(kCopies), act = remarl::Flags::Ones(kCopies);
  remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(2, kCopies);
  remarl::VectorI t = remarl::VectorI::Zero(kCopies);
  int resets = 0;
  Index num_envs() const { return kCopies; }
  Index num_agents() const { return 1; }
  Index obs_dim() const { return 1; }
  Index state_dim() const { return 1; }
  Index n_actions() const { return 2; }
  void reset(std::uint64_t) {
    t.setZero();
    ++resets;
  }
  void step(const Actions&) {
    for (Index e = 0; e < kCopies; ++e) {
      ++t(e);
      term(e) = t(e) == e + 1;
      win(e) = term(e) && e % 2 == 0;
      if (term(e)) t(e) = 0;  // auto-reset
    }
  }
  const remarl::Matrix& observations() const { return obs; }
  const remarl::Matrix& state() const { return st; }
  const remarl::Matrix& rewards() const { return r; }
  const remarl::Flags& terminated() const { return term; }
  const remarl::Flags& truncated() const { return trunc; }
  const remarl::Flags& success() const { return win; }
  const remarl::Flags& agent_active() const { return act; }
  const remarl::FlagMatrix& action_masks() const { return masks; }
  const remarl::Matrix& final_observations() const { return obs; }
  const remarl::Matrix& final_state() const { return st; }
};
static_assert(remarl::DiscreteMultiAgentEnv<Staircase>);

struct Zero {
  bool per_agent_values() const { return false; }
  void values(const remarl::Matrix&, const remarl::Matrix& s, remarl::Vector& out) { out.setZero(s.cols()); }
  void act(const remarl::Matrix& o, const remarl::FlagMatrix&, remarl::Rng&, remarl::VectorI& a, remarl::Vector& lp) {
    a.setZero(o.cols());
    lp.setZero(o.cols());
  }
  void act_greedy(const remarl::Matrix& o, const remarl::FlagMatrix&, remarl::VectorI& a) { a.setZero(o.cols()); }
};

}  // namespace

TEST_CASE("evaluate_episodes counts exactly one episode per copy, with no bias toward short episodes",
          "[unit][train]") {
  Staircase env;
  Zero policy;
  const remarl::EvalReport r = remarl::evaluate_episodes(env, policy, 4, 7);
  CHECK(r.episodes == 4);
  CHECK(r.mean_return == Approx((1.0 + 2.0 + 3.0 + 4.0) / 4.0));  // one episode of every length
  CHECK(r.win_rate == 0.5);                                          // copies 0 and 2
  CHECK(r.draw_rate == 0.0);                                         // default: not won = lost
  // Counting episodes in the order they end over-samples the short ones (copy 0 ends every step).
  Staircase env2;
  const remarl::EpisodeStats biased = remarl::evaluate_greedy(env2, policy, 4, 7);
  CHECK(biased.mean_return < r.mean_return);

  // Six episodes: one batch of 4 copies, then a second batch (a fresh reset) of copies 0 and 1.
  Staircase env3;
  const remarl::EvalReport six = remarl::evaluate_episodes(env3, policy, 6, 7);
  CHECK(env3.resets == 2);
  CHECK(six.episodes == 6);
  CHECK(six.mean_return == Approx((1.0 + 2.0 + 3.0 + 4.0 + 1.0 + 2.0) / 6.0));
  CHECK(six.win_rate == Approx(3.0 / 6.0));

  // A loss test: copy 3 draws instead of losing.
  Staircase env4;
  const remarl::EvalReport d =
      remarl::evaluate_episodes(env4, policy, 4, 7, [](const Staircase&, Index e, bool) { return e != 3; });
  CHECK(d.draw_rate == 0.25);
  CHECK_THROWS_WITH(remarl::evaluate_episodes(env4, policy, 0, 7), Catch::Contains("episodes is 0"));
}
