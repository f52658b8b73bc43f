// Tests of envs/meetup.hpp and envs/meetup_learner.hpp against hand computations and finite differences.
// SPDX-License-Identifier: MIT
#include "remarl/envs/meetup.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <numbers>

#include "remarl/envs/meetup_learner.hpp"
#include "remarl/envs/meetup_re.hpp"

using remarl::envs::MeetUp;
using remarl::envs::MeetUpLearner;
using remarl::envs::MeetUpLearnerConfig;
using Vector2 = Eigen::Vector2d;

namespace {
constexpr double kPi = std::numbers::pi;

// Eq. 38 written out independently of the class: R_i = a_i . (s'_-i - s_i)/||s'_-i - s_i|| - 1.
double reward_by_hand(int i, double t1, double t2) {
  const double s[2][2] = {{0.0, 0.0}, {3.0, 2.0}};
  const double th[2] = {t1, t2};
  const int o = 1 - i;
  const double nx = s[o][0] + std::cos(th[o]) - s[i][0], ny = s[o][1] + std::sin(th[o]) - s[i][1];
  const double n = std::sqrt(nx * nx + ny * ny);
  return (std::cos(th[i]) * nx + std::sin(th[i]) * ny) / n - 1.0;
}
}  // namespace

TEST_CASE("Meet-up reward eq. 38 matches a hand computation", "[unit][env][meetup]") {
  const MeetUp game;
  // theta = (0, pi): a1 = (1,0), a2 = (-1,0); s'_2 = (2,2), s'_1 = (1,0). Agent 1 aims along
  // (1,0) at (2,2)/|.| -> 1/sqrt2 - 1; agent 2 aims along (-1,0) at (-2,-2)/|.| -> 1/sqrt2 - 1.
  const Vector2 th(0.0, kPi);
  CHECK(game.reward(0, th) == Approx(1.0 / std::sqrt(2.0) - 1.0).margin(1e-15));
  CHECK(game.reward(1, th) == Approx(1.0 / std::sqrt(2.0) - 1.0).margin(1e-15));
  CHECK(game.objective(0, th) == game.reward(0, th));  // eq. 39
  CHECK(game.team_objective(th) == Approx(2.0 * (1.0 / std::sqrt(2.0) - 1.0)));
  for (double t1 = -3.0; t1 < 3.2; t1 += 0.37)
    for (double t2 = -3.0; t2 < 3.2; t2 += 0.41) {
      CHECK(game.reward(0, Vector2(t1, t2)) == Approx(reward_by_hand(0, t1, t2)).margin(1e-14));
      CHECK(game.reward(1, Vector2(t1, t2)) == Approx(reward_by_hand(1, t1, t2)).margin(1e-14));
      CHECK(game.reward(0, Vector2(t1, t2)) <= 1e-15);  // J_i <= 0
    }
}

TEST_CASE("Meet-up gradient eq. 40 matches central differences of eq. 38", "[unit][env][meetup]") {
  const MeetUp game;
  const double h = 1e-5;
  for (double t1 = -3.1; t1 < 3.2; t1 += 0.29)
    for (double t2 = -3.1; t2 < 3.2; t2 += 0.31) {
      const double fd1 = (reward_by_hand(0, t1 + h, t2) - reward_by_hand(0, t1 - h, t2)) / (2 * h);
      const double fd2 = (reward_by_hand(1, t1, t2 + h) - reward_by_hand(1, t1, t2 - h)) / (2 * h);
      CHECK(game.gradient(0, t1, t2) == Approx(fd1).margin(1e-8));
      CHECK(game.gradient(1, t2, t1) == Approx(fd2).margin(1e-8));
      const Vector2 g = game.gradients(Vector2(t1, t2));
      CHECK(g(0) == game.gradient(0, t1, t2));
      CHECK(g(1) == game.gradient(1, t2, t1));
    }
}

TEST_CASE("Meet-up Nash equilibrium: both move straight toward each other", "[unit][env][meetup]") {
  const MeetUp game;
  const Vector2 ne = game.nash_equilibrium();
  CHECK(ne(0) == Approx(std::atan2(2.0, 3.0)));
  CHECK(ne(1) == Approx(std::atan2(-2.0, -3.0)));
  CHECK(game.objective(0, ne) == Approx(0.0).margin(1e-15));
  CHECK(game.objective(1, ne) == Approx(0.0).margin(1e-15));
  CHECK(std::abs(game.gradient(0, ne(0), ne(1))) < 1e-15);
  CHECK(std::abs(game.gradient(1, ne(1), ne(0))) < 1e-15);
  // No unilateral deviation helps.
  for (double d : {-0.5, -0.1, 0.1, 0.5}) {
    CHECK(game.objective(0, ne + Vector2(d, 0.0)) < 0.0);
    CHECK(game.objective(1, ne + Vector2(0.0, d)) < 0.0);
  }
  CHECK(game.ne_distance(ne) == 0.0);
  CHECK(game.ne_distance(ne + Vector2(2 * kPi, -4 * kPi)) == Approx(0.0).margin(1e-14));
  CHECK(game.ne_distance(ne + Vector2(0.3, -0.4)) == Approx(0.5));
  CHECK(MeetUp::wrap_angle(kPi) == kPi);
  CHECK(MeetUp::wrap_angle(-kPi) == kPi);  // (-pi, pi]
  CHECK(MeetUp::wrap_angle(3 * kPi / 2) == Approx(-kPi / 2));
  // Other starts: the equilibrium follows them.
  const MeetUp other(Vector2(1.0, 1.0), Vector2(-2.0, 5.0));
  const Vector2 ne2 = other.nash_equilibrium();
  CHECK(ne2(0) == Approx(std::atan2(4.0, -3.0)));
  CHECK(other.objective(0, ne2) == Approx(0.0).margin(1e-15));
  CHECK(other.objective(1, ne2) == Approx(0.0).margin(1e-15));
}

