// Networks written here, plugged into the off-policy learners (FACMAC, ReFACMAC, MADDPG, a
// user-written joint critic through DeterministicJointCritic) and into QMIX (issue 33 item 3):
// gradients against central finite differences of losses written here from the definitions,
// K = 1 bit-identity, level 2 against far-away others. The "your own network" snippets of
// docs/algorithms/refacmac.md and value_based.md are extracted by tests/CMakeLists.txt and
// compiled here (Dense<T>, ElmanQ<T>, make_refacmac, make_qmix).
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>

#include "gradient_check.hpp"
#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/algorithms/value_based.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/core/rng.hpp"

namespace unt_docs {
#include "refacmac_networks.inc"
#include "value_based_networks.inc"
}  // namespace unt_docs

using remarl::Index;
using remarl::Matrix;
using remarl::OffPolicyConfig;
using remarl::OffPolicyStyle;
using remarl::ReplayBatch;
using remarl::Rng;
using remarl::Vector;
using unt_docs::Dense;
using UntMatD = Eigen::MatrixXd;
using UntVecD = Eigen::VectorXd;

namespace {

constexpr Index kUntN = 2, kUntO = 3, kUntS = 4, kUntA = 2, kUntB = 6, kUntH = 5;

/// y = w2ᵀ tanh(W1 x + b1) + b2: two Dense layers of the docs' snippet composed (θ = [θ_1; θ_2]).
template <class T>
struct TwoLayer {
  using Vec = typename Dense<T>::Vec;
  using Mat = typename Dense<T>::Mat;
  struct Cache {
    typename Dense<T>::Cache a, b;
    Mat dh;
  };
  Dense<T> first, second;
  TwoLayer(Index in, Index hidden, Index out) : first{in, hidden, true}, second{hidden, out, false} {}
  [[nodiscard]] Index num_parameters() const { return first.num_parameters() + second.num_parameters(); }
  [[nodiscard]] Index input_size() const { return first.in; }
  [[nodiscard]] Index output_size() const { return second.out; }
  void init(Eigen::Ref<Vec> t, Rng& rng, T gain) const {
    first.init(t.head(first.num_parameters()), rng, T(1));
    second.init(t.tail(second.num_parameters()), rng, gain);
  }
  const Mat& forward(Eigen::Ref<const Vec> t, const Eigen::Ref<const Mat>& x, Cache& c) const {
    return second.forward(t.tail(second.num_parameters()), first.forward(t.head(first.num_parameters()), x, c.a), c.b);
  }
  void backward(Eigen::Ref<const Vec> t, Cache& c, const Eigen::Ref<const Mat>& dy, Eigen::Ref<Vec> dt, Mat* dx) const {
    second.backward(t.tail(second.num_parameters()), c.b, dy, dt.tail(second.num_parameters()), &c.dh);
    first.backward(t.head(first.num_parameters()), c.a, c.dh, dt.head(first.num_parameters()), dx);
  }
};
static_assert(remarl::Network<Dense<float>> && remarl::Network<TwoLayer<float>>);
static_assert(remarl::StepSequenceNetwork<unt_docs::ElmanQ<float>>);

/// A user-written joint critic (no network of remarl's): Q(s, a) = w_sᵀ s + aᵀ M a + c over the
/// joint action a = [a_1; …; a_N], θ = [w_s; M (column-major); c]. Agent i's ∂Q/∂a_i = ((M + Mᵀ) a)_i
/// depends on the others' actions, so the levels must move it.
template <class T>
struct QuadraticQ {
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  struct Workspace {
    Matrix s, a;
    Vector q;
  };
  Index n, sd, ad;
  [[nodiscard]] Index num_agents() const { return n; }
  [[nodiscard]] Index action_dim() const { return ad; }
  [[nodiscard]] Index num_parameters() const { return sd + n * ad * n * ad + 1; }
  void init(Eigen::Ref<Vector> th, Rng& rng) const {
    for (Index k = 0; k < th.size(); ++k) th(k) = static_cast<T>(rng.uniform(-1, 1));
  }
  [[nodiscard]] Eigen::Map<const Matrix> m(const Eigen::Ref<const Vector>& th) const {
    return {th.data() + sd, n * ad, n * ad};
  }
  const Vector& q(const Eigen::Ref<const Vector>& th, const remarl::JointActionBatch<T>& b, Workspace& w) const {
    const Index J = b.num_joint();
    w.s.resize(sd, J);
    for (Index c = 0; c < J; ++c) w.s.col(c) = b.states.col(c / b.replicas);
    w.a = b.joint_actions;
    w.q = (w.s.transpose() * th.head(sd)).array() + th(th.size() - 1);
    for (Index c = 0; c < J; ++c) w.q(c) += w.a.col(c).dot(m(th) * w.a.col(c));
    return w.q;
  }
  void backward(const Eigen::Ref<const Vector>& th, Workspace& w, const Eigen::Ref<const Vector>& dq,
                Eigen::Ref<Vector> dth, Matrix& dq_da) const {
    dth.head(sd) += w.s * dq;
    Eigen::Map<Matrix>(dth.data() + sd, n * ad, n * ad) += w.a * dq.asDiagonal() * w.a.transpose();
    dth(dth.size() - 1) += dq.sum();
    dq_da = (m(th) + m(th).transpose()) * w.a * dq.asDiagonal();
  }
};

OffPolicyConfig unt_config(OffPolicyStyle style) {
  OffPolicyConfig c;
  c.num_agents = kUntN;
  c.obs_dim = kUntO;
  c.state_dim = kUntS;
  c.action_dim = kUntA;
  c.style = style;
  c.batch_size = kUntB;
  c.max_grad_norm = 1e9;  // the gradients compared are the unclipped ones
  c.action_reg = 0.05;
  c.gamma = 0.9;
  c.tau = 0.25;
  c.seed = 3;
  return c;
}

ReplayBatch unt_batch(std::uint64_t seed) {
  const remarl::ReplaySpec spec{.capacity = 100, .num_envs = 1, .num_agents = kUntN, .obs_dim = kUntO,
                                .state_dim = kUntS, .n_actions = 0, .action_dim = kUntA};
  ReplayBatch b(spec, kUntB);
  Rng rng(seed);
  for (Matrix* m : {&b.observations, &b.next_observations, &b.states, &b.next_states, &b.continuous_actions})
    for (Index i = 0; i < m->size(); ++i) m->data()[i] = static_cast<float>(rng.uniform(-1, 1));
  for (Index t = 0; t < kUntB; ++t) {
    b.rewards(t) = static_cast<float>(rng.uniform(-2, 2));
    b.terminated(t) = t % 2 == 0 ? 1 : 0;
  }
  return b;
}

UntMatD unt_d(const Matrix& m) { return m.cast<double>(); }

/// The DDPG-family losses in double for a shared actor `actor` and a joint critic `critic`
/// (a JointActionCritic over double), written from the definitions (paper eq. 11-12).
template <class ActorD, class CriticD>
struct UntReference {
  const OffPolicyConfig& cfg;
  ActorD actor;
  CriticD critic;
  [[nodiscard]] UntMatD act(const UntVecD& theta, const UntMatD& obs) const {
    typename ActorD::Cache cache;
    return actor.forward(theta, obs, cache);
  }
  [[nodiscard]] UntVecD q(const UntVecD& th, const UntMatD& states, const UntMatD& obs, const UntMatD& joint,
                          Index replicas) const {
    typename CriticD::Workspace ws;
    return critic.q(th, remarl::JointActionBatch<double>{states, obs, joint, replicas}, ws);
  }
  /// y = r + γ(1 − term) Q'(s', μ'(o')), L = mean_b (Q(s, a) − y)².
  [[nodiscard]] double critic_loss(const ReplayBatch& b, const UntVecD& th, const UntVecD& ta, const UntVecD& tc) const {
    const Index N = cfg.num_agents, A = cfg.action_dim, B = cfg.batch_size;
    const UntMatD next = act(ta, unt_d(b.next_observations));
    const UntVecD qn = q(tc, unt_d(b.next_states), unt_d(b.next_observations), Eigen::Map<const UntMatD>(next.data(), N * A, B), 1);
    const UntMatD now = unt_d(b.continuous_actions);
    const UntVecD qq = q(th, unt_d(b.states), unt_d(b.observations), Eigen::Map<const UntMatD>(now.data(), N * A, B), 1);
    double loss = 0;
    for (Index t = 0; t < B; ++t) {
      const double y = b.rewards(t) + cfg.gamma * (1.0 - b.terminated(t)) * qn(t);
      loss += (qq(t) - y) * (qq(t) - y);
    }
    return loss / static_cast<double>(B);
  }
  /// FACMAC level 1 (`prev` null): −mean_b Q(s, μ(o)); otherwise −w Σ_{b,i} Q(s, a_i = μ_i, a_-i)
  /// with a_-i the buffer's (MADDPG level 1) or μ_prev(o_-i), w = 1/B (FACMAC) or 1/(N·B); plus
  /// action_reg · mean(μ²).
  [[nodiscard]] double actor_loss(const ReplayBatch& b, const UntVecD& theta, const UntVecD& tq,
                                  const UntVecD* prev) const {
    const Index N = cfg.num_agents, A = cfg.action_dim, B = cfg.batch_size;
    const UntMatD obs = unt_d(b.observations), states = unt_d(b.states), mu = act(theta, obs);
    const double reg = cfg.action_reg * mu.squaredNorm() / static_cast<double>(mu.size());
    const bool facmac = cfg.style == OffPolicyStyle::kFacmac;
    if (facmac && prev == nullptr) return -q(tq, states, obs, Eigen::Map<const UntMatD>(mu.data(), N * A, B), 1).mean() + reg;
    const UntMatD others = prev == nullptr ? unt_d(b.continuous_actions) : act(*prev, obs);
    UntMatD joint(N * A, B * N);
    for (Index t = 0; t < B; ++t)
      for (Index i = 0; i < N; ++i)
        for (Index j = 0; j < N; ++j) joint.col(t * N + i).segment(j * A, A) = (j == i ? mu : others).col(t * N + j);
    const double w = facmac ? 1.0 / static_cast<double>(B) : 1.0 / static_cast<double>(B * N);
    return -w * q(tq, states, obs, joint, N).sum() + reg;
  }
};

/// Far-away other policies: θ plus N(0, 1) per parameter.
Vector unt_far(const Vector& theta) {
  Rng rng(77);
  Vector far = theta;
  for (Index k = 0; k < far.size(); ++k) far(k) += static_cast<float>(rng.normal());
  return far;
}

/// Critic TD gradient, level 1 and level 2 (against far-away others) against finite differences
/// of `ref`; level 2's gradient must differ from level 1's. Returns nothing; CHECKs inside.
template <class Learner, class Ref>
void unt_check(Learner& learner, const Ref& ref) {
  const ReplayBatch b = unt_batch(11);
  learner.set_batch(b);
  const UntVecD ta = learner.target_actor_parameters().template cast<double>();
  const UntVecD tc = learner.target_critic_parameters().template cast<double>();
  const UntVecD critic0 = learner.critic_parameters().template cast<double>();
  const auto cs = learner.begin_update();
  const UntVecD fd_critic = remarl_test::numerical_gradient([&](const UntVecD& th) { return ref.critic_loss(b, th, ta, tc); },
                                                            critic0, 1e-6);
  CHECK(remarl_test::relative_error(learner.critic_gradient(), fd_critic) < 2e-3);
  CHECK(cs.critic_loss == Approx(ref.critic_loss(b, critic0, ta, tc)).epsilon(1e-4));
  const UntVecD tq = learner.critic_parameters().template cast<double>();
  const auto s0 = learner.state();
  const UntVecD theta0 = learner.actor_parameters().template cast<double>();
  learner.update(learner.policies(), 1);
  const Vector g1 = learner.actor_gradient();
  const UntVecD fd1 = remarl_test::numerical_gradient([&](const UntVecD& th) { return ref.actor_loss(b, th, tq, nullptr); },
                                                      theta0, 1e-6);
  CHECK(remarl_test::relative_error(g1, fd1) < 2e-3);
  learner.restore(s0);
  const Vector far = unt_far(s0.actor);
  const UntVecD prev = far.cast<double>();
  learner.update(far, 2);
  const UntVecD fd2 = remarl_test::numerical_gradient([&](const UntVecD& th) { return ref.actor_loss(b, th, tq, &prev); },
                                                      theta0, 1e-6);
  CHECK(remarl_test::relative_error(learner.actor_gradient(), fd2) < 2e-3);
  // The level moved the gradient, by far more than the finite differences' tolerance.
  CHECK(remarl_test::relative_error(fd2, fd1) > 1e-2);
  CHECK(remarl_test::relative_error(learner.actor_gradient(), g1) > 1e-2);
}

template <class T>
remarl::FactoredQCritic<remarl::QmixMixer<T>, Dense<T>> unt_facmac_critic(const OffPolicyConfig& c) {
  return {Dense<T>{c.obs_dim + c.action_dim, 1, false}, remarl::QmixMixer<T>(c.num_agents, c.state_dim, 3, 4),
          c.num_agents, c.obs_dim, c.state_dim, c.action_dim};
}

}  // namespace

