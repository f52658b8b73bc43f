// Tests of remarl/objectives/deterministic_joint_critic.hpp with the critics of
// remarl/algorithms/joint_q_critic.hpp: hand-worked linear critics, central finite differences
// in double, and level 1 reducing to the MADDPG / FACMAC actor gradients.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>

#include "alloc_counter.hpp"
#include "random_matrix.hpp"
#include "remarl/algorithms/joint_q_critic.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/objectives/deterministic_joint_critic.hpp"
#include "remarl/objectives/mixer.hpp"
#include "remarl/objectives/qmix_mixer.hpp"
#include "remarl/objectives/vdn_state_mixer.hpp"

using remarl::CentralQCritic;
using remarl::DeterministicJointCritic;
using remarl::FactoredQCritic;
using remarl::Index;
using remarl::JointActionBatch;
using remarl::QmixMixer;
using remarl::VdnMixer;
using remarl::nn::Activation;
using remarl::nn::MlpD;
using MatD = Eigen::MatrixXd;
using VecD = Eigen::VectorXd;

namespace {

// Sizes of the nonlinear checks: N = 3 agents, action 2, state 4, observation 3, B = 4.
constexpr Index kN = 3, kA = 2, kS = 4, kO = 3, kB = 4;

CentralQCritic<double> djc_central() {
  return CentralQCritic<double>(MlpD({kS + kN * kA, 8, 8, 1}, Activation::kTanh), kN, kS, kA);
}
FactoredQCritic<VdnMixer<double>> djc_factored() {
  return FactoredQCritic<VdnMixer<double>>(MlpD({kO + kA, 8, 1}, Activation::kTanh), VdnMixer<double>{}, kN, kO, kS,
                                           kA);
}

FactoredQCritic<QmixMixer<double>> djc_factored_qmix() {
  return FactoredQCritic<QmixMixer<double>>(MlpD({kO + kA, 8, 1}, Activation::kTanh), QmixMixer<double>(kN, kS, 5, 6),
                                            kN, kO, kS, kA);
}

/// QmixMixer behind only the Mixer concept's required members: no `replicas` argument and no
/// `backward_utilities`, so FactoredQCritic takes its fallback paths (states repeated per joint
/// sample; the actor step's dq through the full backward into a scratch gradient).
template <class T>
struct BareQmix {
  using Scalar = T;
  using Vector = typename QmixMixer<T>::Vector;
  using Matrix = typename QmixMixer<T>::Matrix;
  using Workspace = typename QmixMixer<T>::Workspace;
  QmixMixer<T> m;
  [[nodiscard]] Index num_parameters() const noexcept { return m.num_parameters(); }
  const Vector& forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& states,
                        const Eigen::Ref<const Matrix>& q, Workspace& ws) const {
    return m.forward(theta, states, q, ws);
  }
  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq_tot,
                Eigen::Ref<Vector> dtheta, Matrix& dq) const {
    m.backward(theta, ws, dq_tot, dtheta, dq);
  }
};
static_assert(remarl::Mixer<BareQmix<double>> && !remarl::MixerTakesReplicas<BareQmix<double>> &&
              !remarl::MixerHasBackwardUtilities<BareQmix<double>>);
// The bundled mixers have both optional members (FactoredQCritic's fast paths).
static_assert(remarl::MixerTakesReplicas<QmixMixer<float>> && remarl::MixerHasBackwardUtilities<QmixMixer<float>>);
static_assert(remarl::MixerTakesReplicas<VdnMixer<float>> && remarl::MixerHasBackwardUtilities<VdnMixer<float>>);
static_assert(remarl::MixerTakesReplicas<remarl::VdnStateMixer<float>> &&
              remarl::MixerHasBackwardUtilities<remarl::VdnStateMixer<float>>);

FactoredQCritic<BareQmix<double>> djc_factored_bare() {
  return FactoredQCritic<BareQmix<double>>(MlpD({kO + kA, 8, 1}, Activation::kTanh),
                                           BareQmix<double>{QmixMixer<double>(kN, kS, 5, 6)}, kN, kO, kS, kA);
}

/// The joint action of transition b with agent `mine`'s action from `own` and the others' from
/// `others`, stacked [a_1; …; a_N] — written here from the definition (eq. 11), not by the class.
VecD djc_joint(const MatD& own, const MatD& others, Index b, Index mine, Index n, Index a) {
  VecD j(n * a);
  for (Index k = 0; k < n; ++k) j.segment(k * a, a) = (k == mine ? own : others).col(b * n + k);
  return j;
}