// L for this game (Assumption 6.1). dJ_i/dtheta_i = sin(phi_i - theta_i), where phi_i is the
// angle of d = D + a_-i, D = iota_-i - iota_i, a_-i = (cos t, sin t), t = theta_-i. Then
//   d^2 J_i / dtheta_i dtheta_-i = cos(phi_i - theta_i) * dphi_i/dt,
//   dphi_i/dt = (d_x d_y' - d_y d_x') / |d|^2 = (d . a_-i) / |d|^2 = (c + 1) / (|D|^2 + 2c + 1),
// with c = D . a_-i in [-|D|, |D|]. That ratio is increasing in c (derivative 2(|D|^2 - 1) /
// (...)^2 > 0 for |D| > 1), so it ranges over [(1 - |D|)/(|D| - 1)^2, (1 + |D|)/(|D| + 1)^2]
// = [-1/(|D| - 1), 1/(|D| + 1)], and with |cos| <= 1 (equality at theta_i = phi_i):
//   L = sup |d^2 J_i / dtheta_i dtheta_-i| = 1 / (|D| - 1) = 1 / (sqrt(13) - 1) ~ 0.3836.
// N = 2, so Theorem 6.2 needs eta < 1 / (L (N - 1)) = sqrt(13) - 1 ~ 2.606.
TEST_CASE("Meet-up Lipschitz constant L = 1/(|D| - 1) bounds the mixed second derivative",
          "[unit][env][meetup]") {
  const MeetUp game;
  const double L = 1.0 / (std::sqrt(13.0) - 1.0);
  CHECK(game.lipschitz() == Approx(L));
  const double h = 1e-5;
  double worst = 0.0;
  for (double ts = -kPi; ts < kPi; ts += 0.01)
    for (double to = -kPi; to < kPi; to += 0.01) {
      const double mixed = (game.gradient(0, ts, to + h) - game.gradient(0, ts, to - h)) / (2 * h);
      worst = std::max(worst, std::abs(mixed));
    }
  CHECK(worst <= L * (1 + 1e-6));
  CHECK(worst >= 0.999 * L);  // attained near the equilibrium: the bound is tight
}

TEST_CASE("Meet-up rejects invalid settings with remarl::Error", "[unit][env][meetup]") {
  const MeetUp game;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(MeetUp(Vector2(0.0, 0.0), Vector2(0.5, 0.5)), remarl::Error);  // closer than one step
  CHECK_THROWS_AS(MeetUp(Vector2(nan, 0.0), Vector2(3.0, 2.0)), remarl::Error);
  CHECK_THROWS_AS(MeetUpLearner(game, Vector2(nan, 0.0)), remarl::Error);
  CHECK_THROWS_AS(MeetUpLearner(game, Vector2(0.0, inf)), remarl::Error);
  CHECK_THROWS_AS(MeetUpLearner(game, Vector2(0.0, 0.0), {.lr1 = -0.1}), remarl::Error);
  CHECK_THROWS_AS(MeetUpLearner(game, Vector2(0.0, 0.0), {.lr2 = nan}), remarl::Error);
  CHECK_THROWS_AS(MeetUpLearner(game, Vector2(0.0, 0.0), {.momentum = 1.0}), remarl::Error);
  CHECK_THROWS_AS(MeetUpLearner(game, Vector2(0.0, 0.0), {.momentum = -0.5}), remarl::Error);
  CHECK_THROWS_WITH(MeetUpLearner(game, Vector2(0.0, 0.0), {.lr1 = -0.1}),
                    Catch::Contains("remarl::envs::MeetUpLearner") && Catch::Contains("-0.1"));
  CHECK_NOTHROW(MeetUpLearner(game, Vector2(0.0, 0.0), {.lr1 = 0.0, .lr2 = 2.0, .momentum = 0.9}));
}

TEST_CASE("MeetUpLearner steps each agent against the policies it is handed", "[unit][env][meetup]") {
  const MeetUp game;
  MeetUpLearner l(game, Vector2(0.2, -1.0), {.lr1 = 0.3, .lr2 = 0.7, .momentum = 0.0});
  const Vector2 others(5.0, 2.5);  // agent 1 responds to theta_2 = 2.5, agent 2 to theta_1 = 5.0
  const auto stats = l.update(others);
  const double g1 = game.gradient(0, 0.2, 2.5), g2 = game.gradient(1, -1.0, 5.0);
  CHECK(stats.gradient(0) == g1);
  CHECK(stats.gradient(1) == g2);
  CHECK(l.policies()(0) == Approx(0.2 + 0.3 * g1));
  CHECK(l.policies()(1) == Approx(-1.0 + 0.7 * g2));
  CHECK(l.state().steps == 1);
}

