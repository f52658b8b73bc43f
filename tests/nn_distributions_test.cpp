// Tests of nn/categorical.hpp, nn/gaussian.hpp and nn/gumbel_softmax.hpp: hand-computed values,
// finite-difference gradients in double, sampling statistics, masks, errors, no allocation.
// SPDX-License-Identifier: MIT
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "alloc_counter.hpp"
#include "gradient_check.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/gaussian.hpp"
#include "remarl/nn/gumbel_softmax.hpp"

using remarl::FlagMatrix;
using remarl::Index;
using remarl::Rng;
using remarl::VectorI;

namespace {

Eigen::MatrixXd random_matrix(Index r, Index c, Rng& rng, double lo = -2, double hi = 2) {
  Eigen::MatrixXd m(r, c);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(lo, hi);
  return m;
}

/// A mask with roughly a third of the entries off and at least one action on per column.
FlagMatrix random_mask(Index n, Index batch, Rng& rng) {
  FlagMatrix m(n, batch);
  for (Index b = 0; b < batch; ++b) {
    for (Index j = 0; j < n; ++j) m(j, b) = rng.uniform() < 0.66 ? 1 : 0;
    m(static_cast<Index>(rng.below(static_cast<std::uint64_t>(n))), b) = 1;
  }
  return m;
}

VectorI random_available_actions(const FlagMatrix& mask, Rng& rng) {
  VectorI a(mask.cols());
  for (Index b = 0; b < mask.cols(); ++b) {
    do {
      a(b) = static_cast<int>(rng.below(static_cast<std::uint64_t>(mask.rows())));
    } while (mask(a(b), b) == 0);
  }
  return a;
}

}  // namespace

TEST_CASE("Categorical probabilities, log-probs and entropy match hand values", "[unit][nn][categorical]") {
  // Column 0: logits (0, ln 2, ln 3) -> p = (1/6, 2/6, 3/6). Column 1: same logits with
  // action 2 masked -> p = (1/3, 2/3, 0).
  remarl::Matrix logits(3, 2);
  logits.col(0) << 0.0f, std::log(2.0f), std::log(3.0f);
  logits.col(1) = logits.col(0);
  FlagMatrix mask(3, 2);
  mask << 1, 1, 1, 1, 1, 0;
  remarl::nn::Categorical pi;
  pi.compute(logits, mask);
  CHECK(pi.probs()(0, 0) == Approx(1.0 / 6));
  CHECK(pi.probs()(2, 0) == Approx(0.5));
  CHECK(pi.probs()(0, 1) == Approx(1.0 / 3));
  CHECK(pi.probs()(1, 1) == Approx(2.0 / 3));
  CHECK(pi.probs()(2, 1) == 0.0f);  // exactly
  CHECK(pi.log_probs()(2, 1) == -std::numeric_limits<float>::infinity());
  VectorI a(2);
  a << 1, 0;
  remarl::Vector logp(2), h(2);
  pi.log_prob(a, logp);
  CHECK(logp(0) == Approx(std::log(2.0 / 6)));
  CHECK(logp(1) == Approx(std::log(1.0 / 3)));
  pi.entropy(h);
  const double h0 = -(1.0 / 6 * std::log(1.0 / 6) + 2.0 / 6 * std::log(2.0 / 6) + 0.5 * std::log(0.5));
  const double h1 = -(1.0 / 3 * std::log(1.0 / 3) + 2.0 / 3 * std::log(2.0 / 3));
  CHECK(h(0) == Approx(h0));
  CHECK(h(1) == Approx(h1));
  // Greedy: the best action of column 1 (action 2) is masked, so action 1 is chosen.
  VectorI g(2);
  pi.greedy(g);
  CHECK(g(0) == 2);
  CHECK(g(1) == 1);
  // Large logits do not overflow (max subtraction).
  remarl::Matrix big(2, 1);
  big << 1000.0f, 999.0f;
  pi.compute(big);
  CHECK(pi.probs()(0, 0) == Approx(1.0 / (1.0 + std::exp(-1.0))));
}

