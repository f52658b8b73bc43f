// Tests of recursion/: Recursion<K, Learner> and gsppm, on Meet-up and on hand-written learners.
// SPDX-License-Identifier: MIT
#include "remarl/recursion.hpp"

#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "remarl/envs/meetup_re.hpp"

using remarl::Dynamic;
using remarl::Recursion;
using remarl::envs::MeetUp;
using remarl::envs::MeetUpLearner;
using remarl::envs::MeetUpLearnerConfig;
using Vector2 = Eigen::Vector2d;

// ---- The minimal user-written learner of docs/recursion.md (keep the two in sync) -------------
namespace docs_example {
// Two agents, one parameter each: J_i = -(theta_i - c * theta_-i)^2 / 2, gradient ascent.
struct TwoAgentQuadratic {
  using Policies = Eigen::Vector2d;  // what the others respond to
  struct State {                     // everything update() changes
    Eigen::Vector2d theta;
    long steps = 0;
  };

  double c = 0.5, eta = 0.4;
  State s{Eigen::Vector2d(1.0, -1.0)};

  const State& state() const { return s; }
  void restore(const State& saved) { s = saved; }
  const Policies& policies() const { return s.theta; }
  void update(const Policies& others) {  // agent i responds to others(1 - i)
    const Eigen::Vector2d target(c * others(1), c * others(0));
    s.theta += eta * (target - s.theta);  // theta_i += eta * dJ_i/dtheta_i
    ++s.steps;
  }
};
static_assert(remarl::Learner<TwoAgentQuadratic>);
}  // namespace docs_example

TEST_CASE("The docs example learner runs under Recursion and gsppm", "[unit][recursion]") {
  remarl::Recursion<3, docs_example::TwoAgentQuadratic> re;  // owns a default-built learner
  const auto& report = re.update();
  REQUIRE(report.step_sizes.size() == 3);
  // By hand: theta^(k) - theta^(k-1) = eta c P (theta^(k-1) - theta^(k-2)), P the swap, so each
  // step is eta * c = 0.2 times the last; step 1 = eta ||c P theta - theta|| = 0.4 * 1.5 sqrt(2).
  CHECK(report.step_sizes[0] == Approx(0.6 * std::sqrt(2.0)));
  CHECK(report.step_sizes[1] == Approx(0.2 * report.step_sizes[0]));
  CHECK(report.step_sizes[2] == Approx(0.2 * report.step_sizes[1]));
  CHECK(re.learner().s.steps == 1);  // levels restart from the snapshot

  docs_example::TwoAgentQuadratic l;
  const auto fixed = remarl::gsppm(l, 1e-12, 100);
  CHECK(fixed.converged);
  // (I - eta c P) theta_inf = (1 - eta) theta; theta = (1,-1) has P theta = -theta, so
  // theta_inf = (1 - eta) / (1 + eta c) theta = 0.5 theta.
  CHECK(l.policies()(0) == Approx(0.5).margin(1e-11));
  CHECK(l.policies()(1) == Approx(-0.5).margin(1e-11));
}

// ---- K = 1 is plain simultaneous gradient ascent ------------------------------------------------
TEST_CASE("Recursion<1> equals plain simultaneous gradient ascent bit for bit", "[unit][recursion]") {
  const MeetUp game;
  const double eta1 = 0.3, eta2 = 0.45, beta = 0.7;
  remarl::envs::MeetUpGa ga(game, Vector2(-1.3, 2.2), MeetUpLearnerConfig{eta1, eta2, beta});
  remarl::envs::MeetUpDynamicGa dyn(1, game, Vector2(-1.3, 2.2), MeetUpLearnerConfig{eta1, eta2, beta});
  // The plain loop, written out: v_i <- beta v_i + g_i(theta); theta_i <- theta_i + eta_i v_i.
  double t[2] = {-1.3, 2.2}, v[2] = {0.0, 0.0};
  const double eta[2] = {eta1, eta2};
  for (int step = 0; step < 60; ++step) {
    const double g[2] = {game.gradient(0, t[0], t[1]), game.gradient(1, t[1], t[0])};
    for (int i = 0; i < 2; ++i) {
      v[i] = beta * v[i] + g[i];
      t[i] = t[i] + eta[i] * v[i];
    }
    const auto& report = ga.update();
    dyn.update();
    REQUIRE(report.levels == 1);
    REQUIRE(ga.policies()(0) == t[0]);
    REQUIRE(ga.policies()(1) == t[1]);
    REQUIRE(ga.learner().state().velocity(0) == v[0]);
    REQUIRE(ga.learner().state().velocity(1) == v[1]);
    REQUIRE(dyn.policies() == ga.policies());
  }
}