TEST_CASE("Momentum: every level restarts from the pre-step velocity", "[unit][env][meetup][recursion]") {
  const MeetUp game;
  const double beta = 0.8, eta = 0.4;
  const MeetUpLearnerConfig cfg{.lr1 = eta, .lr2 = eta, .momentum = beta};
  remarl::envs::MeetUpRecursiveGa<4> re(game, Vector2(-0.7, 1.9), cfg);
  for (int t = 0; t < 5; ++t) re.update();  // build up a non-zero velocity
  const Vector2 theta = re.learner().state().theta, v0 = re.learner().state().velocity;
  REQUIRE(v0.norm() > 0.1);
  const auto& report = re.update();
  // By hand: level k uses v_i = beta v0_i + g_i(theta_i, theta_-i^(k-1)), theta^(k) = theta + eta v.
  Vector2 prev = theta, v = v0;
  for (int k = 1; k <= 4; ++k) {
    const Vector2 g(game.gradient(0, theta(0), prev(1)), game.gradient(1, theta(1), prev(0)));
    CHECK(report.stats[static_cast<std::size_t>(k - 1)].gradient.isApprox(g, 1e-14));
    v = beta * v0 + g;
    const Vector2 next = theta + eta * v;
    CHECK(report.step_sizes[static_cast<std::size_t>(k - 1)] == Approx((next - prev).norm()).epsilon(1e-12));
    prev = next;
  }
  CHECK(re.learner().state().velocity.isApprox(v, 1e-14));  // beta v0 + g^(4), not accumulated
  CHECK(re.policies().isApprox(prev, 1e-14));
  CHECK(re.learner().state().steps == 6);  // one step per update, not per level
}

TEST_CASE("Sequential (Gauss-Seidel) Meet-up step: agent 2 responds to agent 1's new angle", "[unit][env][meetup]") {
  const MeetUp game;
  MeetUpLearner l(game, Vector2(0.2, -1.0), {.lr1 = 0.3, .lr2 = 0.7, .sequential = true});
  const Vector2 others(5.0, 2.5);  // agent 1 responds to theta_2 = 2.5; agent 2 to agent 1's new angle
  const auto stats = l.update(others);
  const double g1 = game.gradient(0, 0.2, 2.5);
  const double t1 = 0.2 + 0.3 * g1;
  const double g2 = game.gradient(1, -1.0, t1);
  CHECK(stats.gradient(0) == g1);
  CHECK(stats.gradient(1) == g2);
  CHECK(l.policies()(0) == Approx(t1));
  CHECK(l.policies()(1) == Approx(-1.0 + 0.7 * g2));
}

TEST_CASE("Simultaneous, sequential and recursive Meet-up updates: recursion reaches the fixed point the others miss",
          "[unit][env][meetup][recursion]") {
  // One update from the same start under the three schemes: simultaneous (Jacobi, k = 1),
  // sequential (Gauss-Seidel), recursion iterated to GSPPM (eq. 16, its fixed point
  // theta_i* = theta_i + eta grad_i J_i(theta_i, theta_-i*)). Only GSPPM satisfies the fixed-point
  // equation; Gauss-Seidel satisfies it for agent 2 alone (it saw agent 1's new angle).
  const MeetUp game;
  const Vector2 start(0.4, 2.0);
  const MeetUpLearnerConfig sim{.lr1 = 0.3, .lr2 = 0.3};
  MeetUpLearnerConfig seq = sim;
  seq.sequential = true;
  remarl::envs::MeetUpGa jacobi(game, start, sim);
  remarl::Recursion<1, MeetUpLearner> gauss_seidel(game, start, seq);
  MeetUpLearner fixed_point(game, start, sim);
  jacobi.update();
  gauss_seidel.update();
  const remarl::GsppmResult r = remarl::gsppm(fixed_point, 1e-13, 200);
  REQUIRE(r.converged);
  const auto residual = [&](const Vector2& th, int i) {
    return std::abs(th(i) - (start(i) + 0.3 * game.gradient(i, start(i), th(1 - i))));
  };
  const Vector2 j = jacobi.policies(), gs = gauss_seidel.policies(), fp = fixed_point.policies();
  CHECK(residual(fp, 0) < 1e-12);
  CHECK(residual(fp, 1) < 1e-12);
  CHECK(residual(gs, 1) < 1e-12);
  CHECK(residual(gs, 0) > 1e-4);
  CHECK(residual(j, 0) > 1e-4);
  CHECK(residual(j, 1) > 1e-4);
  // Gauss-Seidel's first agent moves exactly as Jacobi's (both responded to the old theta_2).
  CHECK(gs(0) == j(0));
}
