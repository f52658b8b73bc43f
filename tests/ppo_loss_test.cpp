// Tests of the PPO losses against finite differences (double) and hand computations.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>

#include "remarl/objectives/importance_ratio.hpp"
#include "remarl/objectives/ppo_loss.hpp"

namespace {

// log softmax of 3 logits at action a (double): the policy of one sample.
double log_prob(const double z[3], int a) {
  const double m = std::max({z[0], z[1], z[2]});
  const double lse = m + std::log(std::exp(z[0] - m) + std::exp(z[1] - m) + std::exp(z[2] - m));
  return z[a] - lse;
}

}  // namespace

TEST_CASE("Clipped surrogate gradient matches finite differences in double", "[unit][objectives]") {
  // loss(z) = clipped_surrogate(exp(logp(z) - logp_old + log_factor), A, eps) for logits z;
  // analytic dloss/dz = dloss/dlogp * (onehot(a) - softmax(z)).
  const double eps = 0.2;
  struct Case {
    double z[3];
    int a;
    double logp_old, log_factor, adv;
    bool expect_clipped;
  };
  const Case cases[] = {
      {{0.3, -0.2, 0.1}, 0, std::log(0.4), 0.0, 1.5, false},    // inside the trust region
      {{0.3, -0.2, 0.1}, 0, std::log(0.4), 0.1, -0.7, false},   // with a non-self weight
      {{1.5, -0.2, 0.1}, 0, std::log(0.3), 0.0, 2.0, true},     // r > 1 + eps, A > 0: clipped
      {{1.5, -0.2, 0.1}, 0, std::log(0.3), 0.0, -2.0, false},   // r > 1 + eps, A < 0: not clipped
      {{-1.0, 0.5, 0.1}, 0, std::log(0.4), 0.0, -1.0, true},    // r < 1 - eps, A < 0: clipped
      {{-1.0, 0.5, 0.1}, 0, std::log(0.4), -0.3, 1.0, false},   // r < 1 - eps, A > 0: not clipped
  };
  for (const Case& c : cases) {
    auto loss = [&](const double z[3]) {
      const double r = remarl::ImportanceRatio::ratio(log_prob(z, c.a), c.logp_old, c.log_factor);
      return remarl::clipped_surrogate(r, c.adv, eps);
    };
    const auto term = loss(c.z);
    CHECK(term.clipped == c.expect_clipped);
    const double m = std::max({c.z[0], c.z[1], c.z[2]});
    const double s = std::exp(c.z[0] - m) + std::exp(c.z[1] - m) + std::exp(c.z[2] - m);
    for (int k = 0; k < 3; ++k) {
      const double pk = std::exp(c.z[k] - m) / s;
      const double analytic = term.dloss_dlogp * ((k == c.a ? 1.0 : 0.0) - pk);
      double zp[3] = {c.z[0], c.z[1], c.z[2]}, zm[3] = {c.z[0], c.z[1], c.z[2]};
      const double h = 1e-6;
      zp[k] += h;
      zm[k] -= h;
      const double numeric = (loss(zp).loss - loss(zm).loss) / (2 * h);
      CHECK(analytic == Approx(numeric).margin(1e-7));
    }
  }
}

TEST_CASE("Clipped surrogate equals the hand values of min of rA and clipped rA", "[unit][objectives]") {
  CHECK(remarl::clipped_surrogate(1.1, 2.0, 0.2).loss == Approx(-2.2));
  CHECK(remarl::clipped_surrogate(1.5, 2.0, 0.2).loss == Approx(-2.4));
  CHECK(remarl::clipped_surrogate(1.5, -2.0, 0.2).loss == Approx(3.0));
  CHECK(remarl::clipped_surrogate(0.5, -2.0, 0.2).loss == Approx(1.6));
  CHECK(remarl::clipped_surrogate(0.5, 2.0, 0.2).loss == Approx(-1.0));
}

