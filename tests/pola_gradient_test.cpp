// Tests of PolaGradient: the outer gradient through the others' lookahead step against central finite
// differences of the outer objective, written out independently here, in double on a small network.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "gradient_check.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/objectives/pola_gradient.hpp"

namespace pola_gradient_test {

using Net = remarl::nn::BasicMlp<double>;
using Vec = Eigen::VectorXd;
using Mat = Eigen::MatrixXd;
using remarl::Index;

constexpr Index kAgents = 3, kSamples = 7, kObs = 3, kActions = 3;

remarl::PolaBatch<double> make_batch(remarl::Rng& rng) {
  remarl::PolaBatch<double> b;
  for (Index j = 0; j < kAgents; ++j) {
    Mat x(kObs, kSamples);
    for (Index t = 0; t < kSamples; ++t)
      for (Index r = 0; r < kObs; ++r) x(r, t) = rng.uniform(-1.0, 1.0);
    remarl::FlagMatrix m = remarl::FlagMatrix::Ones(kActions, kSamples);
    remarl::VectorI a(kSamples);
    Vec lo(kSamples);
    remarl::Flags live = remarl::Flags::Ones(kSamples);
    for (Index t = 0; t < kSamples; ++t) {
      if ((t + j) % 3 == 0) m(0, t) = 0;  // action 0 masked in some columns
      a(t) = static_cast<int>(1 + rng.below(2));
      lo(t) = std::log(rng.uniform(0.2, 0.6));  // a behaviour policy other than θ^0
    }
    if (j == 2) live(4) = 0;  // agent 2 dead in sample 4
    b.inputs.push_back(x);
    b.actions.push_back(a);
    b.masks.push_back(m);
    b.logp_old.push_back(lo);
    b.active.push_back(live);
  }
  b.advantages.resize(kSamples);
  for (Index t = 0; t < kSamples; ++t) b.advantages(t) = rng.uniform(-1.5, 1.5);
  return b;
}

// log π_θ(a_k|o_k) of the stored actions.
Vec logp(const Net& net, const Vec& theta, const remarl::PolaBatch<double>& b, Index k) {
  Net::Cache c;
  remarl::nn::BasicCategorical<double> cat;
  cat.compute(net.forward(theta, b.inputs[static_cast<std::size_t>(k)], c), b.masks[static_cast<std::size_t>(k)]);
  Vec out(kSamples);
  cat.log_prob(b.actions[static_cast<std::size_t>(k)], out);
  return out;
}

// J(θ) = (1/S) Σ_t A_t Π_j exp(log π_j − log π_b) over live agents (eq. P1).
double surrogate(const Net& net, const std::vector<Vec>& theta, const remarl::PolaBatch<double>& b) {
  Vec log_r = Vec::Zero(kSamples);
  for (Index j = 0; j < kAgents; ++j) {
    const Vec lp = logp(net, theta[static_cast<std::size_t>(j)], b, j);
    for (Index t = 0; t < kSamples; ++t)
      if (b.active[static_cast<std::size_t>(j)](t)) log_r(t) += lp(t) - b.logp_old[static_cast<std::size_t>(j)](t);
  }
  double j = 0.0;
  for (Index t = 0; t < kSamples; ++t) j += b.advantages(t) * std::exp(log_r(t));
  return j / kSamples;
}

// ∇_k J at θ: (1/S) Σ_t A_t R_t ∇ log π_k (the network's own backward, checked in nn_mlp_test).
Vec surrogate_grad(const Net& net, const std::vector<Vec>& theta, const remarl::PolaBatch<double>& b, Index k) {
  Vec log_r = Vec::Zero(kSamples);
  for (Index j = 0; j < kAgents; ++j) {
    const Vec lp = logp(net, theta[static_cast<std::size_t>(j)], b, j);
    for (Index t = 0; t < kSamples; ++t)
      if (b.active[static_cast<std::size_t>(j)](t)) log_r(t) += lp(t) - b.logp_old[static_cast<std::size_t>(j)](t);
  }
  Vec w(kSamples);
  for (Index t = 0; t < kSamples; ++t)
    w(t) = b.active[static_cast<std::size_t>(k)](t) ? b.advantages(t) * std::exp(log_r(t)) / kSamples : 0.0;
  Net::Cache c;
  remarl::nn::BasicCategorical<double> cat;
  const Mat& y = net.forward(theta[static_cast<std::size_t>(k)], b.inputs[static_cast<std::size_t>(k)], c);
  cat.compute(y, b.masks[static_cast<std::size_t>(k)]);
  Mat dy = Mat::Zero(y.rows(), y.cols());
  cat.log_prob_grad(b.actions[static_cast<std::size_t>(k)], w, dy);
  Vec g = Vec::Zero(net.num_parameters());
  net.backward(theta[static_cast<std::size_t>(k)], c, dy, g);
  return g;
}

// KL(π^0 ‖ π) averaged over agent i's live samples (eq. P3).
double kl(const Net& net, const Vec& theta, const Vec& ref, const remarl::PolaBatch<double>& b, Index i) {
  Net::Cache c;
  remarl::nn::BasicCategorical<double> p, q;
  p.compute(net.forward(ref, b.inputs[static_cast<std::size_t>(i)], c), b.masks[static_cast<std::size_t>(i)]);
  q.compute(net.forward(theta, b.inputs[static_cast<std::size_t>(i)], c), b.masks[static_cast<std::size_t>(i)]);
  double sum = 0.0;
  Index live = 0;
  for (Index t = 0; t < kSamples; ++t) {
    if (!b.active[static_cast<std::size_t>(i)](t)) continue;
    ++live;
    for (Index a = 0; a < kActions; ++a)
      if (p.probs()(a, t) > 0) sum += p.probs()(a, t) * (p.log_probs()(a, t) - q.log_probs()(a, t));
  }
  return sum / static_cast<double>(live);
}

// The outer objective O_i(θ_i) = J(θ_i, θ'_−i(θ_i)) − β KL_i, θ'_j = θ^0_j + η ∇_j J(θ_i, θ^0_−i) (eq. P2, P4).
double outer(const Net& net, const Vec& theta_i, const std::vector<Vec>& base, const remarl::PolaBatch<double>& b,
             Index i, double eta, double beta) {
  std::vector<Vec> at0 = base;
  at0[static_cast<std::size_t>(i)] = theta_i;
  std::vector<Vec> look = at0;
  for (Index j = 0; j < kAgents; ++j)
    if (j != i) look[static_cast<std::size_t>(j)] += eta * surrogate_grad(net, at0, b, j);
  return surrogate(net, look, b) - beta * kl(net, theta_i, base[static_cast<std::size_t>(i)], b, i);
}

// ∇_θ KL(π_ref ‖ π_θ) of agent k, averaged over its live samples: the logits' gradient is
// (π_θ − π_ref)/L per live column (the softmax's own identity), through the network's backward.
Vec kl_grad(const Net& net, const Vec& theta, const Vec& ref, const remarl::PolaBatch<double>& b, Index k) {
  Net::Cache c0, c;
  remarl::nn::BasicCategorical<double> p, q;
  p.compute(net.forward(ref, b.inputs[static_cast<std::size_t>(k)], c0), b.masks[static_cast<std::size_t>(k)]);
  const Mat& y = net.forward(theta, b.inputs[static_cast<std::size_t>(k)], c);
  q.compute(y, b.masks[static_cast<std::size_t>(k)]);
  Index live = 0;
  for (Index t = 0; t < kSamples; ++t) live += b.active[static_cast<std::size_t>(k)](t) ? 1 : 0;
  Mat dy = Mat::Zero(y.rows(), y.cols());
  for (Index t = 0; t < kSamples; ++t)
    if (b.active[static_cast<std::size_t>(k)](t))
      for (Index a = 0; a < kActions; ++a) dy(a, t) = (q.probs()(a, t) - p.probs()(a, t)) / static_cast<double>(live);
  Vec g = Vec::Zero(net.num_parameters());
  net.backward(theta, c, dy, g);
  return g;
}

// O_i with n inner steps (eq. P10): every other agent steps simultaneously on
// F = J − β_in Σ_j KL(π^0_j ‖ π_j), θ^(s+1)_j = θ^(s)_j + η ∇_j F(θ_i, θ^(s)_−i).
double outer_n(const Net& net, const Vec& theta_i, const std::vector<Vec>& base, const remarl::PolaBatch<double>& b,
               Index i, double eta, double beta, int n, double beta_in, double* look = nullptr) {
  std::vector<Vec> th = base;
  th[static_cast<std::size_t>(i)] = theta_i;
  for (int step = 0; step < n; ++step) {
    std::vector<Vec> g(static_cast<std::size_t>(kAgents));
    for (Index j = 0; j < kAgents; ++j)
      if (j != i)
        g[static_cast<std::size_t>(j)] =
            surrogate_grad(net, th, b, j) -
            beta_in * kl_grad(net, th[static_cast<std::size_t>(j)], base[static_cast<std::size_t>(j)], b, j);
    for (Index j = 0; j < kAgents; ++j)
      if (j != i) th[static_cast<std::size_t>(j)] += eta * g[static_cast<std::size_t>(j)];
  }
  if (look) {
    double sq = 0.0;
    for (Index j = 0; j < kAgents; ++j)
      if (j != i) sq += (th[static_cast<std::size_t>(j)] - base[static_cast<std::size_t>(j)]).squaredNorm();
    *look = std::sqrt(sq);
  }
  return surrogate(net, th, b) - beta * kl(net, theta_i, base[static_cast<std::size_t>(i)], b, i);
}

// θ^0_j of every agent, uniform in ±1.5.
std::vector<Vec> make_bases(const Net& net, remarl::Rng& rng) {
  std::vector<Vec> base;
  for (Index j = 0; j < kAgents; ++j) {
    Vec th(net.num_parameters());
    net.init_uniform(th, rng, 1.5);
    base.push_back(th);
  }
  return base;
}

}  // namespace pola_gradient_test

