// remarl/envs/meetup_learner.hpp — simultaneous gradient ascent on Meet-up, a remarl::Learner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_MEETUP_LEARNER_HPP
#define REMARL_ENVS_MEETUP_LEARNER_HPP

#include <Eigen/Core>
#include <cmath>
#include <cstdint>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/envs/meetup.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// Settings of MeetUpLearner (designated initialisers: `MeetUpLearnerConfig{.momentum = 0.9}`).
struct MeetUpLearnerConfig {
  /// Learning rate eta_i of agent 1 and of agent 2 (>= 0, finite).
  double lr1 = 0.3;
  double lr2 = 0.3;
  /// Heavy-ball momentum beta in [0, 1); 0 is plain gradient ascent.
  double momentum = 0.0;
  /// Sequential (Gauss–Seidel) update: agent 1 steps first, then agent 2 steps against agent 1's
  /// *new* angle (HAPPO's scheme with a fixed order). false: both step against the angles they
  /// are handed (simultaneous, Jacobi; recursion iterates it to GSPPM). docs/recursion.md#schemes.
  bool sequential = false;

  /// @throws remarl::Error on a negative or non-finite learning rate or momentum outside [0, 1).
  void validate() const {
    REMARL_CHECK(std::isfinite(lr1) && lr1 >= 0.0 && std::isfinite(lr2) && lr2 >= 0.0,
                 "remarl::envs::MeetUpLearner: learning rates must be finite and >= 0 (", lr1, ", ", lr2,
                 " vs >= 0). Use e.g. lr1 = lr2 = 0.3.");
    REMARL_CHECK(std::isfinite(momentum) && momentum >= 0.0 && momentum < 1.0,
                 "remarl::envs::MeetUpLearner: momentum must be in [0, 1) (", momentum,
                 " vs [0, 1)). Use 0 for plain gradient ascent.");
  }
};

/// Simultaneous gradient ascent on the Meet-up game with exact gradients (eq. 40) and optional
/// heavy-ball momentum, as the paper's Figure 7b: for each agent i,
/// `v_i <- beta v_i + g_i;  theta_i <- theta_i + eta_i v_i`, with
/// `g_i = dJ_i/dtheta_i(theta_i, theta_-i^(k-1))` taken against the policies it is handed.
/// It models remarl::Learner (State = angles + velocities + step counter, Policies = the two
/// angles), so `Recursion<K, MeetUpLearner>` restores `v` to its pre-step value at every level
/// and level k is "one step from theta". This header does not depend on the recursion layer;
/// the aliases `MeetUpGa`, `MeetUpReGa`, ... live in remarl/envs/meetup_re.hpp.
class MeetUpLearner {
 public:
  using Vector2 = Eigen::Vector2d;

  /// Everything an update changes: angles, momentum velocities and the step counter.
  struct State {
    Vector2 theta = Vector2::Zero();
    Vector2 velocity = Vector2::Zero();
    std::int64_t steps = 0;
  };
  /// What the other agent responds to: `(theta_1, theta_2)`.
  using Policies = Vector2;
  /// Returned by update(): the gradients `(g_1, g_2)` used at this step / level.
  struct Stats {
    Vector2 gradient = Vector2::Zero();
  };

  /// Starts at `theta`, zero velocity. @throws remarl::Error on non-finite `theta` or a bad config.
  MeetUpLearner(const MeetUp& game, const Vector2& theta, const MeetUpLearnerConfig& config = {})
      : game_(game), config_(config) {
    config_.validate();
    check_finite(theta, "remarl::envs::MeetUpLearner", "initial theta");
    state_.theta = theta;
  }

  /// The snapshot, by reference (no copy).
  [[nodiscard]] const State& state() const noexcept { return state_; }
  /// Returns to a snapshot exactly.
  void restore(const State& s) noexcept { state_ = s; }
  /// The current angles `(theta_1, theta_2)`.
  [[nodiscard]] const Policies& policies() const noexcept { return state_.theta; }

  /// One simultaneous step, agent i against `respond_to(1 - i)` (its own angle is the current one).
  Stats update(const Policies& respond_to) {
    const Vector2& theta = state_.theta;
    const double lr[2] = {config_.lr1, config_.lr2};
    if (config_.sequential) {
      // Gauss–Seidel: g_1 against theta_2^(k-1), then g_2 against agent 1's updated angle.
      const double other2 = respond_to(1);
      Vector2 g;
      g(0) = game_.gradient(0, theta(0), other2);
      state_.velocity(0) = config_.momentum * state_.velocity(0) + g(0);
      state_.theta(0) = state_.theta(0) + lr[0] * state_.velocity(0);
      g(1) = game_.gradient(1, theta(1), state_.theta(0));
      state_.velocity(1) = config_.momentum * state_.velocity(1) + g(1);
      state_.theta(1) = state_.theta(1) + lr[1] * state_.velocity(1);
      ++state_.steps;
      return Stats{g};
    }
    // g_i = dJ_i/dtheta_i(theta_i, theta_-i^(k-1))   (eq. 40)
    const Vector2 g(game_.gradient(0, theta(0), respond_to(1)), game_.gradient(1, theta(1), respond_to(0)));
    for (Index i = 0; i < 2; ++i) {
      // v_i <- beta v_i + g_i;  theta_i <- theta_i + eta_i v_i
      state_.velocity(i) = config_.momentum * state_.velocity(i) + g(i);
      state_.theta(i) = state_.theta(i) + lr[i] * state_.velocity(i);
    }
    ++state_.steps;
    return Stats{g};
  }

  /// Distance of the current angles to the Nash equilibrium (angle differences wrapped).
  [[nodiscard]] double ne_distance() const { return game_.ne_distance(state_.theta); }
  [[nodiscard]] const MeetUp& game() const noexcept { return game_; }
  [[nodiscard]] const MeetUpLearnerConfig& config() const noexcept { return config_; }

 private:
  MeetUp game_;
  MeetUpLearnerConfig config_;
  State state_;
};

}  // namespace remarl::envs

#endif  // REMARL_ENVS_MEETUP_LEARNER_HPP
