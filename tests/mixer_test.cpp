// Tests of remarl/objectives/mixer.hpp (VdnMixer) and remarl/objectives/qmix_mixer.hpp: values
// worked by hand, gradients in q and θ against central finite differences in double.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <type_traits>

#include "gradient_check.hpp"
#include "random_matrix.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/objectives/mixer.hpp"
#include "remarl/objectives/qmix_mixer.hpp"
#include "remarl/objectives/vdn_state_mixer.hpp"

using remarl::Index;
using remarl::QmixMixer;
using remarl::Rng;
using remarl::VdnMixer;
using MatD = Eigen::MatrixXd;
using VecD = Eigen::VectorXd;

namespace {

/// θ of a QmixMixer(N = 2, S = 1, E = 2, H = 1) whose hypernetworks output constants: every
/// weight 0, so each network's output is its last bias (the last entries of its block of θ).
VecD mixer_constant_qmix(const VecD& w1, const VecD& b1, const VecD& wf, double v) {
  const Index p_w1 = remarl::nn::MlpD({1, 1, 4}).num_parameters(), p_b1 = remarl::nn::MlpD({1, 2}).num_parameters();
  const Index p_wf = remarl::nn::MlpD({1, 1, 2}).num_parameters(), p_v = remarl::nn::MlpD({1, 2, 1}).num_parameters();
  VecD theta = VecD::Zero(p_w1 + p_b1 + p_wf + p_v);
  theta.segment(p_w1 - 4, 4) = w1;
  theta.segment(p_w1 + p_b1 - 2, 2) = b1;
  theta.segment(p_w1 + p_b1 + p_wf - 2, 2) = wf;
  theta(theta.size() - 1) = v;
  return theta;
}

}  // namespace

TEST_CASE("VdnMixer sums the utilities and passes the gradient to each", "[unit][offpolicy]") {
  const VdnMixer<double> vdn;
  VdnMixer<double>::Workspace ws;
  MatD q(3, 2), states = MatD::Zero(1, 2), dq;
  q << 1, 4, -2, 5, 0.5, -6;
  const VecD none;
  CHECK(vdn.forward(none, states, q, ws)(0) == 1 - 2 + 0.5);
  CHECK(vdn.forward(none, states, q, ws)(1) == 4 + 5 - 6);
  VecD g(2), dtheta;
  g << 0.25, -3;
  vdn.backward(none, ws, g, dtheta, dq);
  MatD expected(3, 2);
  expected << 0.25, -3, 0.25, -3, 0.25, -3;
  CHECK(dq == expected);
}

TEST_CASE("QmixMixer with constant hypernetworks, worked by hand", "[unit][offpolicy]") {
  VecD w1(4), b1(2), wf(2);
  w1 << 1, -2, 0.5, 3;  // row-major N × E: agent 0 (1, −2), agent 1 (0.5, 3)
  b1 << 0.1, -4;
  wf << -2, 1;
  const VecD theta = mixer_constant_qmix(w1, b1, wf, 0.7);
  MatD q(2, 1), states(1, 1), dq;
  q << 1, -1;
  states << 0.3;  // any state: the hypernetworks ignore it here
  VecD dtheta = VecD::Zero(theta.size()), one = VecD::Ones(1);
  {
    const QmixMixer<double> mix(2, 1, 2, 1);
    QmixMixer<double>::Workspace ws;
    REQUIRE(mix.num_parameters() == theta.size());
    // pre = (1·1 − 1·0.5 + 0.1, 1·2 − 1·3 − 4) = (0.6, −5); Q = 2·0.6 + 1·(e^−5 − 1) + 0.7 = 0.9 + e^−5.
    CHECK(mix.forward(theta, states, q, ws)(0) == Approx(0.9 + std::exp(-5.0)).epsilon(1e-12));
    mix.backward(theta, ws, one, dtheta, dq);
    // ∂Q/∂q_0 = 2·1·1 + 1·e^−5·2, ∂Q/∂q_1 = 2·1·0.5 + 1·e^−5·3.
    CHECK(dq(0, 0) == Approx(2 + 2 * std::exp(-5.0)).epsilon(1e-12));
    CHECK(dq(1, 0) == Approx(1 + 3 * std::exp(-5.0)).epsilon(1e-12));
  }
  {
    const QmixMixer<double> mix(2, 1, 2, 1, /*monotonic=*/false);
    QmixMixer<double>::Workspace ws;
    // Without |·|: pre = (0.6, −2 − 3 − 4 = −9); Q = −2·0.6 + (e^−9 − 1) + 0.7 = −1.5 + e^−9.
    CHECK(mix.forward(theta, states, q, ws)(0) == Approx(-1.5 + std::exp(-9.0)).epsilon(1e-12));
  }
}