TEST_CASE("Recursion<K> follows theta^(k) = theta + eta grad J(theta_i, theta_-i^(k-1)) level by level",
          "[unit][recursion]") {
  const MeetUp game;
  const double eta = 0.6;
  const Vector2 start(-0.4, 1.1);
  remarl::envs::MeetUpRecursiveGa<5> re(game, start, MeetUpLearnerConfig{eta, eta, 0.0});
  remarl::envs::MeetUpDynamicGa dyn(5, game, start, MeetUpLearnerConfig{eta, eta, 0.0});
  Vector2 theta = start;
  for (int step = 0; step < 10; ++step) {
    Vector2 prev = theta;  // level 0
    std::vector<double> steps;
    for (int k = 1; k <= 5; ++k) {
      const Vector2 next(theta(0) + eta * game.gradient(0, theta(0), prev(1)),
                         theta(1) + eta * game.gradient(1, theta(1), prev(0)));
      steps.push_back((next - prev).norm());
      prev = next;
    }
    theta = prev;
    const auto& report = re.update();
    const auto& report_dyn = dyn.update();
    REQUIRE(re.policies().isApprox(theta, 1e-14));
    REQUIRE(dyn.policies() == re.policies());  // Dynamic and compile-time K run the same code
    REQUIRE(report.step_sizes.size() == 5);
    for (std::size_t k = 0; k < 5; ++k) {
      CHECK(report.step_sizes[k] == Approx(steps[k]).epsilon(1e-10).margin(1e-15));
      CHECK(report_dyn.step_sizes[k] == report.step_sizes[k]);
    }
  }
}

// ---- Near the equilibrium: Figure 6 ---------------------------------------------------------------
namespace {
// ne_distance of theta^(k) for k = 0..max_k, all within the first update step from `theta`.
std::vector<double> level_distances(const MeetUp& game, const Vector2& theta, double eta, int max_k) {
  std::vector<double> out{game.ne_distance(theta)};
  for (int k = 1; k <= max_k; ++k) {
    remarl::envs::MeetUpDynamicGa re(k, game, theta, MeetUpLearnerConfig{eta, eta, 0.0});
    re.update();
    out.push_back(game.ne_distance(re.policies()));
  }
  return out;
}
}  // namespace

TEST_CASE("Near the equilibrium the distance within one step is non-increasing in the level and converges",
          "[unit][recursion]") {
  const MeetUp game;
  const Vector2 ne = game.nash_equilibrium();
  // 0.3 rad off each angle, both agents shifted to the same side of the line between them: the
  // slow eigen-direction of the game Jacobian (linearised coupling b = -L at the equilibrium),
  // along which level k's error obeys e^(k) = (1 - eta) e + eta |b| e^(k-1): monotone.
  const auto d = level_distances(game, ne + Vector2(0.3, -0.3), 0.3, 15);
  for (std::size_t k = 1; k < d.size(); ++k) CHECK(d[k] <= d[k - 1] + 1e-15);
  CHECK(std::abs(d[15] - d[14]) < 1e-9);  // converged
  CHECK(d[15] < d[1]);                    // and recursion did better than the plain step
  // Linearised prediction of the limit: e_inf = (1 - eta) / (1 - eta L) e (within nonlinearity).
  const double L = 1.0 / (std::sqrt(13.0) - 1.0);
  CHECK(d[15] == Approx(0.7 / (1.0 - 0.3 * L) * d[0]).epsilon(0.05));

  // The other eigen-direction (rotated: e^(k) = (1 - eta) e - eta |b| e^(k-1)) alternates: the plain
  // step lands closest. Measured, not hidden: recursion is not uniformly better on this game.
  const auto r = level_distances(game, ne + Vector2(0.3, 0.3), 0.3, 15);
  CHECK(r[2] > r[1]);
  CHECK(std::abs(r[15] - r[14]) < 1e-9);
}