/// One direct evaluation of a critic at B joint actions (one per transition, replicas = 1) and
/// its input gradient: the "plain" MADDPG/FACMAC computation the recursion must reduce to.
template <class Critic>
std::pair<VecD, MatD> djc_direct(const Critic& critic, const VecD& theta, const MatD& states, const MatD& obs,
                                 const MatD& joint) {
  typename Critic::Workspace ws;
  const JointActionBatch<double> batch{states, obs, joint, 1};
  VecD q = critic.q(theta, batch, ws);
  VecD dtheta = VecD::Zero(critic.num_parameters());
  MatD dq_da;
  critic.backward(theta, ws, VecD::Ones(joint.cols()), dtheta, dq_da);
  return {q, dq_da};
}

}  // namespace

TEST_CASE("DeterministicJointCritic with a linear centralised critic, worked by hand", "[unit][offpolicy]") {
  // Q(s, a_1, a_2) = 2 s + 3 a_1 − 5 a_2 + 0.5: θ = [W (1×3) ; b].
  const CentralQCritic<double> critic(MlpD({3, 1}, Activation::kIdentity, Activation::kIdentity), 2, 1, 1);
  VecD theta(4);
  theta << 2, 3, -5, 0.5;
  MatD states(1, 2), own(1, 4), others(1, 4), obs = MatD::Zero(1, 4);
  states << 1, -1;
  own << 0.1, 0.2, 0.3, 0.4;       // columns b·N + i
  others << 0.7, -0.3, -0.2, 0.6;  // the level-(k−1) actions
  DeterministicJointCritic<CentralQCritic<double>> djc(critic, 2);
  djc.evaluate(theta, states, obs, own, others);
  // b = 0: agent 0 sees (0.1, −0.3): 2 + 0.3 + 1.5 + 0.5 = 4.3; agent 1 sees (0.7, 0.2): 2 + 2.1 − 1 + 0.5 = 3.6.
  // b = 1: agent 0 sees (0.3, 0.6): −2 + 0.9 − 3 + 0.5 = −3.6; agent 1 sees (−0.2, 0.4): −2 − 0.6 − 2 + 0.5 = −4.1.
  CHECK(djc.q()(0) == Approx(4.3).epsilon(1e-12));
  CHECK(djc.q()(1) == Approx(3.6).epsilon(1e-12));
  CHECK(djc.q()(2) == Approx(-3.6).epsilon(1e-12));
  CHECK(djc.q()(3) == Approx(-4.1).epsilon(1e-12));
  // ∂Q/∂a_1 = 3, ∂Q/∂a_2 = −5 wherever they are evaluated.
  CHECK(djc.action_gradient()(0, 0) == Approx(3.0).epsilon(1e-12));
  CHECK(djc.action_gradient()(0, 1) == Approx(-5.0).epsilon(1e-12));
  CHECK(djc.action_gradient()(0, 2) == Approx(3.0).epsilon(1e-12));
  CHECK(djc.action_gradient()(0, 3) == Approx(-5.0).epsilon(1e-12));
  // The joint actions it formed: agent i's column holds own_i at i and others elsewhere.
  MatD joint(2, 4);
  joint << 0.1, 0.7, 0.3, -0.2,  //
      -0.3, 0.2, 0.6, 0.4;
  CHECK(djc.joint_actions() == joint);
}

TEST_CASE("DeterministicJointCritic with linear utilities and a VDN mixer, worked by hand", "[unit][offpolicy]") {
  // Q_j = o_j + 2 a_j + 0.1 (θ_U = [1, 2, 0.1]); Q_tot = Q_1 + Q_2 (VDN, no parameters).
  const FactoredQCritic<VdnMixer<double>> critic(MlpD({2, 1}, Activation::kIdentity, Activation::kIdentity),
                                                 VdnMixer<double>{}, 2, 1, 1, 1);
  VecD theta(3);
  theta << 1, 2, 0.1;
  MatD states = MatD::Zero(1, 1), obs(1, 2), own(1, 2), others(1, 2);
  obs << 0.5, -1;
  own << 0.2, 0.4;
  others << 1, -1;
  DeterministicJointCritic<FactoredQCritic<VdnMixer<double>>> djc(critic);
  djc.evaluate(theta, states, obs, own, others);
  // Agent 0: (0.5 + 0.4 + 0.1) + (−1 − 2 + 0.1) = −1.9; agent 1: (0.5 + 2 + 0.1) + (−1 + 0.8 + 0.1) = 2.5.
  CHECK(djc.q()(0) == Approx(-1.9).epsilon(1e-12));
  CHECK(djc.q()(1) == Approx(2.5).epsilon(1e-12));
  CHECK(djc.action_gradient()(0, 0) == Approx(2.0).epsilon(1e-12));
  CHECK(djc.action_gradient()(0, 1) == Approx(2.0).epsilon(1e-12));
}