TEST_CASE("QmixMixer gradients in q and θ match central finite differences (double)", "[unit][offpolicy]") {
  for (const bool monotonic : {true, false}) {
    const Index N = 3, S = 4, J = 3;
    const QmixMixer<double> mix(N, S, 5, 6, monotonic);
    remarl::Rng rng(monotonic ? 21 : 22);
    const VecD theta = remarl_test::random_uniform(mix.num_parameters(), 1, rng);
    const MatD states = remarl_test::random_uniform(S, J, rng), q = remarl_test::random_uniform(N, J, rng);
    const VecD w = remarl_test::random_uniform(J, 1, rng);  // L = Σ_c w_c Q_tot(c)
    QmixMixer<double>::Workspace ws;
    auto loss = [&](const VecD& th, const MatD& qq) { return w.dot(mix.forward(th, states, qq, ws)); };
    mix.forward(theta, states, q, ws);
    VecD dtheta = VecD::Zero(theta.size());
    MatD dq;
    mix.backward(theta, ws, w, dtheta, dq);
    const MatD dq_fd = remarl_test::numerical_gradient_matrix([&](const MatD& qq) { return loss(theta, qq); }, q);
    const VecD dtheta_fd = remarl_test::numerical_gradient([&](const VecD& th) { return loss(th, q); }, theta);
    CHECK((dq - dq_fd).cwiseAbs().maxCoeff() < 1e-7);
    CHECK((dtheta - dtheta_fd).cwiseAbs().maxCoeff() < 1e-7);
    if (monotonic) {
      // Monotonic: ∂Q_tot/∂q_j >= 0 in every column.
      mix.backward(theta, ws, VecD::Ones(J), dtheta, dq);
      CHECK(dq.minCoeff() >= 0.0);
    }
  }
}

TEST_CASE("QmixMixer names wrong shapes", "[unit][offpolicy]") {
  using Catch::Matchers::Contains;
  const QmixMixer<double> mix(3, 4, 5, 6);
  QmixMixer<double>::Workspace ws;
  const VecD theta = VecD::Zero(mix.num_parameters());
  REQUIRE_THROWS_WITH(mix.forward(theta, MatD::Zero(4, 2), MatD::Zero(2, 2), ws),
                      Contains("utilities q has shape 2 x 2, expected 3 x 2"));
  REQUIRE_THROWS_WITH(mix.forward(theta.head(5), MatD::Zero(4, 2), MatD::Zero(3, 2), ws),
                      Contains("theta has shape 5 x 1"));
  REQUIRE_THROWS_WITH(QmixMixer<double>(3, 0), Contains("must be >= 1"));
}

TEST_CASE("VdnStateMixer is the utilities' sum plus V(s); its gradients match finite differences", "[unit][offpolicy]") {
  constexpr Index N = 3, S = 4, E = 5, J = 6;
  const remarl::VdnStateMixer<double> mixer(N, S, E);
  Rng rng(17);
  VecD theta(mixer.num_parameters());
  mixer.init(theta, rng);
  MatD states(S, J), q(N, J);
  for (Index i = 0; i < states.size(); ++i) states.data()[i] = rng.uniform(-1, 1);
  for (Index i = 0; i < q.size(); ++i) q.data()[i] = rng.uniform(-2, 2);
  remarl::VdnStateMixer<double>::Workspace ws;
  const VecD q_tot = mixer.forward(theta, states, q, ws);
  // V(s) = Linear(S, E) → ReLU → Linear(E, 1), evaluated here on its own network.
  const remarl::nn::MlpD v({S, E, 1});
  remarl::nn::MlpD::Cache vc;
  const MatD vs = v.forward(theta, states, vc);
  for (Index c = 0; c < J; ++c) CHECK(q_tot(c) == Approx(q.col(c).sum() + vs(0, c)).epsilon(1e-12));
  VecD dq_tot(J);
  for (Index c = 0; c < J; ++c) dq_tot(c) = 0.5 + 0.25 * static_cast<double>(c);
  VecD dtheta = VecD::Zero(theta.size());
  MatD dq;
  mixer.backward(theta, ws, dq_tot, dtheta, dq);
  for (Index c = 0; c < J; ++c) CHECK((dq.col(c).array() == dq_tot(c)).all());
  const VecD fd = remarl_test::numerical_gradient(
      [&](const VecD& th) {
        remarl::VdnStateMixer<double>::Workspace w;
        return mixer.forward(th, states, q, w).dot(dq_tot);
      },
      theta);
  CHECK(remarl_test::relative_error(dtheta, fd) < 1e-7);
}