TEST_CASE("Categorical log-prob and entropy gradients match finite differences", "[unit][nn][categorical][gradient]") {
  using Cat = remarl::nn::BasicCategorical<double>;
  Rng rng(17);
  const Index n = 5, batch = 7;
  const Eigen::MatrixXd logits = random_matrix(n, batch, rng);
  for (bool masked : {false, true}) {
    INFO("masked " << masked);
    const FlagMatrix mask = masked ? random_mask(n, batch, rng) : FlagMatrix::Ones(n, batch);
    const VectorI actions = random_available_actions(mask, rng);
    const Eigen::VectorXd w = random_matrix(batch, 1, rng);
    Cat pi;
    auto logp_loss = [&](const Eigen::MatrixXd& z) {
      Cat c;
      c.compute(z, mask);
      Eigen::VectorXd lp(batch);
      c.log_prob(actions, lp);
      return w.dot(lp);
    };
    auto entropy_loss = [&](const Eigen::MatrixXd& z) {
      Cat c;
      c.compute(z, mask);
      Eigen::VectorXd h(batch);
      c.entropy(h);
      return w.dot(h);
    };
    pi.compute(logits, mask);
    Eigen::MatrixXd d_logp = Eigen::MatrixXd::Zero(n, batch), d_ent = Eigen::MatrixXd::Zero(n, batch);
    pi.log_prob_grad(actions, w, d_logp);
    pi.entropy_grad(w, d_ent);
    CHECK(remarl_test::relative_error(d_logp, remarl_test::numerical_gradient_matrix(logp_loss, logits)) < 1e-6);
    CHECK(remarl_test::relative_error(d_ent, remarl_test::numerical_gradient_matrix(entropy_loss, logits)) < 1e-6);
    // Masked entries get exactly zero gradient.
    for (Index i = 0; i < mask.size(); ++i)
      if (mask.data()[i] == 0) {
        CHECK(d_logp.data()[i] == 0.0);
        CHECK(d_ent.data()[i] == 0.0);
      }
  }
}

TEST_CASE("Categorical never samples masked actions and matches the softmax over 1e5 draws", "[unit][nn][categorical][sampling]") {
  const Index n = 5, batch = 1000, rounds = 100;
  remarl::Matrix logits(n, batch);
  const double z[5] = {0.3, 2.0, -0.5, 1.0, 0.0};
  for (Index j = 0; j < n; ++j) logits.row(j).setConstant(static_cast<float>(z[j]));
  FlagMatrix mask = FlagMatrix::Ones(n, batch);
  mask.row(1).setZero();  // the most likely action is masked out
  mask.row(3).setZero();
  // Expected frequencies, by hand: softmax of (0.3, -0.5, 0.0) over actions {0, 2, 4}.
  const double total = std::exp(0.3) + std::exp(-0.5) + std::exp(0.0);
  const double expected[5] = {std::exp(0.3) / total, 0, std::exp(-0.5) / total, 0, 1.0 / total};
  remarl::nn::Categorical pi;
  pi.compute(logits, mask);
  Rng rng(2024);
  VectorI a(batch);
  std::vector<double> count(n, 0.0);
  for (Index r = 0; r < rounds; ++r) {
    pi.sample(rng, a);
    for (Index b = 0; b < batch; ++b) count[static_cast<std::size_t>(a(b))] += 1;
  }
  const double draws = static_cast<double>(batch * rounds);
  CHECK(count[1] == 0);
  CHECK(count[3] == 0);
  for (Index j : {0, 2, 4}) {
    const double p = expected[j];
    const double sd = std::sqrt(p * (1 - p) / draws);
    INFO("action " << j << " frequency " << count[static_cast<std::size_t>(j)] / draws << " expected " << p);
    CHECK(std::abs(count[static_cast<std::size_t>(j)] / draws - p) < 5 * sd);
  }
}

TEST_CASE("Categorical errors name the column and the shapes", "[unit][nn][categorical][errors]") {
  remarl::nn::Categorical pi;
  remarl::Matrix logits = remarl::Matrix::Zero(4, 5);
  FlagMatrix mask = FlagMatrix::Ones(4, 5);
  mask.col(3).setZero();
  CHECK_THROWS_AS(pi.compute(logits, mask), remarl::Error);
  CHECK_THROWS_WITH(pi.compute(logits, mask),
                    Catch::Contains("mask column 3 has no available action (mask 4 x 5, logits 4 x 5)"));
  logits(1, 2) = std::numeric_limits<float>::quiet_NaN();
  CHECK_THROWS_WITH(pi.compute(logits), Catch::Contains("at row 1, column 2 (logits 4 x 5)"));
  logits(1, 2) = 0.0f;
  CHECK_THROWS_WITH(pi.compute(logits, FlagMatrix::Ones(3, 5)),
                    Catch::Contains("mask has shape 3 x 5, expected 4 x 5"));
  pi.compute(logits);
  VectorI bad(5);
  bad << 0, 1, 2, 4, 0;
  remarl::Vector out(5);
  CHECK_THROWS_WITH(pi.log_prob(bad, out), Catch::Contains("actions range over [0, 4], expected [0, 3]"));
  VectorI short_actions(3);
  Rng rng1(1);
  CHECK_THROWS_WITH(pi.sample(rng1, short_actions), Catch::Contains("actions has shape 3 x 1, expected 5 x 1"));
}