TEST_CASE("Clipped value loss and its gradient against finite differences", "[unit][objectives]") {
  const double eps = 0.2;
  struct Case {
    double v, v_old, ret;
  };
  // unclipped larger; clipped larger with the clip active (no gradient); clipped larger, inactive.
  const Case cases[] = {{1.0, 0.9, 2.0}, {1.5, 1.0, 0.5}, {0.3, 1.0, 2.0}, {1.1, 1.0, 1.05}};
  for (const Case& c : cases) {
    const auto term = remarl::clipped_value_loss(c.v, c.v_old, c.ret, eps);
    const double vc = c.v_old + std::clamp(c.v - c.v_old, -eps, eps);
    CHECK(term.loss == Approx(0.5 * std::max((c.v - c.ret) * (c.v - c.ret), (vc - c.ret) * (vc - c.ret))));
    const double h = 1e-6;
    const double numeric = (remarl::clipped_value_loss(c.v + h, c.v_old, c.ret, eps).loss -
                            remarl::clipped_value_loss(c.v - h, c.v_old, c.ret, eps).loss) / (2 * h);
    CHECK(term.dloss_dv == Approx(numeric).margin(1e-6));
  }
  // Case 2: V = 1.5, V_old = 1, R = 0.5: V_clip = 1.2, (1.0)^2 > (0.7)^2 -> unclipped, grad 1.0.
  CHECK(remarl::clipped_value_loss(1.5, 1.0, 0.5, eps).dloss_dv == Approx(1.0));
  // Case 3: V = 0.3, V_old = 1, R = 2: V_clip = 0.8, (1.7)^2 > (1.2)^2 -> unclipped, grad -1.7.
  CHECK(remarl::clipped_value_loss(0.3, 1.0, 2.0, eps).dloss_dv == Approx(-1.7));
  // V = 1.5, V_old = 1, R = 1.6: V_clip = 1.2, (0.1)^2 < (0.4)^2 -> clipped branch, clip active: 0.
  CHECK(remarl::clipped_value_loss(1.5, 1.0, 1.6, eps).dloss_dv == 0.0);
  CHECK(remarl::clipped_value_loss(1.5, 1.0, 1.6, eps).loss == Approx(0.08));
  // Without clipping: plain squared error.
  CHECK(remarl::clipped_value_loss(1.5, 1.0, 1.6, 0.0).dloss_dv == Approx(-0.1));
}

TEST_CASE("Per-minibatch advantage normalisation skips inactive entries", "[unit][objectives]") {
  remarl::Vector a(5);
  a << 1.0f, 2.0f, 100.0f, 3.0f, 4.0f;
  remarl::Flags active(5);
  active << 1, 1, 0, 1, 1;
  const auto m = remarl::normalize_advantages(a, &active);
  // mean 2.5, population variance (2.25 + 0.25 + 0.25 + 2.25) / 4 = 1.25
  CHECK(m.mean == Approx(2.5));
  CHECK(m.std == Approx(std::sqrt(1.25)));
  CHECK(m.count == 4);
  CHECK(a(0) == Approx(-1.5 / std::sqrt(1.25)));
  CHECK(a(4) == Approx(1.5 / std::sqrt(1.25)));
  CHECK(a(2) == 100.0f);
}

TEST_CASE("Self-clipped weighted surrogate (our variant) equals hand values", "[unit][objectives]") {
  using remarl::self_clipped_weighted_surrogate;
  const double eps = 0.2, delta = 0.2;
  // ρ = 1.1, w = 1.5 -> truncated to 1.2; A = 2: ρ ≤ 1 + ε, unclipped: loss = −1.2·1.1·2, same slope.
  auto t = self_clipped_weighted_surrogate(1.1, std::log(1.5), 2.0, eps, delta);
  CHECK(t.loss == Approx(-2.64));
  CHECK(t.dloss_dlogp == Approx(-2.64));
  CHECK_FALSE(t.clipped);
  // ρ = 1.3 > 1 + ε with A = 2: the clipped branch, loss = −1.2·1.2·2, no gradient.
  t = self_clipped_weighted_surrogate(1.3, std::log(1.5), 2.0, eps, delta);
  CHECK(t.loss == Approx(-2.88));
  CHECK(t.dloss_dlogp == 0.0);
  CHECK(t.clipped);
  // w = 0.9 (inside [0.8, 1.2]), ρ = 1, A = −1: loss = −0.9·(−1) = 0.9, ∂/∂log π' = −0.9·1·(−1).
  t = self_clipped_weighted_surrogate(1.0, std::log(0.9), -1.0, eps, delta);
  CHECK(t.loss == Approx(0.9));
  CHECK(t.dloss_dlogp == Approx(0.9));
  // The joint clip of eq. 8 would have cut this sample: ρ·w = 1.3·... here ρ = 1, w = 1.5 -> 1.5 > 1.2
  // with A > 0 gives eq. 8 no gradient, while the variant keeps the self gradient, weighted 1.2.
  CHECK(remarl::clipped_surrogate(1.5, 2.0, eps).dloss_dlogp == 0.0);
  CHECK(self_clipped_weighted_surrogate(1.0, std::log(1.5), 2.0, eps, delta).dloss_dlogp == Approx(-2.4));
  // A tiny weight is truncated from below at 1 − δ; δ = 0 is weight 1 (MAPPO); log factor 0 is
  // eq. 5's term exactly; a huge log factor stays finite.
  CHECK(self_clipped_weighted_surrogate(1.0, -50.0, 1.0, eps, delta).loss == Approx(-0.8));
  CHECK(self_clipped_weighted_surrogate(1.05, 0.4, 1.0, eps, 0.0).loss == Approx(-1.05));
  const auto plain = remarl::clipped_surrogate(1.05f, 0.7f, 0.2f);
  const auto zero = self_clipped_weighted_surrogate(1.05f, 0.0f, 0.7f, 0.2f, 0.2f);
  CHECK(zero.loss == plain.loss);
  CHECK(zero.dloss_dlogp == plain.dloss_dlogp);
  CHECK(std::isfinite(self_clipped_weighted_surrogate(1.0f, 1e6f, 1.0f, 0.2f, 1e9f).loss));
}