TEMPLATE_TEST_CASE("DeterministicJointCritic dQ/da_i matches central finite differences (double)",
                   "[unit][offpolicy]", CentralQCritic<double>, FactoredQCritic<VdnMixer<double>>,
                   FactoredQCritic<QmixMixer<double>>, FactoredQCritic<BareQmix<double>>) {
  const TestType critic = [] {
    if constexpr (std::is_same_v<TestType, CentralQCritic<double>>) return djc_central();
    else if constexpr (std::is_same_v<TestType, FactoredQCritic<VdnMixer<double>>>) return djc_factored();
    else if constexpr (std::is_same_v<TestType, FactoredQCritic<BareQmix<double>>>) return djc_factored_bare();
    else return djc_factored_qmix();
  }();
  remarl::Rng rng(77);
  const VecD theta = remarl_test::random_uniform(critic.num_parameters(), 1, rng);
  const MatD states = remarl_test::random_uniform(kS, kB, rng), obs = remarl_test::random_uniform(kO, kB * kN, rng);
  const MatD own = remarl_test::random_uniform(kA, kB * kN, rng), others = remarl_test::random_uniform(kA, kB * kN, rng);
  DeterministicJointCritic<TestType> djc(critic, kB);
  djc.evaluate(theta, states, obs, own, others);
  const VecD q = djc.q();
  const MatD grad = djc.action_gradient();
  const double h = 1e-5;
  for (Index c = 0; c < kB * kN; ++c) {
    for (Index r = 0; r < kA; ++r) {
      MatD plus = own, minus = own;
      plus(r, c) += h;
      minus(r, c) -= h;
      djc.evaluate(theta, states, obs, plus, others);
      const VecD qp = djc.q();
      djc.evaluate(theta, states, obs, minus, others);
      const VecD qm = djc.q();
      CHECK(grad(r, c) == Approx((qp(c) - qm(c)) / (2 * h)).margin(1e-8));
      // own_i enters only agent i's joint action of its own transition.
      for (Index c2 = 0; c2 < kB * kN; ++c2)
        if (c2 != c) CHECK(qp(c2) == q(c2));
    }
  }
  // The others' actions of agent j never enter agent j's own joint action.
  for (Index c = 0; c < kB * kN; ++c) {
    MatD moved = others;
    moved.col(c).array() += 0.3;
    djc.evaluate(theta, states, obs, own, moved);
    CHECK(djc.q()(c) == q(c));
  }
}

TEST_CASE("DeterministicJointCritic level 1 with buffer actions is MADDPG's actor gradient", "[unit][offpolicy]") {
  const CentralQCritic<double> critic = djc_central();
  remarl::Rng rng(3);
  const VecD theta = remarl_test::random_uniform(critic.num_parameters(), 1, rng);
  const MatD states = remarl_test::random_uniform(kS, kB, rng), obs = remarl_test::random_uniform(kO, kB * kN, rng);
  const MatD mu = remarl_test::random_uniform(kA, kB * kN, rng), buffer = remarl_test::random_uniform(kA, kB * kN, rng);
  DeterministicJointCritic<CentralQCritic<double>> djc(critic, kB);
  djc.evaluate(theta, states, obs, mu, buffer);
  for (Index i = 0; i < kN; ++i) {
    // MADDPG: Q(s, buffer actions with a_i replaced by μ_i(o_i)), one direct evaluation per agent.
    MatD joint(kN * kA, kB);
    for (Index b = 0; b < kB; ++b) joint.col(b) = djc_joint(mu, buffer, b, i, kN, kA);
    const auto [q, dq_da] = djc_direct(critic, theta, states, obs, joint);
    for (Index b = 0; b < kB; ++b) {
      CHECK(djc.q()(b * kN + i) == Approx(q(b)).epsilon(1e-12));
      for (Index r = 0; r < kA; ++r)
        CHECK(djc.action_gradient()(r, b * kN + i) == Approx(dq_da(i * kA + r, b)).epsilon(1e-12));
    }
  }
}