TEST_CASE("gsppm's fixed point satisfies eq. 16 to 1e-10", "[unit][recursion]") {
  const MeetUp game;
  const Vector2 ne = game.nash_equilibrium();
  for (const Vector2& start : {Vector2(ne + Vector2(0.3, -0.3)), Vector2(-1.0, 0.5), Vector2(2.0, 2.0)}) {
    for (double eta : {0.3, 1.0, 2.0}) {
      MeetUpLearner l(game, start, MeetUpLearnerConfig{eta, eta, 0.0});
      const auto result = remarl::gsppm(l, 1e-13, 200);
      REQUIRE(result.converged);
      CHECK(result.levels == static_cast<int>(result.step_sizes.size()));
      const Vector2 inf = l.policies();
      // theta_i^inf = theta_i + eta grad_i J_i(theta_i, theta_-i^inf)   (eq. 16)
      CHECK(std::abs(inf(0) - (start(0) + eta * game.gradient(0, start(0), inf(1)))) < 1e-10);
      CHECK(std::abs(inf(1) - (start(1) + eta * game.gradient(1, start(1), inf(0)))) < 1e-10);
      CHECK(l.state().steps == 1);
    }
  }
}

TEST_CASE("gsppm reports a budget that runs out instead of throwing", "[unit][recursion]") {
  const MeetUp game;
  MeetUpLearner l(game, Vector2(-1.0, 0.5), MeetUpLearnerConfig{1.0, 1.0, 0.0});
  const auto result = remarl::gsppm(l, 1e-300, 3);
  CHECK_FALSE(result.converged);
  CHECK(result.levels == 3);
  CHECK(result.step_sizes.size() == 3);
}

// ---- Theorem 6.2 -----------------------------------------------------------------------------------
TEST_CASE("With eta < 1/(L(N-1)) the level step sizes shrink at least geometrically (Theorem 6.2)",
          "[unit][recursion]") {
  const MeetUp game;
  // L = 1/(sqrt(13) - 1) (derivation in meetup_test.cpp); N = 2, so eta < sqrt(13) - 1 ~ 2.606.
  // For N = 2, |theta_i^(k) - theta_i^(k-1)| = eta |g_i(theta_-i^(k-1)) - g_i(theta_-i^(k-2))|
  // <= eta L |theta_-i^(k-1) - theta_-i^(k-2)|, so step_k <= eta L step_{k-1}; and eq. 14 gives
  // step_k <= eta (eta L)^(k-1) N (N-1)^(k-1) grad_max with grad_max = 1 (a dot of unit vectors).
  const double L = 1.0 / (std::sqrt(13.0) - 1.0);
  const int N = 2;
  for (double eta : {0.3, 1.0, 2.0, 2.5}) {
    REQUIRE(eta < 1.0 / (L * (N - 1)));
    for (double t1 = -3.0; t1 < 3.1; t1 += 0.75)
      for (double t2 = -3.0; t2 < 3.1; t2 += 0.75) {
        remarl::envs::MeetUpRecursiveGa<12> re(game, Vector2(t1, t2), MeetUpLearnerConfig{eta, eta, 0.0});
        const auto& s = re.update().step_sizes;
        for (std::size_t k = 1; k < s.size(); ++k) {
          CHECK(s[k] <= eta * L * s[k - 1] * (1 + 1e-9) + 1e-15);
          CHECK(s[k] <= eta * std::pow(eta * L, static_cast<double>(k)) * N * std::pow(N - 1.0, k) + 1e-15);
        }
        CHECK(s[0] <= eta * N * 1.0);
      }
  }
}

