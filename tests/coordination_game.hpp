// tests/coordination_game.hpp — a small cooperative batched game for runner and learning tests.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_COORDINATION_GAME_HPP
#define REMARL_TESTS_COORDINATION_GAME_HPP

#include <cstdint>
#include <vector>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl_test {

using remarl::Flags;
using remarl::FlagMatrix;
using remarl::Index;
using remarl::Matrix;
using remarl::Rng;
using remarl::VectorI;

/// A repeated coordination game, batched over `num_envs` copies (DiscreteMultiAgentEnv).
///
/// Every step each copy draws a context c in [0, contexts) (from its own stream), shown one-hot
/// to every agent together with the fraction of the episode elapsed. The team reward is 1 when
/// ALL agents pick the context's target action `target(c) = 1 + (c * 2) % (n_actions - 1)`, else 0.
/// Miscoordination (the agents pick different actions) TERMINATES the episode (unless
/// `terminate_on_miscoordination` is false); otherwise it is TRUNCATED after `horizon` steps (the time limit), with success = 1 when every step scored.
/// The optimum return is `horizon`. Action 0 is masked out for odd contexts (never a target), and `dead_agent` (>= 0) makes that agent inactive in odd copies: it is
/// ignored by the coordination check and its action must be masked to 0 only.
/// Observation: [one-hot context ; elapsed fraction] (obs_dim = contexts + 1); state: the same
/// plus the previous step's team reward (state_dim = contexts + 2).
class CoordinationGame {
 public:
  using Actions = VectorI;

  struct Config {
    Index num_envs = 16;
    Index num_agents = 2;
    Index contexts = 3;
    Index n_actions = 4;
    Index horizon = 8;
    Index dead_agent = -1;
    bool terminate_on_miscoordination = true;  ///< false: every episode runs to the time limit
  };

  explicit CoordinationGame(Config c) : c_(c) {
    REMARL_CHECK(c.num_envs >= 1 && c.num_agents >= 1 && c.contexts >= 1 && c.n_actions >= 2 && c.horizon >= 1,
                 "CoordinationGame: bad config");
    const Index cols = c.num_envs * c.num_agents;
    obs_.setZero(obs_dim(), cols);
    final_obs_.setZero(obs_dim(), cols);
    state_.setZero(state_dim(), c.num_envs);
    final_state_.setZero(state_dim(), c.num_envs);
    rewards_.setZero(c.num_agents, c.num_envs);
    terminated_.setZero(c.num_envs);
    truncated_.setZero(c.num_envs);
    success_.setZero(c.num_envs);
    active_.setOnes(cols);
    masks_.setOnes(c.n_actions, cols);
    context_.assign(static_cast<std::size_t>(c.num_envs), 0);
    t_.assign(static_cast<std::size_t>(c.num_envs), 0);
    score_.assign(static_cast<std::size_t>(c.num_envs), 0);
    last_reward_.assign(static_cast<std::size_t>(c.num_envs), 0.0f);
    rng_.assign(static_cast<std::size_t>(c.num_envs), Rng(0));
  }

  [[nodiscard]] Index num_envs() const { return c_.num_envs; }
  [[nodiscard]] Index num_agents() const { return c_.num_agents; }
  [[nodiscard]] Index obs_dim() const { return c_.contexts + 1; }
  [[nodiscard]] Index state_dim() const { return c_.contexts + 2; }
  [[nodiscard]] Index n_actions() const { return c_.n_actions; }
  [[nodiscard]] Index target(Index context) const { return 1 + (context * 2) % (c_.n_actions - 1); }
  [[nodiscard]] Index context(Index e) const { return context_[static_cast<std::size_t>(e)]; }

  void reset(std::uint64_t seed) {
    for (Index e = 0; e < c_.num_envs; ++e) {
      rng_[static_cast<std::size_t>(e)] = Rng::stream(seed, static_cast<std::uint64_t>(e));
      start_episode(e);
    }
    rewards_.setZero();
    terminated_.setZero();
    truncated_.setZero();
    success_.setZero();
  }