TEST_CASE("User networks in ReFACMAC: critic and levels 1-2 actor gradients match finite differences, level 2 moves",
          "[unit][offpolicy]") {
  const OffPolicyConfig cfg = remarl::facmac_config(unt_config(OffPolicyStyle::kFacmac));
  remarl::FacmacLearner<remarl::QmixMixer<>, Dense<float>, Dense<float>> learner(
      cfg, Dense<float>{kUntO, kUntA, true}, unt_facmac_critic<float>(cfg));
  const UntReference<Dense<double>, remarl::FactoredQCritic<remarl::QmixMixer<double>, Dense<double>>> ref{
      cfg, Dense<double>{kUntO, kUntA, true}, unt_facmac_critic<double>(cfg)};
  // The others reach agent i's gradient only through the mixer's ELU (docs/algorithms/refacmac.md#levels):
  // at the default init its pre-activations are mostly positive, where Q_tot is linear in the
  // utilities and level 2 differs from level 1 by about 1e-3. Doubling the critic's parameters
  // (both copies) moves them into ELU's curved part, where the level has something to change.
  learner.critic_parameters() *= 2.0f;
  learner.target_critic_parameters() = learner.critic_parameters();
  unt_check(learner, ref);
  CHECK(std::isnan(learner.iteration_flops(1)));  // Dense has no multiply_adds()
}