// ---- Invalid settings ------------------------------------------------------------------------------
TEST_CASE("Invalid recursion settings raise remarl::Error", "[unit][recursion]") {
  const MeetUp game;
  const Vector2 th(0.0, 0.0);
  CHECK_THROWS_AS(remarl::envs::MeetUpDynamicGa(0, game, th), remarl::Error);
  CHECK_THROWS_AS(remarl::envs::MeetUpDynamicGa(-3, game, th), remarl::Error);
  CHECK_THROWS_WITH(remarl::envs::MeetUpDynamicGa(0, game, th),
                    Catch::Contains("remarl::Recursion") && Catch::Contains("(0 vs >= 1)"));
  remarl::envs::MeetUpDynamicGa ok(2, game, th);
  CHECK_THROWS_AS(ok.set_levels(0), remarl::Error);
  CHECK(ok.levels() == 2);
  ok.set_levels(4);
  CHECK(ok.update().step_sizes.size() == 4);

  MeetUpLearner l(game, th);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(remarl::gsppm(l, 0.0, 10), remarl::Error);
  CHECK_THROWS_AS(remarl::gsppm(l, -1e-6, 10), remarl::Error);
  CHECK_THROWS_AS(remarl::gsppm(l, nan, 10), remarl::Error);
  CHECK_THROWS_AS(remarl::gsppm(l, 1e-6, 0), remarl::Error);
  CHECK_THROWS_WITH(remarl::gsppm(l, 1e-6, 0),
                    Catch::Contains("remarl::gsppm") && Catch::Contains("max_levels"));
  CHECK(l.state().steps == 0);  // nothing ran
  CHECK_THROWS_AS(remarl::envs::MeetUpReGa(game, Vector2(nan, 0.0)), remarl::Error);
  CHECK_THROWS_AS(remarl::envs::MeetUpReGa(game, th, MeetUpLearnerConfig{-0.1, 0.1, 0.0}), remarl::Error);
}

// ---- Hooks, stats, custom distances, exception safety ----------------------------------------------
namespace {
struct Counting {
  using Policies = double;
  struct State {
    double theta = 1.0;
    int updates = 0;
  };
  State s;
  std::vector<std::string>* log = nullptr;

  const State& state() const { return s; }
  void restore(const State& saved) {
    s = saved;
    log->push_back("restore");
  }
  double policies() const { return s.theta; }
  int update(const double& other) {  // theta <- theta - 0.5 (theta - other / 2): returns a stat
    s.theta -= 0.5 * (s.theta - 0.5 * other);
    log->push_back("update");
    return ++s.updates;
  }
  void begin_update() { log->push_back("begin"); }
  std::string end_update() {
    log->push_back("end");
    return "critic";
  }
};

struct Throwing {
  using Policies = Eigen::VectorXf;
  using State = Eigen::VectorXf;
  State theta = Eigen::VectorXf::Ones(3);
  int level = 0;
  const State& state() const { return theta; }
  void restore(const State& s) { theta = s; }
  const Policies& policies() const { return theta; }
  void update(const Policies&) {
    theta.array() += 1.0f;
    if (++level == 2) throw std::runtime_error("level 2 failed");
  }
};

// Policies without a default distance: the member customisation point is used.
struct Pair {
  double a, b;
};
struct WithMemberDistance {
  using Policies = Pair;
  using State = Pair;
  State p{0.0, 0.0};
  const State& state() const { return p; }
  void restore(const State& s) { p = s; }
  const Policies& policies() const { return p; }
  void update(const Policies& o) { p = {p.a + 1.0 + o.b, p.b}; }
  double distance(const Pair& x, const Pair& y) const { return std::abs(x.a - y.a) + std::abs(x.b - y.b); }
};
}  // namespace

namespace adl_space {
struct Angles {
  double x;
};
double policy_distance(const Angles& p, const Angles& q) { return 10.0 * std::abs(p.x - q.x); }
struct WithAdlDistance {
  using Policies = Angles;
  using State = Angles;
  State p{0.0};
  const State& state() const { return p; }
  void restore(const State& s) { p = s; }
  const Policies& policies() const { return p; }
  void update(const Policies&) { p.x += 0.5; }
};
}  // namespace adl_space