  void step(const Actions& actions) {
    remarl::check_shape(actions, c_.num_envs * c_.num_agents, 1, "CoordinationGame::step", "actions");
    const Index N = c_.num_agents;
    for (Index e = 0; e < c_.num_envs; ++e) {
      const auto ue = static_cast<std::size_t>(e);
      Index first = -1;
      bool agree = true, hit = true;
      for (Index i = 0; i < N; ++i) {
        const Index col = e * N + i;
        if (!active_(col)) continue;
        const Index a = actions(col);
        REMARL_CHECK(a >= 0 && a < c_.n_actions && masks_(a, col), "CoordinationGame: action ", a,
                     " of column ", col, " is not available");
        if (first < 0) first = a;
        agree &= (a == first);
        hit &= (a == target(context_[ue]));
      }
      const float r = (agree && hit) ? 1.0f : 0.0f;
      rewards_.col(e).setConstant(r);
      last_reward_[ue] = r;
      score_[ue] += (r > 0.0f) ? 1 : 0;
      ++t_[ue];
      const bool ends = c_.terminate_on_miscoordination && !agree;
      terminated_(e) = ends ? 1 : 0;
      truncated_(e) = (!ends && t_[ue] >= c_.horizon) ? 1 : 0;
      success_(e) = (truncated_(e) && score_[ue] == c_.horizon) ? 1 : 0;
      if (terminated_(e) || truncated_(e)) {
        // Final observation = what the agents would see next, had the episode gone on.
        context_[ue] = static_cast<Index>(rng_[ue].below(static_cast<std::uint64_t>(c_.contexts)));
        write_obs(e);
        final_obs_.middleCols(e * N, N) = obs_.middleCols(e * N, N);
        final_state_.col(e) = state_.col(e);
        start_episode(e);
      } else {
        context_[ue] = static_cast<Index>(rng_[ue].below(static_cast<std::uint64_t>(c_.contexts)));
        write_obs(e);
      }
    }
  }

  [[nodiscard]] const Matrix& observations() const { return obs_; }
  [[nodiscard]] const Matrix& state() const { return state_; }
  [[nodiscard]] const Matrix& rewards() const { return rewards_; }
  [[nodiscard]] const Flags& terminated() const { return terminated_; }
  [[nodiscard]] const Flags& truncated() const { return truncated_; }
  [[nodiscard]] const Flags& success() const { return success_; }
  [[nodiscard]] const Flags& agent_active() const { return active_; }
  [[nodiscard]] const Matrix& final_observations() const { return final_obs_; }
  [[nodiscard]] const Matrix& final_state() const { return final_state_; }
  [[nodiscard]] const FlagMatrix& action_masks() const { return masks_; }

 private:
  void start_episode(Index e) {
    const auto ue = static_cast<std::size_t>(e);
    t_[ue] = 0;
    score_[ue] = 0;
    last_reward_[ue] = 0.0f;
    context_[ue] = static_cast<Index>(rng_[ue].below(static_cast<std::uint64_t>(c_.contexts)));
    write_obs(e);
  }
  void write_obs(Index e) {
    const auto ue = static_cast<std::size_t>(e);
    const Index N = c_.num_agents, ctx = context_[ue];
    const float frac = static_cast<float>(t_[ue]) / static_cast<float>(c_.horizon);
    for (Index i = 0; i < N; ++i) {
      const Index col = e * N + i;
      const bool dead = (c_.dead_agent == i) && (e % 2 == 1);
      active_(col) = dead ? 0 : 1;
      obs_.col(col).setZero();
      obs_(ctx, col) = 1.0f;
      obs_(c_.contexts, col) = frac;
      masks_.col(col).setOnes();
      if (ctx % 2 == 1) masks_(0, col) = 0;
      if (dead) {
        masks_.col(col).setZero();
        masks_(0, col) = 1;
      }
    }
    state_.col(e).setZero();
    state_(ctx, e) = 1.0f;
    state_(c_.contexts, e) = frac;
    state_(c_.contexts + 1, e) = last_reward_[ue];
  }

  Config c_;
  Matrix obs_, final_obs_, state_, final_state_, rewards_;
  Flags terminated_, truncated_, success_, active_;
  FlagMatrix masks_;
  std::vector<Index> context_, t_, score_;
  std::vector<float> last_reward_;
  std::vector<Rng> rng_;
};

static_assert(remarl::DiscreteMultiAgentEnv<CoordinationGame>);

}  // namespace remarl_test

#endif  // REMARL_TESTS_COORDINATION_GAME_HPP