TEST_CASE("User networks in MADDPG's critic and actor: gradients match finite differences, level 2 moves",
          "[unit][offpolicy]") {
  const OffPolicyConfig cfg = remarl::maddpg_config(unt_config(OffPolicyStyle::kMaddpg));
  const Index in = kUntS + kUntN * kUntA;
  remarl::BasicMaddpgLearner<Dense<float>, TwoLayer<float>> learner(
      cfg, Dense<float>{kUntO, kUntA, true},
      remarl::CentralQCritic<float, TwoLayer<float>>(TwoLayer<float>(in, kUntH, 1), kUntN, kUntS, kUntA));
  const UntReference<Dense<double>, remarl::CentralQCritic<double, TwoLayer<double>>> ref{
      cfg, Dense<double>{kUntO, kUntA, true},
      remarl::CentralQCritic<double, TwoLayer<double>>(TwoLayer<double>(in, kUntH, 1), kUntN, kUntS, kUntA)};
  unt_check(learner, ref);
}

TEST_CASE("A user-written joint critic through DeterministicJointCritic: level 2 against far-away others",
          "[unit][offpolicy]") {
  // FACMAC's style: level 1 is the centralised pass, level 2 DeterministicJointCritic's
  // per-agent form against the far-away actors; QuadraticQ couples the agents' actions.
  const OffPolicyConfig cfg = remarl::facmac_config(unt_config(OffPolicyStyle::kFacmac));
  remarl::OffPolicyLearner<QuadraticQ<float>, Dense<float>> learner(cfg, Dense<float>{kUntO, kUntA, true},
                                                                     QuadraticQ<float>{kUntN, kUntS, kUntA});
  const UntReference<Dense<double>, QuadraticQ<double>> ref{cfg, Dense<double>{kUntO, kUntA, true},
                                                            QuadraticQ<double>{kUntN, kUntS, kUntA}};
  unt_check(learner, ref);
}

