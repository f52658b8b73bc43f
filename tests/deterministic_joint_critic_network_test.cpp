// NetworkQCritic (objectives/network_q_critic.hpp): any Network as a JointActionCritic / OffPolicyCritic,
// against CentralQCritic bit for bit and against central finite differences.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include "remarl/algorithms/joint_q_critic.hpp"
#include "remarl/concepts/joint_action_critic.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/nn/gradient_check.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/nn/sequential.hpp"
#include "remarl/objectives/network_q_critic.hpp"

namespace {
namespace layers = remarl::nn::layers;
using remarl::Index;

template <class M>
M nqc_random(Index r, Index c, remarl::Rng& rng) {
  M m(r, c);
  for (Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<typename M::Scalar>(rng.uniform(-1.0, 1.0));
  return m;
}

using SeqCritic = remarl::NetworkQCritic<remarl::nn::Sequential<layers::Dense, layers::Tanh, layers::Dense>>;
static_assert(remarl::OffPolicyCritic<remarl::NetworkQCritic<remarl::nn::Mlp>>);
static_assert(remarl::OffPolicyCritic<SeqCritic>);
static_assert(remarl::OffPolicyCritic<remarl::CentralQCritic<float>>);
static_assert(remarl::check_joint_action_critic<SeqCritic, true>());
static_assert(remarl::JointActionCritic<remarl::NetworkQCritic<remarl::nn::MlpD>>);
}  // namespace

TEST_CASE("NetworkQCritic over nn::Mlp equals CentralQCritic bit for bit", "[unit][offpolicy]") {
  const Index N = 3, S = 4, A = 2, B = 5;
  const remarl::nn::Mlp net({S + N * A, 16, 1});
  const remarl::NetworkQCritic adapted(net, N, S, A);
  const remarl::CentralQCritic<float> central(net, N, S, A);
  remarl::Rng rng(8);
  remarl::Vector theta(net.num_parameters());
  central.init(theta, rng);
  const remarl::Matrix states = nqc_random<remarl::Matrix>(S, B, rng), obs = nqc_random<remarl::Matrix>(1, B * N, rng);
  const remarl::Matrix joint = nqc_random<remarl::Matrix>(N * A, B * N, rng);
  const remarl::JointActionBatch<float> batch{states, obs, joint, N};
  decltype(adapted)::Workspace wa;
  remarl::CentralQCritic<float>::Workspace wc;
  const remarl::Vector qa = adapted.q(theta, batch, wa), qc = central.q(theta, batch, wc);
  CHECK((qa.array() == qc.array()).all());
  const remarl::Vector dq = nqc_random<remarl::Matrix>(B * N, 1, rng);
  remarl::Vector ga = remarl::Vector::Zero(theta.size()), gc = remarl::Vector::Zero(theta.size());
  remarl::Matrix da, dc, db;
  adapted.backward(theta, wa, dq, ga, da);
  central.backward(theta, wc, dq, gc, dc);
  CHECK((ga.array() == gc.array()).all());
  CHECK((da.array() == dc.array()).all());
  adapted.backward_actions(theta, wa, dq, db);
  CHECK((db.array() == dc.array()).all());
  CHECK(adapted.forward_flops() == central.forward_flops());
  CHECK(adapted.train_flops() == central.train_flops());
}

TEST_CASE("NetworkQCritic over a composed network: dtheta and dq/da match finite differences in double",
          "[unit][offpolicy][gradient]") {
  const Index N = 2, S = 3, A = 2, B = 4;
  const auto net = remarl::nn::sequential<double>(S + N * A, layers::Dense{6}, layers::Tanh{}, layers::Dense{5},
                                                  layers::Relu{}, layers::Dense{1});
  const remarl::NetworkQCritic critic(net, N, S, A);
  remarl::Rng rng(5);
  Eigen::VectorXd theta(critic.num_parameters());
  critic.init(theta, rng);
  theta += 0.1 * nqc_random<Eigen::MatrixXd>(theta.size(), 1, rng);
  const Eigen::MatrixXd states = nqc_random<Eigen::MatrixXd>(S, B, rng), obs = Eigen::MatrixXd::Zero(1, B * N);
  const Eigen::MatrixXd joint = nqc_random<Eigen::MatrixXd>(N * A, B, rng);
  const Eigen::VectorXd dq = nqc_random<Eigen::MatrixXd>(B, 1, rng);
  auto loss = [&](const Eigen::VectorXd& t, const Eigen::MatrixXd& a) {
    decltype(critic)::Workspace w;
    return dq.dot(critic.q(t, remarl::JointActionBatch<double>{states, obs, a, 1}, w));
  };
  decltype(critic)::Workspace ws;
  critic.q(theta, remarl::JointActionBatch<double>{states, obs, joint, 1}, ws);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(theta.size());
  Eigen::MatrixXd dq_da;
  critic.backward(theta, ws, dq, g, dq_da);
  const Eigen::VectorXd fd = remarl::numerical_gradient([&](const Eigen::VectorXd& t) { return loss(t, joint); }, theta);
  const Eigen::MatrixXd fda =
      remarl::numerical_gradient_matrix([&](const Eigen::MatrixXd& a) { return loss(theta, a); }, joint);
  CHECK(remarl::relative_error(g, fd) < 1e-7);
  CHECK(remarl::relative_error(dq_da, fda) < 1e-7);
  CHECK_THROWS_WITH((remarl::NetworkQCritic(net, N, S + 1, A)), Catch::Contains("expected 8 -> 1"));
}