using namespace pola_gradient_test;

TEST_CASE("POLA's outer gradient through the lookahead step matches finite differences in double",
          "[unit][objectives]") {
  remarl::Rng rng(17);
  const Net net({kObs, 5, kActions}, remarl::nn::Activation::kTanh);
  const remarl::PolaBatch<double> b = make_batch(rng);
  const std::vector<Vec> base = make_bases(net, rng);
  remarl::PolaGradient<Net> pola(net);
  for (const Index i : {Index{0}, Index{2}}) {
    for (const double eta : {0.0, 0.8}) {
      // θ_i away from its reference, so the KL term and its gradient are not zero.
      Vec theta_i = base[static_cast<std::size_t>(i)];
      for (Index p = 0; p < theta_i.size(); ++p) theta_i(p) += rng.uniform(-0.3, 0.3);
      const remarl::PolaSettings s{.lr_in = eta, .beta_out = 0.7, .jvp_step = 1e-5};
      Vec grad;
      const remarl::PolaGradientStats st = pola.loss_gradient(i, theta_i, base, b, s, grad);
      CHECK(st.objective == Approx(outer(net, theta_i, base, b, i, eta, 0.7)).epsilon(1e-10));
      if (eta > 0) CHECK(st.lookahead_norm > 1e-3);  // the others do move, so the shaping term is tested
      // The loss is −O_i.
      const Vec fd = remarl_test::numerical_gradient(
          [&](const Vec& th) { return -outer(net, th, base, b, i, eta, 0.7); }, theta_i, 1e-6);
      INFO("agent " << i << ", eta " << eta);
      CHECK((grad - fd).norm() <= 1e-6 * std::max(1.0, fd.norm()));
    }
  }
}