TEST_CASE("DeterministicJointCritic level 1 with the current actors' actions is FACMAC's gradient",
          "[unit][offpolicy]") {
  const FactoredQCritic<VdnMixer<double>> critic = djc_factored();
  remarl::Rng rng(4);
  const VecD theta = remarl_test::random_uniform(critic.num_parameters(), 1, rng);
  const MatD states = remarl_test::random_uniform(kS, kB, rng), obs = remarl_test::random_uniform(kO, kB * kN, rng);
  const MatD mu = remarl_test::random_uniform(kA, kB * kN, rng);
  DeterministicJointCritic<FactoredQCritic<VdnMixer<double>>> djc(critic, kB);
  djc.evaluate(theta, states, obs, mu, mu);
  // FACMAC: one evaluation of Q_tot at u = μ(o) for all agents, back-propagated into every a_i.
  MatD joint(kN * kA, kB);
  for (Index b = 0; b < kB; ++b) joint.col(b) = Eigen::Map<const VecD>(mu.col(b * kN).data(), kN * kA);
  const auto [q, dq_da] = djc_direct(critic, theta, states, obs, joint);
  for (Index b = 0; b < kB; ++b)
    for (Index i = 0; i < kN; ++i) {
      CHECK(djc.q()(b * kN + i) == Approx(q(b)).epsilon(1e-12));
      for (Index r = 0; r < kA; ++r)
        CHECK(djc.action_gradient()(r, b * kN + i) == Approx(dq_da(i * kA + r, b)).epsilon(1e-12));
    }
}

TEST_CASE("DeterministicJointCritic and the critics name wrong shapes", "[unit][offpolicy]") {
  using Catch::Matchers::Contains;
  const CentralQCritic<double> critic = djc_central();
  remarl::Rng rng(5);
  const VecD theta = remarl_test::random_uniform(critic.num_parameters(), 1, rng);
  const MatD states = remarl_test::random_uniform(kS, kB, rng), obs = remarl_test::random_uniform(kO, kB * kN, rng);
  const MatD own = remarl_test::random_uniform(kA, kB * kN, rng);
  DeterministicJointCritic<CentralQCritic<double>> djc(critic);
  REQUIRE_THROWS_WITH(djc.evaluate(theta, states, obs, own, own.leftCols(kB * kN - 1)),
                      Contains("others' actions has shape 2 x 11, expected 2 x 12"));
  REQUIRE_THROWS_WITH(djc.evaluate(theta.head(3), states, obs, own, own), Contains("theta has 3 entries vs expected"));
  REQUIRE_THROWS_WITH(CentralQCritic<double>(MlpD({5, 1}), kN, kS, kA),
                      Contains("network maps 5 -> 1 vs expected 10 -> 1"));
  REQUIRE_THROWS_WITH(FactoredQCritic<VdnMixer<double>>(MlpD({4, 2}), VdnMixer<double>{}, kN, kO, kS, kA),
                      Contains("utility network maps 4 -> 2 vs expected 5 -> 1"));
}

TEST_CASE("DeterministicJointCritic runs in float with the training MLP", "[unit][offpolicy]") {
  // The float instantiation agrees with the double one to float precision.
  const CentralQCritic<double> cd = djc_central();
  const CentralQCritic<float> cf(remarl::nn::Mlp({kS + kN * kA, 8, 8, 1}, Activation::kTanh), kN, kS, kA);
  remarl::Rng rng(6);
  const VecD theta = remarl_test::random_uniform(cd.num_parameters(), 1, rng);
  const MatD states = remarl_test::random_uniform(kS, kB, rng), obs = remarl_test::random_uniform(kO, kB * kN, rng);
  const MatD own = remarl_test::random_uniform(kA, kB * kN, rng), others = remarl_test::random_uniform(kA, kB * kN, rng);
  DeterministicJointCritic<CentralQCritic<double>> dd(cd);
  DeterministicJointCritic<CentralQCritic<float>> df(cf);
  dd.evaluate(theta, states, obs, own, others);
  df.evaluate(theta.cast<float>(), states.cast<float>(), obs.cast<float>(), own.cast<float>(), others.cast<float>());
  CHECK((df.q().cast<double>() - dd.q()).cwiseAbs().maxCoeff() < 1e-5);
  CHECK((df.action_gradient().cast<double>() - dd.action_gradient()).cwiseAbs().maxCoeff() < 1e-5);
}