TEST_CASE("User networks: ReFACMAC<1> and FACMAC run the hand-sequenced iteration bit for bit", "[unit][offpolicy]") {
  OffPolicyConfig cfg = unt_config(OffPolicyStyle::kFacmac);
  cfg.max_grad_norm = 0.5;
  const Dense<float> actor{kUntO, kUntA, true};
  remarl::BasicFacmac<remarl::QmixMixer<>, Dense<float>, Dense<float>> plain(cfg, actor, unt_facmac_critic<float>(cfg));
  remarl::ReFacmac<1, remarl::QmixMixer<>, Dense<float>, Dense<float>> re1(cfg, actor, unt_facmac_critic<float>(cfg));
  remarl::FacmacLearner<remarl::QmixMixer<>, Dense<float>, Dense<float>> bare(remarl::facmac_config(cfg), actor,
                                                                              unt_facmac_critic<float>(cfg));
  for (std::uint64_t it = 0; it < 3; ++it) {
    const ReplayBatch b = unt_batch(100 + it);
    for (auto* l : {&plain.learner(), &re1.learner(), &bare}) l->set_batch(b);
    plain.update();
    re1.update();
    bare.begin_update();
    bare.update(bare.policies(), 1);
    bare.end_update();
  }
  REQUIRE(bare.actor_parameters() != bare.target_actor_parameters());
  for (const auto* l : {&plain.learner(), &re1.learner()}) {
    CHECK(l->actor_parameters() == bare.actor_parameters());
    CHECK(l->critic_parameters() == bare.critic_parameters());
    CHECK(l->target_actor_parameters() == bare.target_actor_parameters());
    CHECK(l->target_critic_parameters() == bare.target_critic_parameters());
  }
}