TEST_CASE("POLA's outer gradient through several inner steps with beta_in matches finite differences in double",
          "[unit][objectives]") {
  remarl::Rng rng(29);
  const Net net({kObs, 5, kActions}, remarl::nn::Activation::kTanh);
  const remarl::PolaBatch<double> b = make_batch(rng);
  const std::vector<Vec> base = make_bases(net, rng);
  // The test's KL gradient against finite differences of the KL itself.
  {
    Vec th = base[1];
    for (Index p = 0; p < th.size(); ++p) th(p) += rng.uniform(-0.3, 0.3);
    const Vec g = kl_grad(net, th, base[1], b, 1);
    const Vec fd = remarl_test::numerical_gradient([&](const Vec& x) { return kl(net, x, base[1], b, 1); }, th, 1e-6);
    REQUIRE((g - fd).norm() <= 1e-7 * std::max(1.0, fd.norm()));
  }
  remarl::PolaGradient<Net> pola(net);
  const Index i = 1;
  for (const int n : {2, 3}) {
    for (const double beta_in : {0.0, 0.6}) {
      Vec theta_i = base[static_cast<std::size_t>(i)];
      for (Index p = 0; p < theta_i.size(); ++p) theta_i(p) += rng.uniform(-0.3, 0.3);
      const remarl::PolaSettings s{
          .lr_in = 0.8, .beta_out = 0.7, .jvp_step = 1e-5, .inner_steps = n, .beta_in = beta_in};
      Vec grad;
      const remarl::PolaGradientStats st = pola.loss_gradient(i, theta_i, base, b, s, grad);
      double look = 0.0;
      CHECK(st.objective == Approx(outer_n(net, theta_i, base, b, i, 0.8, 0.7, n, beta_in, &look)).epsilon(1e-10));
      CHECK(st.lookahead_norm == Approx(look).epsilon(1e-10));
      const Vec fd = remarl_test::numerical_gradient(
          [&](const Vec& th) { return -outer_n(net, th, base, b, i, 0.8, 0.7, n, beta_in); }, theta_i, 1e-6);
      INFO("inner steps " << n << ", beta_in " << beta_in);
      CHECK((grad - fd).norm() <= 1e-6 * std::max(1.0, fd.norm()));
    }
  }
}