TEST_CASE("Categorical allocates nothing after warm-up", "[unit][nn][categorical][no-malloc]") {
  Rng rng(3);
  const Index n = 9, batch = 512;
  const remarl::Matrix logits = random_matrix(n, batch, rng).cast<float>();
  const FlagMatrix mask = random_mask(n, batch, rng);
  remarl::nn::Categorical pi;
  VectorI a(batch);
  remarl::Vector lp(batch), h(batch), w = remarl::Vector::Ones(batch);
  remarl::Matrix d = remarl::Matrix::Zero(n, batch);
  pi.compute(logits, mask);
  remarl_test::AllocationScope scope;
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(false);  // also catches Eigen's own mallocs
#endif
  for (int i = 0; i < 2; ++i) {
    pi.compute(logits, mask);
    pi.sample(rng, a);
    pi.greedy(a);
    pi.log_prob(a, lp);
    pi.entropy(h);
    pi.log_prob_grad(a, w, d);
    pi.entropy_grad(w, d);
  }
#ifdef EIGEN_RUNTIME_NO_MALLOC
  Eigen::internal::set_is_malloc_allowed(true);
#endif
  CHECK(scope.count() == 0);
}

TEST_CASE("Gaussian log-prob and entropy match hand values", "[unit][nn][gaussian]") {
  using G = remarl::nn::Gaussian;
  // 2-D, log σ = (0, ln 2), μ = (1, -1), a = (2, 1): z = (1, 1) ->
  // log π = -(1 + 1)/2 - (0 + ln 2) - ln 2π.
  remarl::Matrix mean(2, 1), a(2, 1);
  mean << 1.0f, -1.0f;
  a << 2.0f, 1.0f;
  remarl::Vector log_std(2), out(1);
  log_std << 0.0f, std::log(2.0f);
  G::log_prob(mean, log_std, a, out);
  const double log2pi = std::log(2 * std::numbers::pi);
  CHECK(out(0) == Approx(-1.0 - std::log(2.0) - log2pi));
  CHECK(G::entropy(log_std) == Approx(2 * (0.5 + 0.5 * log2pi) + std::log(2.0)));
  CHECK_THROWS_WITH(G::log_prob(mean, remarl::Vector::Zero(3), a, out),
                    Catch::Contains("log_std has shape 3 x 1, expected 2 x 1"));
}

TEST_CASE("Gaussian gradients match finite differences", "[unit][nn][gaussian][gradient]") {
  using G = remarl::nn::BasicGaussian<double>;
  Rng rng(5);
  const Index d = 3, batch = 6;
  const Eigen::MatrixXd mean = random_matrix(d, batch, rng), actions = random_matrix(d, batch, rng);
  const Eigen::VectorXd log_std = random_matrix(d, 1, rng, -1, 0.5), w = random_matrix(batch, 1, rng);
  auto loss = [&](const Eigen::MatrixXd& m, const Eigen::VectorXd& ls) {
    Eigen::VectorXd lp(batch);
    G::log_prob(m, ls, actions, lp);
    return w.dot(lp);
  };
  Eigen::MatrixXd dmean = Eigen::MatrixXd::Zero(d, batch);
  Eigen::VectorXd dls = Eigen::VectorXd::Zero(d);
  G::log_prob_grad(mean, log_std, actions, w, dmean, dls);
  const Eigen::MatrixXd fd_mean =
      remarl_test::numerical_gradient_matrix([&](const Eigen::MatrixXd& m) { return loss(m, log_std); }, mean);
  const Eigen::VectorXd fd_ls =
      remarl_test::numerical_gradient([&](const Eigen::VectorXd& ls) { return loss(mean, ls); }, log_std);
  CHECK(remarl_test::relative_error(dmean, fd_mean) < 1e-6);
  CHECK(remarl_test::relative_error(dls, fd_ls) < 1e-6);
  // Entropy: d(c · H)/d log σ by finite differences.
  Eigen::VectorXd dh = Eigen::VectorXd::Zero(d);
  G::entropy_grad(log_std, 2.5, dh);
  const Eigen::VectorXd fd_h =
      remarl_test::numerical_gradient([&](const Eigen::VectorXd& ls) { return 2.5 * G::entropy(ls); }, log_std);
  CHECK(remarl_test::relative_error(dh, fd_h) < 1e-6);
}