TEST_CASE("Recursion calls begin_update and end_update once and collects per-level stats",
          "[unit][recursion]") {
  std::vector<std::string> log;
  remarl::Recursion<3, Counting> re;
  re.learner().log = &log;
  const auto& report = re.update();
  const std::vector<std::string> expected{"begin", "update", "restore", "update", "restore", "update", "end"};
  CHECK(log == expected);
  // Every level starts from updates == 0, so each returns 1.
  CHECK(report.stats == std::vector<int>{1, 1, 1});
  CHECK(report.end_stats == "critic");
  // theta^(1) = 0.5 + 0.25 = 0.75; theta^(2) = 0.5 + 0.25 * 0.75 = 0.6875; theta^(3) = 0.671875.
  CHECK(report.step_sizes[0] == Approx(0.25));
  CHECK(report.step_sizes[1] == Approx(0.0625));
  CHECK(report.step_sizes[2] == Approx(0.015625));
  CHECK(re.policies() == Approx(0.671875));

  log.clear();
  remarl::Recursion<1, Counting> plain;
  plain.learner().log = &log;
  plain.update();
  CHECK(log == std::vector<std::string>{"begin", "update", "end"});  // K == 1: no snapshot, no restore
}

TEST_CASE("A level that throws leaves the learner at its pre-update state", "[unit][recursion]") {
  remarl::Recursion<3, Throwing> re;
  CHECK_THROWS_AS(re.update(), std::runtime_error);
  CHECK(re.learner().theta.isApprox(Eigen::VectorXf::Ones(3)));
}

TEST_CASE("Step sizes use the member or ADL distance when Policies is not an Eigen type",
          "[unit][recursion]") {
  remarl::Recursion<2, WithMemberDistance> m;
  const auto& rm = m.update();
  // level 1: a = 0 + 1 + 0 = 1 (distance 1 from level 0); level 2 from a = 0: a = 1 + b = 1 -> 0.
  CHECK(rm.step_sizes == std::vector<double>{1.0, 0.0});
  remarl::Recursion<2, adl_space::WithAdlDistance> a;
  CHECK(a.update().step_sizes == std::vector<double>{5.0, 0.0});
  // Float Eigen policies: the distance is accumulated in double.
  struct FloatLearner {
    using Policies = Eigen::VectorXf;
    using State = Eigen::VectorXf;
    State t = Eigen::VectorXf::Zero(2);
    const State& state() const { return t; }
    void restore(const State& s) { t = s; }
    const Policies& policies() const { return t; }
    void update(const Policies&) { t << 3.0f, 4.0f; }
  };
  remarl::Recursion<2, FloatLearner> f;
  const auto& rf = f.update();
  CHECK(rf.step_sizes[0] == 5.0);
  CHECK(rf.step_sizes[1] == 0.0);
}

TEST_CASE("update(respond_to) makes level 1 respond to the given policies", "[unit][recursion]") {
  const MeetUp game;
  const Vector2 theta(0.1, -2.0), others(1.0, 2.0);
  remarl::envs::MeetUpReGa re(game, theta, MeetUpLearnerConfig{0.5, 0.5, 0.0});
  re.update(others);
  const Vector2 l1(theta(0) + 0.5 * game.gradient(0, theta(0), others(1)),
                   theta(1) + 0.5 * game.gradient(1, theta(1), others(0)));
  const Vector2 l2(theta(0) + 0.5 * game.gradient(0, theta(0), l1(1)),
                   theta(1) + 0.5 * game.gradient(1, theta(1), l1(0)));
  CHECK(re.policies().isApprox(l2, 1e-14));
  CHECK(re.last_report().step_sizes[0] == Approx((l1 - others).norm()));
}

// ---- No allocation after warm-up --------------------------------------------------------------------

namespace {
struct FlatAdamLike {  // a deep learner's shape: flat parameters + moments, State by reference
  struct State {
    Eigen::VectorXf theta, m;
    long step = 0;
  };
  using Policies = Eigen::VectorXf;
  State s{Eigen::VectorXf::Constant(1000, 0.5f), Eigen::VectorXf::Zero(1000), 0};
  const State& state() const { return s; }
  void restore(const State& saved) { s = saved; }
  const Policies& policies() const { return s.theta; }
  void update(const Policies& others) {
    s.m = 0.9f * s.m + 0.1f * (others - s.theta);
    s.theta += 0.1f * s.m;
    ++s.step;
  }
};

// FlatAdamLike with the optional save_state hook: Recursion fills its kept snapshot through it.
struct WithSaveState : FlatAdamLike {
  mutable int saves = 0;
  void save_state(State& out) const {
    ++saves;
    out.theta = s.theta;  // same sizes: into out's storage
    out.m = s.m;
    out.step = s.step;
  }
};
static_assert(remarl::HasSaveState<WithSaveState> && !remarl::HasSaveState<FlatAdamLike>);
static_assert(remarl::HasSaveState<remarl::Recursion<2, WithSaveState>>);
}  // namespace