TEST_CASE("DeterministicJointCritic evaluate allocates nothing after the first batch", "[unit][offpolicy][no-malloc]") {
  using remarl::Matrix;
  using remarl::Vector;
  remarl::Rng rng(8);
  const Matrix states = remarl_test::random_uniform(kS, kB, rng).cast<float>(), obs = remarl_test::random_uniform(kO, kB * kN, rng).cast<float>();
  const Matrix own = remarl_test::random_uniform(kA, kB * kN, rng).cast<float>(), others = remarl_test::random_uniform(kA, kB * kN, rng).cast<float>();
  auto run = [&](auto critic) {
    const Vector theta = VecD(remarl_test::random_uniform(critic.num_parameters(), 1, rng)).cast<float>();
    DeterministicJointCritic<decltype(critic)> djc(critic, kB);
    djc.evaluate(theta, states, obs, own, others);  // warm-up: the critic's workspaces size themselves
    remarl_test::AllocationScope scope;
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(false);
#endif
    djc.evaluate(theta, states, obs, own, others);
#ifdef EIGEN_RUNTIME_NO_MALLOC
    Eigen::internal::set_is_malloc_allowed(true);
#endif
    CHECK(scope.count() == 0);
  };
  run(CentralQCritic<float>(remarl::nn::Mlp({kS + kN * kA, 8, 1}), kN, kS, kA));
  run(FactoredQCritic<VdnMixer<float>>(remarl::nn::Mlp({kO + kA, 8, 1}), VdnMixer<float>{}, kN, kO, kS, kA));
  run(FactoredQCritic<QmixMixer<float>>(remarl::nn::Mlp({kO + kA, 8, 1}), QmixMixer<float>(kN, kS, 5, 6), kN, kO, kS,
                                        kA));
}

TEST_CASE("FactoredQCritic's fallback paths (a mixer without replicas or backward_utilities) give QMIX's values",
          "[unit][offpolicy]") {
  // The replicas path is checked against the repeated-state loss in mixer_test.cpp; the fallback
  // repeats the states itself and takes dq from the full backward. Same θ, same numbers.
  const auto fast = djc_factored_qmix();
  const auto bare = djc_factored_bare();
  REQUIRE(bare.num_parameters() == fast.num_parameters());
  remarl::Rng rng(5);
  const VecD theta = remarl_test::random_uniform(fast.num_parameters(), 1, rng);
  const MatD states = remarl_test::random_uniform(kS, kB, rng), obs = remarl_test::random_uniform(kO, kB * kN, rng);
  const MatD own = remarl_test::random_uniform(kA, kB * kN, rng), others = remarl_test::random_uniform(kA, kB * kN, rng);
  DeterministicJointCritic<FactoredQCritic<QmixMixer<double>>> djc_fast(fast, kB);
  DeterministicJointCritic<FactoredQCritic<BareQmix<double>>> djc_bare(bare, kB);
  djc_fast.evaluate(theta, states, obs, own, others);
  djc_bare.evaluate(theta, states, obs, own, others);
  for (Index c = 0; c < kB * kN; ++c) CHECK(djc_bare.q()(c) == Approx(djc_fast.q()(c)).epsilon(1e-12));
  CHECK((djc_bare.action_gradient() - djc_fast.action_gradient()).cwiseAbs().maxCoeff() < 1e-12);
  // The TD step's q and backward, one joint sample per transition (the others' actions).
  MatD joint(kN * kA, kB);
  for (Index b = 0; b < kB; ++b) joint.col(b) = Eigen::Map<const VecD>(others.col(b * kN).data(), kN * kA);
  const auto [q_fast, g_fast] = djc_direct(fast, theta, states, obs, joint);
  const auto [q_bare, g_bare] = djc_direct(bare, theta, states, obs, joint);
  CHECK((q_bare - q_fast).cwiseAbs().maxCoeff() < 1e-12);
  CHECK((g_bare - g_fast).cwiseAbs().maxCoeff() < 1e-12);
}