// Replicas (R utility columns share one state column, the DeterministicJointCritic layout) and
// backward_utilities (dq without the parameter gradient): checked against the loss written with
// the states repeated per column, differentiated by central finite differences.
TEST_CASE("Mixers with replicas: Q_tot, dq and dθ match the repeated-state loss and finite differences (double)",
          "[unit][offpolicy]") {
  constexpr Index N = 2, S = 3, B = 4, R = 2, J = B * R;
  Rng rng(41);
  const MatD states = remarl_test::random_uniform(S, B, rng), q = remarl_test::random_uniform(N, J, rng);
  const VecD w = remarl_test::random_uniform(J, 1, rng);  // L = Σ_c w_c Q_tot(c)
  MatD repeated(S, J);
  for (Index c = 0; c < J; ++c) repeated.col(c) = states.col(c / R);
  auto check = [&](const auto& mix, VecD theta) {
    using M = std::decay_t<decltype(mix)>;
    typename M::Workspace ws, plain;
    // Q_tot with replicas is the mixer of the repeated states, column by column.
    const VecD q_tot = mix.forward(theta, states, q, ws, R);
    const VecD q_ref = mix.forward(theta, repeated, q, plain);
    CHECK((q_tot - q_ref).cwiseAbs().maxCoeff() < 1e-14);
    auto loss = [&](const VecD& th, const MatD& qq) {
      typename M::Workspace fresh;
      return w.dot(mix.forward(th, repeated, qq, fresh));
    };
    VecD dtheta = VecD::Zero(theta.size());
    MatD dq, dq_only;
    mix.backward(theta, ws, w, dtheta, dq);
    mix.backward_utilities(theta, ws, w, dq_only);
    const MatD dq_fd = remarl_test::numerical_gradient_matrix([&](const MatD& qq) { return loss(theta, qq); }, q);
    CHECK((dq - dq_fd).cwiseAbs().maxCoeff() < 1e-7);
    CHECK(dq_only == dq);  // the same arithmetic, without the hypernetworks' backward
    if (theta.size() > 0) {
      const VecD dtheta_fd = remarl_test::numerical_gradient([&](const VecD& th) { return loss(th, q); }, theta);
      CHECK((dtheta - dtheta_fd).cwiseAbs().maxCoeff() < 1e-7);
    }
  };
  SECTION("QmixMixer, monotonic and not") {
    for (const bool monotonic : {true, false}) {
      const QmixMixer<double> mix(N, S, 5, 6, monotonic);
      check(mix, remarl_test::random_uniform(mix.num_parameters(), 1, rng));
    }
  }
  SECTION("VdnStateMixer") {
    const remarl::VdnStateMixer<double> mix(N, S, 5);
    VecD theta(mix.num_parameters());
    mix.init(theta, rng);
    check(mix, theta);
  }
  SECTION("VdnMixer") { check(VdnMixer<double>(), VecD()); }
}

TEST_CASE("Mixers name a bad replica count", "[unit][offpolicy]") {
  using Catch::Matchers::Contains;
  const QmixMixer<double> mix(2, 3, 4, 5);
  QmixMixer<double>::Workspace ws;
  const VecD theta = VecD::Zero(mix.num_parameters());
  REQUIRE_THROWS_WITH(mix.forward(theta, MatD::Zero(3, 2), MatD::Zero(2, 6), ws, 2),
                      Contains("utilities q has shape 2 x 6, expected 2 x 4"));
  REQUIRE_THROWS_WITH(mix.forward(theta, MatD::Zero(3, 2), MatD::Zero(2, 2), ws, 0), Contains("replicas is 0"));
}
