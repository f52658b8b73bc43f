// Tests of ImportanceRatio: hand examples of the joint ratio, dead agents, 27 agents in log space.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>

#include "remarl/objectives/importance_ratio.hpp"
#include "remarl/objectives/ppo_loss.hpp"

using remarl::Flags;
using remarl::ImportanceRatio;
using remarl::Index;
using remarl::Vector;

TEST_CASE("ImportanceRatio non-self factor on a hand example", "[unit][objectives][recursion]") {
  // One sample, 3 agents. Probabilities of the taken actions: old 0.5, 0.25, 0.2;
  // previous level 0.6, 0.5, 0.1.
  Vector old_p(3), prev_p(3);
  old_p << 0.5f, 0.25f, 0.2f;
  prev_p << 0.6f, 0.5f, 0.1f;
  Vector lo(3), lp(3), lf(3);
  for (Index j = 0; j < 3; ++j) {
    lo(j) = std::log(old_p(j));
    lp(j) = std::log(prev_p(j));
  }
  ImportanceRatio::non_self_log_factor(lp, lo, nullptr, 3, lf);
  // agent 0: (0.5/0.25)(0.1/0.2) = 1; agent 1: (0.6/0.5)(0.1/0.2) = 0.6; agent 2: 1.2*2 = 2.4
  CHECK(std::exp(lf(0)) == Approx(1.0).epsilon(1e-5));
  CHECK(std::exp(lf(1)) == Approx(0.6).epsilon(1e-5));
  CHECK(std::exp(lf(2)) == Approx(2.4).epsilon(1e-5));
}

TEST_CASE("ImportanceRatio: dead agents have factor 1 and leave the products of the others", "[unit][objectives]") {
  Vector lo(3), lp(3), lf(3);
  lo << std::log(0.5f), std::log(0.25f), std::log(0.2f);
  lp << std::log(0.6f), std::log(0.5f), std::log(0.1f);
  Flags active(3);
  active << 1, 0, 1;  // agent 1 is dead
  ImportanceRatio::non_self_log_factor(lp, lo, &active, 3, lf);
  CHECK(std::exp(lf(0)) == Approx(0.5).epsilon(1e-5));  // only agent 2: 0.1/0.2
  CHECK(lf(1) == 0.0f);                                  // dead: factor exactly 1
  CHECK(std::exp(lf(2)) == Approx(1.2).epsilon(1e-5));  // only agent 0: 0.6/0.5
}

TEST_CASE("Joint ratio weights the surrogate as in the paper", "[unit][objectives][recursion]") {
  // Self ratio 1.05 (inside the clip range of 0.2). Advantage > 0:
  // others raised their probabilities (factor 1.1): larger weight; lowered (0.9): smaller.
  const double eps = 0.2, self = 1.05;
  auto grad = [&](double factor, double adv) {
    return -remarl::clipped_surrogate(self * factor, adv, eps).dloss_dlogp;  // ascent direction
  };
  const double base = grad(1.0, 1.0), raised = grad(1.1, 1.0), lowered = grad(0.9, 1.0);
  CHECK(base == Approx(1.05));
  CHECK(raised == Approx(1.05 * 1.1));
  CHECK(lowered == Approx(1.05 * 0.9));
  CHECK(raised > base);
  CHECK(lowered < base);
  // The clip applies to the whole product: 1.05 * 1.2 = 1.26 > 1.2 with A > 0 -> clipped, no push.
  const auto clipped = remarl::clipped_surrogate(self * 1.2, 1.0, eps);
  CHECK(clipped.clipped);
  CHECK(clipped.dloss_dlogp == 0.0);
  CHECK(clipped.loss == Approx(-1.2));
  // Negative advantage: others raised -> the self agent is pushed down harder (larger magnitude).
  CHECK(std::abs(grad(1.1, -1.0)) > std::abs(grad(1.0, -1.0)));
  CHECK(grad(1.1, -1.0) < 0.0);
}

TEST_CASE("ImportanceRatio with 27 agents and log-ratios of +-30 stays finite", "[unit][objectives][recursion]") {
  const Index n = 27;
  Vector lo = Vector::Constant(n, -2.0f), lp(n), lf(n);
  for (Index j = 0; j < n; ++j) lp(j) = -2.0f + (j % 2 == 0 ? 30.0f : -30.0f);  // 14 x +30, 13 x -30
  // The naive product of raw ratios overflows float on the way: e^30 ^ 14 = e^420.
  float naive = 1.0f;
  for (Index j = 0; j < n; j += 2) naive *= std::exp(30.0f);
  CHECK(std::isinf(naive));
  ImportanceRatio::non_self_log_factor(lp, lo, nullptr, n, lf);
  // Sum of the others' log-ratios: total = +30; agent with +30 -> 0, agent with -30 -> +60.
  for (Index i = 0; i < n; ++i) {
    REQUIRE(std::isfinite(lf(i)));
    CHECK(lf(i) == Approx(i % 2 == 0 ? 0.0 : 60.0).margin(1e-4));
    const float r = ImportanceRatio::ratio(lp(i), lo(i), lf(i));
    REQUIRE(std::isfinite(r));
    for (float adv : {-3.0f, 3.0f}) {
      const auto term = remarl::clipped_surrogate(r, adv, 0.2f);
      CHECK(std::isfinite(term.loss));
      CHECK(std::isfinite(term.dloss_dlogp));
    }
  }
  // All 27 at +30: the log factor is 780, the ratio is clamped to e^30, still finite.
  lp = lo.array() + 30.0f;
  ImportanceRatio::non_self_log_factor(lp, lo, nullptr, n, lf);
  CHECK(lf(0) == Approx(780.0));
  const float r = ImportanceRatio::ratio(lp(0), lo(0), lf(0));
  CHECK(std::isfinite(r));
  CHECK(r == Approx(std::exp(30.0)).epsilon(1e-5));
  CHECK(std::isfinite(remarl::clipped_surrogate(r, -1.0f, 0.2f).loss));
}

TEST_CASE("ImportanceRatio rejects mismatched lengths", "[unit][objectives]") {
  Vector a(6), b(5), c(6);
  CHECK_THROWS_WITH(ImportanceRatio::non_self_log_factor(a, b, nullptr, 3, c), Catch::Contains("logp_old"));
  CHECK_THROWS_WITH(ImportanceRatio::non_self_log_factor(a, a, nullptr, 4, c),
                    Catch::Contains("not a multiple of 4"));
}
