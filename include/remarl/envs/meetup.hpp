// remarl/envs/meetup.hpp — the Meet-up game of the paper's appendix B, in closed form (double).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_MEETUP_HPP
#define REMARL_ENVS_MEETUP_HPP

#include <Eigen/Core>
#include <cmath>
#include <numbers>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// The Meet-up game (paper §6.2 and appendix B): two point agents start at `iota_1`, `iota_2`
/// (default (0,0) and (3,2)); agent i's only parameter is the angle `theta_i` of its first move
/// `a_i = (cos theta_i, sin theta_i)` (step length 1); after it both move optimally, so the
/// return is the first reward (eq. 39):
/// `J_i(theta_i, theta_-i) = R_i = a_i . (s'_-i - iota_i) / ||s'_-i - iota_i|| - 1` (eq. 38),
/// with `s'_-i = iota_-i + a_-i`. `J_i <= 0`, and `J_i = 0` iff agent i aims at the other's
/// next position. Its gradient is eq. 40, `dJ_i/dtheta_i = (-sin theta_i, cos theta_i) . u_i`,
/// with `u_i` that unit direction. The Nash equilibrium (and optimum, J_1 = J_2 = 0) has both
/// agents move straight toward each other: `theta_1* = atan2(dy, dx)`,
/// `theta_2* = atan2(-dy, -dx)`, `(dx, dy) = iota_2 - iota_1`.
///
/// Angles are the parameters themselves (not wrapped); only `ne_distance` wraps differences.
/// Every member is a pure function of `theta = (theta_1, theta_2)`, cheap and allocation-free.
class MeetUp {
 public:
  using Vector2 = Eigen::Vector2d;

  /// Step length of every move (appendix B).
  static constexpr double kStepLength = 1.0;

  /// The paper's game: starts (0,0) and (3,2).
  MeetUp() : MeetUp(Vector2(0.0, 0.0), Vector2(3.0, 2.0)) {}

  /// A game with other start positions.
  /// @throws remarl::Error when a start is not finite or the starts are not more than one step
  /// apart (then an agent could land on the other's start and eq. 38 divides by zero).
  MeetUp(const Vector2& start1, const Vector2& start2) : start_{start1, start2} {
    check_finite(start1, "remarl::envs::MeetUp", "start1");
    check_finite(start2, "remarl::envs::MeetUp", "start2");
    const double gap = (start2 - start1).norm();
    REMARL_CHECK(gap > kStepLength, "remarl::envs::MeetUp: the start positions are ", gap,
                 " apart, expected more than the step length ", kStepLength,
                 " (else eq. 38 is undefined where a move lands on the other start). "
                 "Move the starts further apart.");
  }

  /// Start position `iota_i` of agent `i` (0 or 1).
  [[nodiscard]] const Vector2& start(Index i) const { return start_[i]; }

  /// First action `a_i = (cos theta_i, sin theta_i)` (eq. 37 at the start state).
  [[nodiscard]] static Vector2 action(double theta) { return {std::cos(theta), std::sin(theta)}; }

  /// Unit direction `pi*_i(iota_i, s'_-i)` from agent i's start to the other's next position.
  [[nodiscard]] Vector2 target_direction(Index i, double theta_other) const {
    const Vector2 to = start_[1 - i] + action(theta_other) - start_[i];
    return to / to.norm();
  }

  /// Reward of agent i for the joint first move (eq. 38); also its return J_i (eq. 39).
  [[nodiscard]] double reward(Index i, const Vector2& theta) const {
    return action(theta(i)).dot(target_direction(i, theta(1 - i))) - 1.0;
  }
  /// `J_i(theta_i, theta_-i)` (eq. 39).
  [[nodiscard]] double objective(Index i, const Vector2& theta) const { return reward(i, theta); }
  /// `J_1 + J_2` (the team objective the paper's Figure 7b contours).
  [[nodiscard]] double team_objective(const Vector2& theta) const {
    return objective(0, theta) + objective(1, theta);
  }

  /// `dJ_i/dtheta_i` at (theta_i, theta_-i) (eq. 40).
  [[nodiscard]] double gradient(Index i, double theta_self, double theta_other) const {
    const Vector2 da(-std::sin(theta_self), std::cos(theta_self));
    return da.dot(target_direction(i, theta_other));
  }
  /// `(dJ_1/dtheta_1, dJ_2/dtheta_2)` at `theta` (the simultaneous-gradient field).
  [[nodiscard]] Vector2 gradients(const Vector2& theta) const {
    return {gradient(0, theta(0), theta(1)), gradient(1, theta(1), theta(0))};
  }

  /// The Nash equilibrium (both agents move straight toward each other).
  [[nodiscard]] Vector2 nash_equilibrium() const {
    const Vector2 d = start_[1] - start_[0];
    return {std::atan2(d.y(), d.x()), std::atan2(-d.y(), -d.x())};
  }

  /// Euclidean norm of the two angle differences to the equilibrium, each wrapped to (-pi, pi].
  [[nodiscard]] double ne_distance(const Vector2& theta) const {
    const Vector2 ne = nash_equilibrium();
    return std::hypot(wrap_angle(theta(0) - ne(0)), wrap_angle(theta(1) - ne(1)));
  }

  /// `L`: the Lipschitz constant of `dJ_i/dtheta_i` in `theta_-i` (Assumption 6.1), which is
  /// `1 / (|iota_2 - iota_1| - 1)` for this game (derivation in tests/meetup_test.cpp and
  /// docs/recursion.md). Theorem 6.2 needs `eta < 1 / (L (N - 1)) = |iota_2 - iota_1| - 1`.
  [[nodiscard]] double lipschitz() const { return 1.0 / ((start_[1] - start_[0]).norm() - kStepLength); }

  /// `x` wrapped to (-pi, pi].
  [[nodiscard]] static double wrap_angle(double x) {
    constexpr double kPi = std::numbers::pi;
    double r = std::remainder(x, 2.0 * kPi);  // in [-pi, pi]
    if (r <= -kPi) r += 2.0 * kPi;
    return r;
  }

 private:
  Vector2 start_[2];
};

}  // namespace remarl::envs

#endif  // REMARL_ENVS_MEETUP_HPP