TEST_CASE("Gaussian samples have the requested mean and standard deviation", "[unit][nn][gaussian][sampling]") {
  const Index batch = 50000;
  remarl::Matrix mean(2, batch);
  mean.row(0).setConstant(1.5f);
  mean.row(1).setConstant(-2.0f);
  remarl::Vector log_std(2);
  log_std << std::log(0.5f), std::log(2.0f);
  remarl::Matrix a(2, batch);
  Rng rng(8);
  remarl::nn::Gaussian::sample(mean, log_std, rng, a);
  const double sd[2] = {0.5, 2.0}, mu[2] = {1.5, -2.0};
  for (Index i = 0; i < 2; ++i) {
    const Eigen::VectorXd x = a.row(i).transpose().cast<double>();
    const double m = x.mean();
    const double s = std::sqrt((x.array() - m).square().mean());
    CHECK(std::abs(m - mu[i]) < 5 * sd[i] / std::sqrt(double(batch)));
    CHECK(s == Approx(sd[i]).epsilon(0.02));
  }
}

TEST_CASE("Gumbel-softmax forward is the hard argmax and backward the soft gradient", "[unit][nn][gumbel]") {
  using GS = remarl::nn::BasicGumbelSoftmax<double>;
  // Hand example: logits (1, 2, 0), noise (0.5, -1, 0.2) -> logits + g = (1.5, 1, 0.2) -> action 0.
  Eigen::MatrixXd logits(3, 1), noise(3, 1);
  logits << 1, 2, 0;
  noise << 0.5, -1, 0.2;
  GS gs(0.5);
  const Eigen::MatrixXd& y = gs.sample_with_noise(logits, noise);
  CHECK(y(0, 0) == 1.0);
  CHECK(y(1, 0) == 0.0);
  CHECK(y(2, 0) == 0.0);
  CHECK(gs.actions()(0) == 0);
  // soft = softmax((1.5, 1, 0.2) / 0.5) = softmax(3, 2, 0.4)
  const double e0 = std::exp(3.0), e1 = std::exp(2.0), e2 = std::exp(0.4);
  CHECK(gs.soft()(1, 0) == Approx(e1 / (e0 + e1 + e2)));
  // With a mask hiding action 0, action 1 is chosen.
  FlagMatrix mask(3, 1);
  mask << 0, 1, 1;
  gs.sample_with_noise(logits, noise, mask);
  CHECK(gs.actions()(0) == 1);
  CHECK(gs.soft()(0, 0) == 0.0);
  // Backward = gradient of Σ dy ⊙ soft(logits) at fixed noise, by finite differences.
  Rng rng(12);
  const Index n = 6, batch = 5;
  const Eigen::MatrixXd z = random_matrix(n, batch, rng), g = random_matrix(n, batch, rng), dy = random_matrix(n, batch, rng);
  const FlagMatrix m = random_mask(n, batch, rng);
  for (bool masked : {false, true}) {
    GS s(0.7);
    auto loss = [&](const Eigen::MatrixXd& zz) {
      GS t(0.7);
      if (masked) t.sample_with_noise(zz, g, m);
      else t.sample_with_noise(zz, g);
      return (t.soft().array() * dy.array()).sum();
    };
    if (masked) s.sample_with_noise(z, g, m);
    else s.sample_with_noise(z, g);
    Eigen::MatrixXd dz = Eigen::MatrixXd::Zero(n, batch);
    s.backward(dy, dz);
    CHECK(remarl_test::relative_error(dz, remarl_test::numerical_gradient_matrix(loss, z)) < 1e-6);
  }
  CHECK_THROWS_WITH(GS(0.0), Catch::Contains("tau = 0"));
  CHECK_THROWS_WITH(GS(-1.0), Catch::Contains("tau = -1"));
}

TEST_CASE("Gumbel-max samples follow the masked softmax and never pick masked actions", "[unit][nn][gumbel][sampling]") {
  const Index n = 4, batch = 1000, rounds = 100;
  remarl::Matrix logits(n, batch);
  const double z[4] = {1.0, 0.0, 3.0, -1.0};
  for (Index j = 0; j < n; ++j) logits.row(j).setConstant(static_cast<float>(z[j]));
  FlagMatrix mask = FlagMatrix::Ones(n, batch);
  mask.row(2).setZero();
  const double total = std::exp(1.0) + std::exp(0.0) + std::exp(-1.0);
  const double expected[4] = {std::exp(1.0) / total, 1.0 / total, 0.0, std::exp(-1.0) / total};
  remarl::nn::GumbelSoftmax gs(1.0f);
  Rng rng(99);
  std::vector<double> count(n, 0.0);
  for (Index r = 0; r < rounds; ++r) {
    gs.sample(logits, mask, rng);
    for (Index b = 0; b < batch; ++b) count[static_cast<std::size_t>(gs.actions()(b))] += 1;
    CHECK(gs.hard().colwise().sum().isOnes());
  }
  const double draws = static_cast<double>(batch * rounds);
  CHECK(count[2] == 0);
  for (Index j : {0, 1, 3}) {
    const double p = expected[j];
    CHECK(std::abs(count[static_cast<std::size_t>(j)] / draws - p) < 5 * std::sqrt(p * (1 - p) / draws));
  }
}