TEST_CASE("PolaSettings counts its passes as docs/algorithms/pola.md does", "[unit][objectives]") {
  // One inner step: 2N − 1 gradient and 4N − 2 forward passes (N = 3: 5 and 10).
  CHECK(remarl::PolaSettings{}.gradient_passes(3) == 5);
  CHECK(remarl::PolaSettings{}.forward_passes(3) == 10);
  // n = 2, N = 3: forward steps 2·2, λ^(2) 2, one HVP 2·2, agent i 1 -> 11 gradient passes;
  // forward-only: agent i 2, ratios at θ^(0), θ^(1), θ^(2) 3·2, JVPs 2·2·2, HVP ratios 2·2,
  // KL references (step 2 and both probes) 3·2 -> 2 + 6 + 8 + 4 + 6 = 26.
  const remarl::PolaSettings two{.inner_steps = 2, .beta_in = 0.5};
  CHECK(two.gradient_passes(3) == 11);
  CHECK(two.forward_passes(3) == 26);
  const remarl::PolaSettings two_no_kl{.inner_steps = 2, .beta_in = 0.0};
  CHECK(two_no_kl.forward_passes(3) == 20);
}

TEST_CASE("PolaSettings validates its fields", "[unit][objectives]") {
  CHECK_THROWS_WITH((remarl::PolaSettings{.lr_in = -1}.validate()), Catch::Contains("lr_in"));
  CHECK_THROWS_WITH((remarl::PolaSettings{.beta_out = NAN}.validate()), Catch::Contains("beta_out"));
  CHECK_THROWS_WITH((remarl::PolaSettings{.jvp_step = 0}.validate()), Catch::Contains("jvp_step"));
  CHECK_THROWS_WITH((remarl::PolaSettings{.inner_steps = 0}.validate()), Catch::Contains("inner_steps"));
  CHECK_THROWS_WITH((remarl::PolaSettings{.beta_in = -1}.validate()), Catch::Contains("beta_in"));
}