TEST_CASE("Recursion takes its level-0 snapshot through save_state when the learner has it", "[unit][recursion]") {
  remarl::Recursion<3, WithSaveState> with;
  remarl::Recursion<3, FlatAdamLike> without;
  with.learner().s.theta.setLinSpaced(1000, -1.0f, 2.0f);
  without.learner().s.theta = with.learner().s.theta;
  for (int i = 0; i < 5; ++i) {
    with.update();
    without.update();
  }
  // The same levels from the same snapshots: bit for bit the same parameters and moments.
  CHECK(with.learner().s.theta == without.learner().s.theta);
  CHECK(with.learner().s.m == without.learner().s.m);
  CHECK(with.learner().s.step == 5);  // every level restarts from the snapshot: one step per update
  // The first update copies state() into the snapshot it keeps; the next four refill it.
  CHECK(with.learner().saves == 4);
  remarl_test::AllocationScope scope;
  with.update();
  CHECK(scope.count() == 0);
}

TEST_CASE("Recursion::update allocates nothing after the first update", "[unit][recursion][no-malloc]") {
  remarl::envs::MeetUpRecursiveGa<3> meetup(MeetUp{}, Vector2(-1.0, 0.5));
  remarl::Recursion<remarl::Dynamic, FlatAdamLike> flat(3);
  meetup.update();
  flat.update();  // warm-up: the snapshot and the Policies copy get their storage
  remarl_test::AllocationScope scope;
  for (int i = 0; i < 10; ++i) {
    meetup.update();
    flat.update();
  }
  CHECK(scope.count() == 0);
  CHECK(flat.learner().s.step == 11);
}

// ---- The level-aware contract ----------------------------------------------------------------------

namespace {
// Records the level each update is told, and counts begin_update calls (its result is reported).
struct LevelAware {
  using Policies = double;
  using State = double;
  double theta = 1.0;
  std::vector<int>* levels = nullptr;
  int begins = 0;
  const State& state() const { return theta; }
  void restore(const State& s) { theta = s; }
  const Policies& policies() const { return theta; }
  int update(const Policies& others, int level) {
    levels->push_back(level);
    theta = 1.0 + 0.5 * others;  // contraction to the fixed point 2
    return level * 10;
  }
  int begin_update() { return ++begins; }
};
static_assert(remarl::HasLevelUpdate<LevelAware> && !remarl::HasPlainUpdate<LevelAware>);
static_assert(remarl::Learner<LevelAware>);
}  // namespace

TEST_CASE("A level-aware learner is told its level by Recursion and gsppm; begin_update's result is reported",
          "[unit][recursion]") {
  std::vector<int> levels;
  remarl::Recursion<3, LevelAware> re;
  re.learner().levels = &levels;
  const auto& r = re.update();
  CHECK(levels == std::vector<int>{1, 2, 3});
  CHECK(r.stats == std::vector<int>{10, 20, 30});
  CHECK(r.begin_stats == 1);
  // theta^(k) = 1 + theta^(k-1) / 2 from theta^(0) = 1: 1.5, 1.75, 1.875.
  CHECK(re.policies() == 1.875);
  CHECK(r.step_sizes == std::vector<double>{0.5, 0.25, 0.125});

  levels.clear();
  re.restore(1.0);
  const auto& r2 = re.update(1.0, 2);  // as a Learner: the first level run is level 2
  CHECK(levels == std::vector<int>{2, 3, 4});
  CHECK(r2.begin_stats == 2);
  CHECK_THROWS_WITH(re.update(1.0, 0), Catch::Contains("first_level"));

  levels.clear();
  LevelAware l;
  l.levels = &levels;
  const remarl::GsppmResult g = remarl::gsppm(l, 1e-3, 100);
  REQUIRE(g.converged);
  CHECK(g.levels == 10);  // step k is 2^-k: the first below 1e-3 is 2^-10
  for (int k = 1; k <= g.levels; ++k) CHECK(levels[static_cast<std::size_t>(k - 1)] == k);
  CHECK(l.begins == 1);
}