TEST_CASE("docs/algorithms/refacmac.md's own-network ReFACMAC trains two levels", "[unit][offpolicy]") {
  const OffPolicyConfig cfg = unt_config(OffPolicyStyle::kFacmac);
  const auto algo = unt_docs::make_refacmac(cfg);
  const ReplayBatch b = unt_batch(5);
  algo->learner().set_batch(b);
  const Vector before = algo->learner().actor_parameters();
  const auto& report = algo->update();
  CHECK(report.levels == 2);
  CHECK(algo->learner().actor_parameters().allFinite());
  CHECK(algo->learner().actor_parameters() != before);
}

namespace {

constexpr Index kUntVbD = 3, kUntVbS = 2, kUntVbA = 3, kUntVbT = 2, kUntVbB = 2;

remarl::ValueBasedConfig unt_vb_config() {
  return remarl::ValueBasedConfig{.mixing = remarl::ValueMixing::kQmix, .num_agents = kUntN, .obs_dim = kUntVbD,
                                  .state_dim = kUntVbS, .n_actions = kUntVbA, .max_episode_steps = kUntVbT,
                                  .hidden = 7, .mixer_embed = 3, .mixer_hidden = 4, .mixer_init_scale = 0.7,
                                  .gamma = 0.9, .lr = 1e-2, .buffer_capacity = 4, .batch_size = kUntVbB, .seed = 5};
}

/// Two random two-step episodes: b = 0 terminates, b = 1 is truncated; step 1 of b = 1 padding.
remarl::EpisodeBatch unt_episodes() {
  const remarl::EpisodeSpec spec{.capacity = 4, .max_steps = kUntVbT, .num_envs = 1, .num_agents = kUntN,
                                 .obs_dim = kUntVbD, .state_dim = kUntVbS, .n_actions = kUntVbA};
  remarl::EpisodeBatch b(spec, kUntVbB);
  Rng rng(13);
  for (Index c = 0; c < b.observations.size(); ++c) b.observations.data()[c] = static_cast<float>(rng.normal());
  for (Index c = 0; c < b.states.size(); ++c) b.states.data()[c] = static_cast<float>(rng.normal());
  b.action_masks.setOnes();
  for (Index k = 0; k < b.actions.size(); ++k) b.actions(k) = static_cast<int>(k % kUntVbA);
  b.rewards << 0.3f, 0.1f, 1.0f, 0.2f;
  b.terminated << 0, 0, 1, 0;
  b.filled << 1, 1, 1, 0;
  b.lengths << 2, 1;
  b.max_length = 2;
  return b;
}

}  // namespace

TEST_CASE("A user Q-network in QMIX: the loss gradient matches finite differences; the docs' learner trains",
          "[unit][offpolicy]") {
  const remarl::ValueBasedConfig cfg = unt_vb_config();
  const unt_docs::ElmanQ<double> net{cfg.input_size(), 4, cfg.n_actions};
  remarl::BasicValueBasedLearner<double, unt_docs::ElmanQ<double>> l(cfg, net);
  REQUIRE(l.num_agent_parameters() == net.num_parameters());
  Rng rng(9);
  for (Index k = 0; k < l.target_parameters().size(); ++k) l.target_parameters()(k) += 0.3 * rng.normal();
  const remarl::EpisodeBatch batch = unt_episodes();
  const UntVecD theta = l.policies();
  UntVecD grad = UntVecD::Zero(theta.size()), scratch = grad;
  const auto st = l.loss_and_gradient(theta, batch, grad);
  CHECK(std::isnan(st.flops));  // ElmanQ has no multiply-add counts
  const UntVecD fd = remarl_test::numerical_gradient(
      [&](const UntVecD& th) {
        scratch.setZero();
        return l.loss_and_gradient(th, batch, scratch).loss;
      },
      theta, 1e-6);
  CHECK(remarl_test::relative_error(grad, fd) < 1e-6);
  CHECK(grad.head(l.num_agent_parameters()).norm() > 0);

  const auto learner = unt_docs::make_qmix(cfg);
  learner->set_batch(batch);
  const Vector before = learner->policies();
  const auto s = learner->update(learner->policies(), 1);
  CHECK(s.finite);
  CHECK(learner->policies() != before);
  remarl::VectorI actions;
  remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(kUntVbA, kUntN);
  learner->act_greedy(Matrix::Zero(kUntVbD, kUntN), masks, actions);
  CHECK(actions.size() == kUntN);
}
