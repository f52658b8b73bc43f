// Tests of remarl/algorithms/off_policy_learner.hpp (FACMAC, MADDPG and their Re- variants):
// the critic's TD gradient and every actor level's gradient against central finite differences
// in double of losses written here from the definitions (FACMAC's and MADDPG's code, paper
// eq. 11-12), Polyak averaging by hand, K = 1 bit-identity, level snapshots, save/load, errors.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <vector>

#include "counting_communicator.hpp"
#include "gradient_check.hpp"
#include "thread_communicator.hpp"
#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/train/checkpoint.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::OffPolicyConfig;
using remarl::OffPolicyStyle;
using remarl::ReplayBatch;
using remarl::ReplaySpec;
using remarl::Rng;
using remarl::Vector;
using remarl::nn::Activation;
using remarl::nn::MlpD;
using MatD = Eigen::MatrixXd;
using VecD = Eigen::VectorXd;

namespace {

constexpr Index kOplN = 2, kOplO = 3, kOplS = 4, kOplA = 2, kOplB = 6;
constexpr Index kOplEmbed = 3, kOplHyper = 4;

OffPolicyConfig opl_config(OffPolicyStyle style, bool shared = true) {
  OffPolicyConfig c;
  c.num_agents = kOplN;
  c.obs_dim = kOplO;
  c.state_dim = kOplS;
  c.action_dim = kOplA;
  c.actor_hidden = {6, 5};
  c.critic_hidden = {7, 5};
  c.shared_actor = shared;
  c.style = style;
  c.batch_size = kOplB;
  c.max_grad_norm = 1e9;  // the gradients compared are the unclipped ones
  c.action_reg = 0.05;    // large enough for its term to matter in the comparison
  c.gamma = 0.9;
  c.tau = 0.25;
  c.seed = 7;
  return c;
}

/// A batch of random transitions (half of them terminated), from the batch's own layout.
ReplayBatch opl_batch(std::uint64_t seed) {
  const ReplaySpec spec{.capacity = 100, .num_envs = 1, .num_agents = kOplN, .obs_dim = kOplO, .state_dim = kOplS,
                        .n_actions = 0, .action_dim = kOplA};
  ReplayBatch b(spec, kOplB);
  Rng rng(seed);
  auto fill = [&](Matrix& m, double lo, double hi) {
    for (Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(lo, hi));
  };
  fill(b.observations, -1, 1);
  fill(b.next_observations, -1, 1);
  fill(b.states, -1, 1);
  fill(b.next_states, -1, 1);
  fill(b.continuous_actions, -1, 1);
  for (Index t = 0; t < kOplB; ++t) {
    b.rewards(t) = static_cast<float>(rng.uniform(-2, 2));
    b.terminated(t) = t % 2 == 0 ? 1 : 0;
  }
  return b;
}

/// The learner's networks in double: the tanh actor and the critic, built from the config here.
struct OplReference {
  const OffPolicyConfig& cfg;
  MlpD actor;
  remarl::FactoredQCritic<remarl::QmixMixer<double>> facmac;
  remarl::CentralQCritic<double> maddpg;
  explicit OplReference(const OffPolicyConfig& c)
      : cfg(c),
        actor(remarl::nn::layer_sizes(c.obs_dim, c.actor_hidden, c.action_dim), Activation::kRelu, Activation::kTanh),
        facmac(MlpD(remarl::nn::layer_sizes(c.obs_dim + c.action_dim, c.critic_hidden, 1)),
               remarl::QmixMixer<double>(c.num_agents, c.state_dim, kOplEmbed, kOplHyper), c.num_agents, c.obs_dim,
               c.state_dim, c.action_dim),
        maddpg(MlpD(remarl::nn::layer_sizes(c.state_dim + c.num_agents * c.action_dim, c.critic_hidden, 1)),
               c.num_agents, c.state_dim, c.action_dim) {}

  /// μ_θ(o) for agent columns b·N + i: one shared network, or network i at θ.segment(i·P, P).
  MatD act(const VecD& theta, const MatD& obs) const {
    MlpD::Cache cache;
    if (cfg.shared_actor) return actor.forward(theta, obs, cache);
    const Index P = actor.num_parameters(), N = cfg.num_agents;
    MatD y(cfg.action_dim, obs.cols());
    for (Index c = 0; c < obs.cols(); ++c)
      y.col(c) = actor.forward(theta.segment((c % N) * P, P), obs.col(c), cache).col(0);
    return y;
  }

  /// Q of B joint samples (column b: [a_1; …; a_N] of transition b) or of N·B (replicas N).
  VecD q(const VecD& theta, const MatD& states, const MatD& obs, const MatD& joint, Index replicas) const {
    const remarl::JointActionBatch<double> batch{states, obs, joint, replicas};
    if (cfg.style == OffPolicyStyle::kFacmac) {
      typename decltype(facmac)::Workspace ws;
      return facmac.q(theta, batch, ws);
    }
    typename decltype(maddpg)::Workspace ws;
    return maddpg.q(theta, batch, ws);
  }
};

MatD opl_d(const Matrix& m) { return m.cast<double>(); }
VecD opl_d(const Vector& v) { return v.cast<double>(); }

/// The TD loss of the critic at θ_Q, from FACMAC's learner: y = r + γ(1 − term) Q'(s', μ'(o')).
double opl_critic_loss(const OplReference& ref, const ReplayBatch& b, const VecD& theta_q, const VecD& target_actor,
                       const VecD& target_critic) {
  const Index N = kOplN, A = kOplA, B = kOplB;
  const MatD next_actions = ref.act(target_actor, opl_d(b.next_observations));
  const MatD next_joint = Eigen::Map<const MatD>(next_actions.data(), N * A, B);
  const VecD q_next = ref.q(target_critic, opl_d(b.next_states), opl_d(b.next_observations), next_joint, 1);
  const MatD joint = Eigen::Map<const MatD>(opl_d(b.continuous_actions).data(), N * A, B);
  const VecD q = ref.q(theta_q, opl_d(b.states), opl_d(b.observations), joint, 1);
  double loss = 0;
  for (Index t = 0; t < B; ++t) {
    const double y = b.rewards(t) + ref.cfg.gamma * (1.0 - b.terminated(t)) * q_next(t);
    loss += (q(t) - y) * (q(t) - y);
  }
  return loss / static_cast<double>(B);
}

/// The actor loss at θ_μ of level 1 (`prev` null) or of a level whose others play `prev`:
/// FACMAC level 1: −mean_b Q_tot(s, μ(o)); otherwise −w Σ_{b,i} Q(s, a_i = μ_i(o_i), a_-i) with
/// a_-i from the buffer (MADDPG level 1) or μ_prev(o) (level >= 2), w = 1/B (FACMAC) or 1/(N·B);
/// plus action_reg · mean(μ²).
double opl_actor_loss(const OplReference& ref, const ReplayBatch& b, const VecD& theta, const VecD& theta_q,
                      const VecD* prev) {
  const Index N = kOplN, A = kOplA, B = kOplB;
  const MatD obs = opl_d(b.observations), states = opl_d(b.states);
  const MatD mu = ref.act(theta, obs);
  const double reg = ref.cfg.action_reg * mu.squaredNorm() / static_cast<double>(mu.size());
  const bool facmac = ref.cfg.style == OffPolicyStyle::kFacmac;
  if (facmac && prev == nullptr) {
    const VecD q = ref.q(theta_q, states, obs, Eigen::Map<const MatD>(mu.data(), N * A, B), 1);
    return -q.mean() + reg;
  }
  const MatD others = prev == nullptr ? opl_d(b.continuous_actions) : ref.act(*prev, obs);
  MatD joint(N * A, B * N);  // column b·N + i: transition b with agent i's own action
  for (Index t = 0; t < B; ++t)
    for (Index i = 0; i < N; ++i)
      for (Index j = 0; j < N; ++j) joint.col(t * N + i).segment(j * A, A) = (j == i ? mu : others).col(t * N + j);
  const VecD q = ref.q(theta_q, states, obs, joint, N);
  const double w = facmac ? 1.0 / B : 1.0 / (B * N);
  return -w * q.sum() + reg;
}

template <class Learner>
void opl_check_gradients(Learner& learner, const OffPolicyConfig& cfg) {
  const ReplayBatch b = opl_batch(11);
  learner.set_batch(b);
  const OplReference ref(cfg);
  const VecD target_actor = opl_d(learner.target_actor_parameters());
  const VecD target_critic = opl_d(learner.target_critic_parameters());
  const VecD critic0 = opl_d(learner.critic_parameters());

  // Critic: the TD gradient before the Adam step.
  const auto cs = learner.begin_update();
  const VecD fd_critic = remarl_test::numerical_gradient(
      [&](const VecD& th) { return opl_critic_loss(ref, b, th, target_actor, target_critic); }, critic0, 1e-6);
  CHECK(remarl_test::relative_error(learner.critic_gradient(), fd_critic) < 2e-3);
  CHECK(cs.critic_loss == Approx(opl_critic_loss(ref, b, critic0, target_actor, target_critic)).epsilon(1e-4));
  CHECK(cs.finite);

  // Level 1 at the updated critic, from θ_μ.
  const VecD theta_q = opl_d(learner.critic_parameters());
  const auto s0 = learner.state();
  const VecD theta0 = opl_d(learner.actor_parameters());
  const auto a1 = learner.update(learner.policies(), 1);
  const VecD fd1 = remarl_test::numerical_gradient(
      [&](const VecD& th) { return opl_actor_loss(ref, b, th, theta_q, nullptr); }, theta0, 1e-6);
  CHECK(remarl_test::relative_error(learner.actor_gradient(), fd1) < 2e-3);
  CHECK(a1.actor_loss == Approx(opl_actor_loss(ref, b, theta0, theta_q, nullptr)).epsilon(1e-4));

  // Level 2: restart from θ_μ, the others play the level-1 actor θ^(1).
  const Vector theta1 = learner.policies();
  learner.restore(s0);
  CHECK(learner.actor_parameters() == s0.actor);
  const VecD prev = opl_d(theta1);
  learner.update(theta1, 2);
  const VecD fd2 = remarl_test::numerical_gradient(
      [&](const VecD& th) { return opl_actor_loss(ref, b, th, theta_q, &prev); }, theta0, 1e-6);
  CHECK(remarl_test::relative_error(learner.actor_gradient(), fd2) < 2e-3);
  // MADDPG's level 2 responds to other actions than the buffer's, so its gradient differs.
  // (FACMAC's level 1 already uses the current actions, and θ^(1) is one small Adam step away;
  // with QMIX the others reach ∂Q_tot/∂q_i only through the mixer's ELU, see the VDN test.)
  if (cfg.style == OffPolicyStyle::kMaddpg) CHECK(remarl_test::relative_error(fd1, fd2) > 1e-3);

  // Level 2 against far-away others (θ + N(0, 1) per parameter): the others' actions differ by
  // O(1), so the level must differ from level 1 by far more than float noise, for QMIX's mixer
  // and for the central critic alike, and still match the finite differences of its loss.
  // (An implementation that ignores `others`, or evaluates them at θ, fails here.) QMIX's
  // others act only through its ELU, nearly linear here at the init (mostly positive inputs:
  // fd_far differs from fd1_far by 2.7e-5, docs/algorithms/refacmac.md#levels; scaling the whole
  // critic by 3 makes it 3e-9): the utility network's parameters are scaled by −3 first, which
  // makes the utilities negative and puts the ELUs in their curved part (5e-2 then).
  if constexpr (requires { learner.critic().utility(); })
    learner.critic_parameters().head(learner.critic().utility().num_parameters()) *= -3.0f;
  const VecD theta_q3 = opl_d(learner.critic_parameters());
  const VecD fd1_far = remarl_test::numerical_gradient(
      [&](const VecD& th) { return opl_actor_loss(ref, b, th, theta_q3, nullptr); }, theta0, 1e-6);
  learner.restore(s0);
  Vector far = s0.actor;
  Rng far_rng(4242);
  for (Index k = 0; k < far.size(); ++k) far(k) += static_cast<float>(far_rng.normal());
  const VecD prev_far = opl_d(far);
  const auto a_far = learner.update(far, 2);
  const VecD fd_far = remarl_test::numerical_gradient(
      [&](const VecD& th) { return opl_actor_loss(ref, b, th, theta_q3, &prev_far); }, theta0, 1e-6);
  CHECK(remarl_test::relative_error(learner.actor_gradient(), fd_far) < 2e-3);
  CHECK(remarl_test::relative_error(fd_far, fd1_far) > 1e-3);
  CHECK(a_far.actor_loss == Approx(opl_actor_loss(ref, b, theta0, theta_q3, &prev_far)).epsilon(1e-4));
}

}  // namespace

TEST_CASE("FACMAC learner: critic TD gradient and levels 1-2 actor gradients match finite differences",
          "[unit][offpolicy]") {
  const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  remarl::FacmacLearner<> learner(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  opl_check_gradients(learner, cfg);
}

TEST_CASE("MADDPG learner (per-agent actors): critic and levels 1-2 actor gradients match finite differences",
          "[unit][offpolicy]") {
  const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kMaddpg, /*shared=*/false);
  remarl::MaddpgLearner learner(cfg, remarl::make_maddpg_critic(cfg));
  REQUIRE(learner.actor().num_networks() == kOplN);
  opl_check_gradients(learner, cfg);
}

TEST_CASE("FACMAC's level 1 equals the joint-critic form with every agent's current action as the others'",
          "[unit][offpolicy]") {
  // Level 1's centralised pass (B joint samples) and DeterministicJointCritic's per-agent form
  // with others = the current actions (N·B joint samples) are the same gradient (eq. 12, k = 1).
  const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  remarl::FacmacLearner<> learner(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  const ReplayBatch b = opl_batch(5);
  learner.set_batch(b);
  learner.begin_update();
  const auto s0 = learner.state();
  const Vector theta0 = learner.policies();
  learner.update(theta0, 1);
  const Vector g1 = learner.actor_gradient();
  learner.restore(s0);
  learner.update(theta0, 2);  // level 2 against θ itself: a_-i = μ_θ(o_-i) = the current actions
  CHECK(remarl_test::relative_error(learner.actor_gradient(), g1) < 1e-5);
}

TEST_CASE("ReFACMAC with a VDN mixer: every level's actor gradient is level 1's (Q_tot is linear in the utilities)",
          "[unit][offpolicy]") {
  // Q_tot = Σ_j U(o_j, a_j), so ∂Q_tot/∂a_i = ∂U(o_i, a_i)/∂a_i whatever the others play: the
  // recursion cannot change FACMAC's step under VDN (docs/algorithms/refacmac.md).
  const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  remarl::FacmacLearner<remarl::VdnMixer<float>> learner(cfg, remarl::make_facmac_critic(cfg, remarl::VdnMixer<float>{}));
  const ReplayBatch b = opl_batch(21);
  learner.set_batch(b);
  learner.begin_update();
  const auto s0 = learner.state();
  learner.update(learner.policies(), 1);
  const Vector g1 = learner.actor_gradient();
  learner.restore(s0);
  Vector far = learner.policies();
  far.setConstant(0.3f);  // others far from the current actors
  const auto s2 = learner.update(far, 2);
  CHECK(remarl_test::relative_error(learner.actor_gradient(), g1) < 1e-5);
  // The gradient cannot tell whether level 2 read `others`; its value can: Q_tot of the joint
  // sample (b, i) is U(o_i, μ(o_i)) + Σ_{j≠i} U(o_j, μ_far(o_j)), computed here in double.
  const MlpD actor(remarl::nn::layer_sizes(cfg.obs_dim, cfg.actor_hidden, cfg.action_dim), Activation::kRelu,
                   Activation::kTanh);
  const MlpD utility(remarl::nn::layer_sizes(cfg.obs_dim + cfg.action_dim, cfg.critic_hidden, 1));
  MlpD::Cache cache;
  const MatD obs = opl_d(b.observations);
  const MatD mu = actor.forward(opl_d(s0.actor), obs, cache), mu_far = actor.forward(opl_d(far), obs, cache);
  const VecD theta_u = opl_d(learner.critic_parameters());
  const auto u = [&](const MatD& actions) {
    MatD x(cfg.obs_dim + cfg.action_dim, actions.cols());
    x << obs, actions;
    return MatD(utility.forward(theta_u, x, cache));
  };
  const MatD u_own = u(mu), u_far = u(mu_far);
  double q_sum = 0;
  for (Index t = 0; t < kOplB; ++t)
    for (Index i = 0; i < kOplN; ++i)
      for (Index j = 0; j < kOplN; ++j) q_sum += (j == i ? u_own : u_far)(0, t * kOplN + j);
  CHECK(s2.mean_q == Approx(q_sum / static_cast<double>(kOplB * kOplN)).epsilon(1e-4));
}

TEST_CASE("Off-policy end_update is Polyak averaging with tau, by hand", "[unit][offpolicy]") {
  const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  remarl::FacmacLearner<> learner(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  // Targets start as copies of the online networks.
  CHECK(learner.target_actor_parameters() == learner.actor_parameters());
  CHECK(learner.target_critic_parameters() == learner.critic_parameters());
  learner.actor_parameters().setConstant(2.0f);
  learner.critic_parameters().setConstant(-4.0f);
  learner.target_actor_parameters().setConstant(1.0f);
  learner.target_critic_parameters().setConstant(0.0f);
  learner.end_update();  // τ = 0.25: 0.75·1 + 0.25·2 = 1.25; 0.75·0 + 0.25·(−4) = −1
  CHECK((learner.target_actor_parameters().array() == 1.25f).all());
  CHECK((learner.target_critic_parameters().array() == -1.0f).all());
  CHECK(learner.iterations() == 1);
}

TEST_CASE("ReFACMAC<1>, ReFACMAC<Dynamic>(1) and FACMAC run the same iterations bit for bit", "[unit][offpolicy]") {
  OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  cfg.max_grad_norm = 0.5;
  remarl::BasicFacmac<> plain(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  remarl::ReFacmac<1> re1(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  remarl::ReFacmac<remarl::Dynamic> dyn(1, cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  // A hand-sequenced iteration of the bare learner: what one level of Recursion must be.
  remarl::FacmacLearner<> bare(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  static_assert(!remarl::Facmac::kRecursive && !remarl::ReFacmac<1>::kRecursive && remarl::ReFacmac<2>::kRecursive);
  for (std::uint64_t it = 0; it < 4; ++it) {
    const ReplayBatch b = opl_batch(100 + it);
    for (auto* l : {&plain.learner(), &re1.learner(), &dyn.learner(), &bare}) l->set_batch(b);
    plain.update();
    re1.update();
    dyn.update();
    bare.begin_update();
    bare.update(bare.policies(), 1);
    bare.end_update();
  }
  for (const auto* l : {&plain.learner(), &re1.learner(), &dyn.learner()}) {
    CHECK(l->actor_parameters() == bare.actor_parameters());
    CHECK(l->critic_parameters() == bare.critic_parameters());
    CHECK(l->target_actor_parameters() == bare.target_actor_parameters());
    CHECK(l->target_critic_parameters() == bare.target_critic_parameters());
  }
}

TEST_CASE("ReMADDPG<2> trains the critic once and recurses the actor from one snapshot", "[unit][offpolicy]") {
  OffPolicyConfig cfg = opl_config(OffPolicyStyle::kMaddpg);
  cfg.max_grad_norm = 0.5;
  remarl::ReMaddpg<2> re(cfg);
  remarl::MaddpgLearner bare(cfg, remarl::make_maddpg_critic(cfg));
  const ReplayBatch b = opl_batch(3);
  re.learner().set_batch(b);
  bare.set_batch(b);
  const auto& report = re.update();
  REQUIRE(report.levels == 2);
  CHECK(report.begin_stats.finite);
  // The same by hand: critic step, snapshot, level 1, restore, level 2 against θ^(1), Polyak.
  bare.begin_update();
  const auto s0 = bare.state();
  bare.update(bare.policies(), 1);
  const Vector theta1 = bare.policies();
  bare.restore(s0);
  bare.update(theta1, 2);
  bare.end_update();
  CHECK(re.learner().actor_parameters() == bare.actor_parameters());
  CHECK(re.learner().critic_parameters() == bare.critic_parameters());
  CHECK(re.learner().target_actor_parameters() == bare.target_actor_parameters());
  // One critic step and one Adam step of the actor (level 2 restarted from the snapshot).
  CHECK(re.learner().state().adam.step == 1);
  CHECK(re.learner().state().actor_steps == 1);
}

TEST_CASE("Off-policy learner results do not depend on the thread count", "[unit][offpolicy]") {
  OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  cfg.gradient_chunks = 3;
  OffPolicyConfig cfg2 = cfg;
  cfg2.num_threads = 2;
  remarl::ReFacmac<2> a(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  remarl::ReFacmac<2> c(cfg2, remarl::make_facmac_critic(cfg2, kOplEmbed, kOplHyper));
  for (std::uint64_t it = 0; it < 3; ++it) {
    const ReplayBatch b = opl_batch(40 + it);
    a.learner().set_batch(b);
    c.learner().set_batch(b);
    a.update();
    c.update();
  }
  CHECK(a.learner().actor_parameters() == c.learner().actor_parameters());
  CHECK(a.learner().critic_parameters() == c.learner().critic_parameters());
}


TEST_CASE("ReFACMAC over 2 ranks (gradient chunks split) is bit-identical to one process", "[unit][offpolicy][mpi]") {
  OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  cfg.gradient_chunks = 4;
  remarl::ReFacmac<2> one(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  std::vector<remarl::OffPolicyCriticStats> critic_one;
  for (std::uint64_t it = 0; it < 3; ++it) {
    const ReplayBatch b = opl_batch(60 + it);
    one.learner().set_batch(b);
    critic_one.push_back(one.learner().begin_update());
    for (int k = 1; k <= 2; ++k) static_cast<void>(one.learner().update(one.learner().actor_parameters(), k));
    one.learner().end_update();
  }
  std::vector<Vector> actor(2), critic(2);
  std::vector<std::vector<remarl::OffPolicyCriticStats>> stats(2);
  std::vector<std::size_t> bytes(2);
  remarl_test::ThreadCommunicator::run(2, [&](remarl::Communicator& comm) {
    remarl_test::CountingCommunicator counting(comm);
    const auto r = static_cast<std::size_t>(comm.rank());
    remarl::ReFacmac<2> two(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
    two.learner().set_communicator(&counting);
    for (std::uint64_t it = 0; it < 3; ++it) {
      const ReplayBatch b = opl_batch(60 + it);
      two.learner().set_batch(b);
      stats[r].push_back(two.learner().begin_update());
      for (int k = 1; k <= 2; ++k) static_cast<void>(two.learner().update(two.learner().actor_parameters(), k));
      two.learner().end_update();
    }
    actor[r] = two.learner().actor_parameters();
    critic[r] = two.learner().critic_parameters();
    bytes[r] = counting.sent;
  });
  for (std::size_t r = 0; r < 2; ++r) {
    INFO("rank " << r);
    CHECK(actor[r] == one.learner().actor_parameters());
    CHECK(critic[r] == one.learner().critic_parameters());
    for (std::size_t it = 0; it < 3; ++it) {
      CHECK(stats[r][it].critic_loss == critic_one[it].critic_loss);
      CHECK(stats[r][it].mean_q == critic_one[it].mean_q);
    }
    // Every step sent this rank's 2 of the 4 chunk gradients: 3 × (1 critic + 2 actor) steps.
    const std::size_t per_iteration = 2 * sizeof(float) * static_cast<std::size_t>(critic[0].size() + 2 * actor[0].size());
    CHECK(bytes[r] >= 3 * per_iteration);
  }
}

TEST_CASE("Off-policy learner save/load restores every network, Adam state and counter", "[unit][offpolicy]") {
  const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  remarl::ReFacmac<2> a(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  const ReplayBatch b0 = opl_batch(1), b1 = opl_batch(2);
  a.learner().set_batch(b0);
  a.update();
  remarl::CheckpointWriter w;
  remarl::save_learner(w, "learner/", a);
  OffPolicyConfig other = cfg;
  other.seed = 99;  // different initial parameters, overwritten by load
  remarl::ReFacmac<2> c(other, remarl::make_facmac_critic(other, kOplEmbed, kOplHyper));
  const remarl::CheckpointReader r(w.bytes(), "in-memory checkpoint");
  remarl::load_learner(r, "learner/", c);
  CHECK(c.learner().iterations() == 1);
  a.learner().set_batch(b1);
  c.learner().set_batch(b1);
  a.update();
  c.update();
  CHECK(a.learner().actor_parameters() == c.learner().actor_parameters());
  CHECK(a.learner().critic_parameters() == c.learner().critic_parameters());
  CHECK(a.learner().target_critic_parameters() == c.learner().target_critic_parameters());
  // A learner of another size refuses the checkpoint, naming the key.
  OffPolicyConfig wide = cfg;
  wide.actor_hidden = {9, 5};
  remarl::ReFacmac<2> z(wide, remarl::make_facmac_critic(wide, kOplEmbed, kOplHyper));
  CHECK_THROWS_WITH(remarl::load_learner(r, "learner/", z), Catch::Contains("learner/actor"));
}

TEST_CASE("Off-policy learner errors name what was wrong", "[unit][offpolicy]") {
  OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  cfg.tau = 0;
  CHECK_THROWS_WITH(cfg.validate(), Catch::Contains("tau is 0"));
  cfg = opl_config(OffPolicyStyle::kFacmac);
  cfg.gradient_chunks = 50;
  CHECK_THROWS_WITH(cfg.validate(), Catch::Contains("gradient_chunks is 50"));
  cfg = opl_config(OffPolicyStyle::kFacmac);
  remarl::FacmacLearner<> learner(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  CHECK_THROWS_WITH(learner.begin_update(), Catch::Contains("no batch"));
  const ReplaySpec spec{.capacity = 10, .num_envs = 1, .num_agents = kOplN, .obs_dim = kOplO, .state_dim = kOplS,
                        .n_actions = 0, .action_dim = kOplA};
  const ReplayBatch small(spec, 3);
  CHECK_THROWS_WITH(learner.set_batch(small), Catch::Contains("batch_size 6"));
  const ReplayBatch b = opl_batch(1);
  learner.set_batch(b);
  CHECK_THROWS_WITH(learner.update(Vector::Zero(3), 2), Catch::Contains("hold 3 parameters"));
  OffPolicyConfig three = opl_config(OffPolicyStyle::kFacmac);
  three.num_agents = 3;
  CHECK_THROWS_WITH(remarl::FacmacLearner<>(three, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper)),
                    Catch::Contains("critic is for 2 agents"));
}

TEST_CASE("Off-policy acting: greedy is mu(o), exploration stays in [-1, 1], uniform covers it", "[unit][offpolicy]") {
  OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
  cfg.noise = 0.5;
  remarl::FacmacLearner<> learner(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  const ReplayBatch b = opl_batch(9);
  Matrix greedy, noisy, uniform;
  learner.act_greedy(b.observations, greedy);
  const OplReference ref(cfg);
  CHECK(remarl_test::relative_error(greedy, ref.act(opl_d(learner.actor_parameters()), opl_d(b.observations))) < 1e-5);
  Rng rng(3);
  learner.act(b.observations, rng, noisy);
  CHECK(noisy.cwiseAbs().maxCoeff() <= 1.0f);
  CHECK((noisy - greedy).norm() > 0.1f);
  learner.act_uniform(1000, rng, uniform);
  CHECK(uniform.cols() == 1000);
  CHECK(uniform.maxCoeff() <= 1.0f);
  CHECK(uniform.minCoeff() >= -1.0f);
  CHECK(std::abs(uniform.mean()) < 0.05f);
}

// ---- The user-written critic of docs/algorithms/refacmac.md (keep the two in sync) ----------
namespace {
// A user's critic: Q(s, a) = wᵀ[s; a_1; …; a_N] + b, one JointActionCritic (no remarl network).
struct LinearQ {
  using Scalar = float;
  using Vector = Eigen::VectorXf;
  using Matrix = Eigen::MatrixXf;
  struct Workspace { Matrix x; Vector q; };
  Index n, s, a;  // agents, state size, action size
  Index num_agents() const { return n; }
  Index action_dim() const { return a; }
  Index num_parameters() const { return s + n * a + 1; }
  void init(Eigen::Ref<Vector> th, remarl::Rng& rng) const {
    for (Index k = 0; k < th.size(); ++k) th(k) = static_cast<float>(rng.uniform(-0.5, 0.5));
  }
  const Vector& q(const Eigen::Ref<const Vector>& th, const remarl::JointActionBatch<float>& b, Workspace& w) const {
    w.x.resize(s + n * a, b.num_joint());
    for (Index c = 0; c < b.num_joint(); ++c) w.x.col(c) << b.states.col(c / b.replicas), b.joint_actions.col(c);
    w.q = (w.x.transpose() * th.head(s + n * a)).array() + th(s + n * a);
    return w.q;
  }
  void backward(const Eigen::Ref<const Vector>& th, Workspace& w, const Eigen::Ref<const Vector>& dq,
                Eigen::Ref<Vector> dth, Matrix& dq_da) const {
    dth.head(s + n * a) += w.x * dq;
    dth(s + n * a) += dq.sum();
    dq_da = th.segment(s, n * a) * dq.transpose();
  }
};
}  // namespace

TEST_CASE("A user-written linear critic trains in ReMADDPG<2>: its TD gradient worked by hand", "[unit][offpolicy]") {
  OffPolicyConfig cfg = opl_config(OffPolicyStyle::kMaddpg);
  static_assert(remarl::JointActionCritic<LinearQ>);
  remarl::Recursion<2, remarl::OffPolicyLearner<LinearQ>> re_maddpg(remarl::maddpg_config(cfg),
                                                                    LinearQ{kOplN, kOplS, kOplA});
  auto& l = re_maddpg.learner();
  const ReplayBatch b = opl_batch(8);
  l.set_batch(b);
  // By hand: x_b = [s_b; a_b], y_b = r_b + γ(1 − term_b)(wᵀ[s'_b; μ'(o'_b)] + c), with the target
  // actor's actions read from act_greedy at the target parameters (equal to the online ones now).
  const VecD w = opl_d(l.critic_parameters());
  Matrix next_mu;
  l.act_greedy(b.next_observations, next_mu);
  VecD expected = VecD::Zero(w.size());
  for (Index t = 0; t < kOplB; ++t) {
    VecD x(kOplS + kOplN * kOplA), x2(kOplS + kOplN * kOplA);
    for (Index r = 0; r < kOplS; ++r) {
      x(r) = b.states(r, t);
      x2(r) = b.next_states(r, t);
    }
    for (Index j = 0; j < kOplN; ++j)
      for (Index r = 0; r < kOplA; ++r) {
        x(kOplS + j * kOplA + r) = b.continuous_actions(r, t * kOplN + j);
        x2(kOplS + j * kOplA + r) = next_mu(r, t * kOplN + j);
      }
    const double q = w.head(x.size()).dot(x) + w(x.size());
    const double y = b.rewards(t) + cfg.gamma * (1.0 - b.terminated(t)) * (w.head(x.size()).dot(x2) + w(x.size()));
    expected.head(x.size()) += (2.0 / kOplB) * (q - y) * x;
    expected(x.size()) += (2.0 / kOplB) * (q - y);
  }
  const auto& report = re_maddpg.update();
  CHECK(remarl_test::relative_error(l.critic_gradient(), expected) < 1e-5);
  // Q is linear in the actions, so ∂Q/∂a_i is the same whatever the others play: levels 1 and 2
  // take the same step from the same snapshot: θ^(2) = θ^(1), a zero level-2 step.
  REQUIRE(report.step_sizes.size() == 2);
  CHECK(report.step_sizes[0] > 0);
  CHECK(report.step_sizes[1] == 0.0);
  // Level 2's value does depend on the others: mean over (b, i) of wᵀ[s_b; a] + c with a_i =
  // μ(o_i) and a_-i = μ_far(o_-i), by hand; an implementation ignoring `others` fails here.
  l.set_batch(b);
  l.begin_update();
  const VecD wq = opl_d(l.critic_parameters());
  auto actor = l.actor();
  const Matrix mu = actor.forward(l.actor_parameters(), b.observations);
  Vector far = l.actor_parameters();
  for (Index k = 0; k < far.size(); ++k) far(k) = 0.5f - far(k);
  const Matrix mu_far = actor.forward(far, b.observations);
  const auto s2 = l.update(far, 2);
  double q_sum = 0;
  for (Index t = 0; t < kOplB; ++t)
    for (Index i = 0; i < kOplN; ++i) {
      double q = wq(kOplS + kOplN * kOplA);
      for (Index r = 0; r < kOplS; ++r) q += wq(r) * b.states(r, t);
      for (Index j = 0; j < kOplN; ++j)
        for (Index r = 0; r < kOplA; ++r) q += wq(kOplS + j * kOplA + r) * (j == i ? mu : mu_far)(r, t * kOplN + j);
      q_sum += q;
    }
  CHECK(s2.mean_q == Approx(q_sum / static_cast<double>(kOplB * kOplN)).epsilon(1e-4));
}

// ---- Discrete actions (SMAX): one-hot critic inputs, straight-through Gumbel-softmax actors ----
namespace {
constexpr Index kOplActions = 4;

OffPolicyConfig opl_discrete_config(OffPolicyStyle style) {
  OffPolicyConfig c = opl_config(style);
  c.action_dim = 0;
  c.n_actions = kOplActions;
  c.gumbel_tau = 0.7;
  return c;
}

/// A discrete batch: random actions among the available ones (action 0 always available).
ReplayBatch opl_discrete_batch(std::uint64_t seed) {
  const ReplaySpec spec{.capacity = 100, .num_envs = 1, .num_agents = kOplN, .obs_dim = kOplO, .state_dim = kOplS,
                        .n_actions = kOplActions, .action_dim = 0};
  ReplayBatch b(spec, kOplB);
  Rng rng(seed);
  for (Matrix* m : {&b.observations, &b.next_observations, &b.states, &b.next_states})
    for (Index i = 0; i < m->size(); ++i) m->data()[i] = static_cast<float>(rng.uniform(-1, 1));
  for (Index c = 0; c < kOplB * kOplN; ++c) {
    for (Index j = 0; j < kOplActions; ++j) {
      b.action_masks(j, c) = (j == 0 || rng.below(2) == 0) ? 1 : 0;
      b.next_action_masks(j, c) = (j == 0 || rng.below(2) == 0) ? 1 : 0;
    }
    int a = 0;
    do a = static_cast<int>(rng.below(kOplActions)); while (b.action_masks(a, c) == 0);
    b.actions(c) = a;
  }
  for (Index t = 0; t < kOplB; ++t) {
    b.rewards(t) = static_cast<float>(rng.uniform(-2, 2));
    b.terminated(t) = t % 3 == 0 ? 1 : 0;
  }
  return b;
}

/// The masked log-softmax of z per column (−inf where masked), written out here.
MatD opl_masked_log_softmax(const MatD& z, const remarl::FlagMatrix& mask) {
  MatD out(z.rows(), z.cols());
  for (Index c = 0; c < z.cols(); ++c) {
    double mx = -1e300;
    for (Index j = 0; j < z.rows(); ++j)
      if (mask(j, c)) mx = std::max(mx, z(j, c));
    double sum = 0;
    for (Index j = 0; j < z.rows(); ++j)
      if (mask(j, c)) sum += std::exp(z(j, c) - mx);
    for (Index j = 0; j < z.rows(); ++j)
      out(j, c) = mask(j, c) ? z(j, c) - mx - std::log(sum) : -std::numeric_limits<double>::infinity();
  }
  return out;
}

MatD opl_one_hot_argmax(const MatD& scores) {
  MatD y = MatD::Zero(scores.rows(), scores.cols());
  for (Index c = 0; c < scores.cols(); ++c) {
    Index j = 0;
    scores.col(c).maxCoeff(&j);
    y(j, c) = 1;
  }
  return y;
}
}  // namespace

namespace {
/// Level 2 after level 1 (which leaves its actor forward for reuse) against level 2 computed
/// afresh by a twin learner that never ran level 1; then again with one entry of the restored
/// θ_μ moved in both first, so that the kept forward is stale and must be recomputed.
template <class MakeLearner>
void opl_check_level_reuse(MakeLearner make, const ReplayBatch& b) {
  for (const bool nudge : {false, true}) {
    CAPTURE(nudge);
    auto a = make();
    auto fresh = make();
    a.set_batch(b);
    fresh.set_batch(b);
    a.begin_update();
    fresh.begin_update();
    const auto s0 = a.state();
    a.update(a.policies(), 1);
    const Vector theta1 = a.policies();
    a.restore(s0);
    if (nudge) {
      a.actor_parameters()(0) += 0.01f;
      fresh.actor_parameters()(0) += 0.01f;
    }
    REQUIRE(a.actor_parameters() == fresh.actor_parameters());
    const auto sa = a.update(theta1, 2);
    const auto sf = fresh.update(theta1, 2);
    CHECK(a.actor_gradient() == fresh.actor_gradient());  // bit for bit
    CHECK(a.actor_parameters() == fresh.actor_parameters());
    CHECK(sa.actor_loss == sf.actor_loss);
  }
}
}  // namespace

TEST_CASE("Levels >= 2 reuse level 1's actor forward only at level 1's parameters (bit for bit as afresh)",
          "[unit][offpolicy]") {
  SECTION("FACMAC, shared actor") {
    const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kFacmac);
    opl_check_level_reuse([&] { return remarl::FacmacLearner<>(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper)); },
                          opl_batch(13));
  }
  SECTION("MADDPG, per-agent actors") {
    const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kMaddpg, /*shared=*/false);
    opl_check_level_reuse([&] { return remarl::MaddpgLearner(cfg, remarl::make_maddpg_critic(cfg)); }, opl_batch(14));
  }
  SECTION("discrete FACMAC (Gumbel-softmax)") {
    const OffPolicyConfig cfg = opl_discrete_config(OffPolicyStyle::kFacmac);
    opl_check_level_reuse([&] { return remarl::FacmacLearner<>(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper)); },
                          opl_discrete_batch(15));
  }
}

TEST_CASE("Discrete FACMAC: one-hot TD gradient and the straight-through actor gradient match finite differences",
          "[unit][offpolicy]") {
  const OffPolicyConfig cfg = opl_discrete_config(OffPolicyStyle::kFacmac);
  remarl::FacmacLearner<> learner(cfg, remarl::make_facmac_critic(cfg, kOplEmbed, kOplHyper));
  const ReplayBatch b = opl_discrete_batch(4);
  learner.set_batch(b);
  const Index N = kOplN, n = kOplActions, B = kOplB;
  // The reference networks in double: logits actor (identity output) and FACMAC's critic.
  const MlpD actor(remarl::nn::layer_sizes(kOplO, cfg.actor_hidden, n));
  const remarl::FactoredQCritic<remarl::QmixMixer<double>> critic(
      MlpD(remarl::nn::layer_sizes(kOplO + n, cfg.critic_hidden, 1)), remarl::QmixMixer<double>(N, kOplS, kOplEmbed, kOplHyper),
      N, kOplO, kOplS, n);
  auto q_of = [&](const VecD& th, const MatD& states, const MatD& obs, const MatD& agent_actions) {
    decltype(critic)::Workspace ws;
    const MatD joint = Eigen::Map<const MatD>(agent_actions.data(), N * n, agent_actions.cols() / N);
    return VecD(critic.q(th, remarl::JointActionBatch<double>{states, obs, joint, 1}, ws));
  };
  // TD: buffer actions one-hot; the target actor's greedy (masked argmax) actions at o'.
  MatD buffer_one_hot = MatD::Zero(n, B * N);
  for (Index c = 0; c < B * N; ++c) buffer_one_hot(b.actions(c), c) = 1;
  MlpD::Cache cache;
  const MatD next_logits = actor.forward(opl_d(learner.target_actor_parameters()), opl_d(b.next_observations), cache);
  const MatD next_actions = opl_one_hot_argmax(opl_masked_log_softmax(next_logits, b.next_action_masks));
  const VecD q_next = q_of(opl_d(learner.target_critic_parameters()), opl_d(b.next_states), opl_d(b.next_observations),
                           next_actions);
  auto td_loss = [&](const VecD& th) {
    const VecD q = q_of(th, opl_d(b.states), opl_d(b.observations), buffer_one_hot);
    double l = 0;
    for (Index t = 0; t < B; ++t) {
      const double y = b.rewards(t) + cfg.gamma * (1.0 - b.terminated(t)) * q_next(t);
      l += (q(t) - y) * (q(t) - y);
    }
    return l / B;
  };
  const VecD critic0 = opl_d(learner.critic_parameters());
  learner.begin_update();
  CHECK(remarl_test::relative_error(learner.critic_gradient(), remarl_test::numerical_gradient(td_loss, critic0, 1e-6)) <
        2e-3);
  // Actor level 1: the hard Gumbel sample h = onehot(argmax(logits + g)) feeds Q_tot; the
  // straight-through gradient is the exact gradient of θ ↦ Σ_c ⟨∂L/∂h_c, softmax((logits_c + g_c)/τ)⟩
  // with ∂L/∂h = −(1/B) ∂Q_tot/∂h held at h. Noise from the learner's documented stream.
  Rng stream = learner.gumbel_stream(0);
  MatD g(n, B * N);
  for (Index i = 0; i < g.size(); ++i) g.data()[i] = stream.gumbel();
  const VecD theta0 = opl_d(learner.actor_parameters());
  const VecD theta_q = opl_d(learner.critic_parameters());
  const MatD logits0 = actor.forward(theta0, opl_d(b.observations), cache);
  const MatD hard = opl_one_hot_argmax(opl_masked_log_softmax(logits0 + g, b.action_masks));
  // ∂Q_tot/∂h by central differences of the critic in each one-hot entry.
  const MatD dq_dh = remarl_test::numerical_gradient_matrix(
      [&](const MatD& h) { return q_of(theta_q, opl_d(b.states), opl_d(b.observations), h).sum(); }, hard, 1e-6);
  const MatD dl_dh = -dq_dh / static_cast<double>(B);
  auto surrogate = [&](const VecD& th) {
    MlpD::Cache c2;
    const MatD soft = opl_masked_log_softmax((actor.forward(th, opl_d(b.observations), c2) + g) / cfg.gumbel_tau,
                                             b.action_masks)
                          .array()
                          .exp()
                          .matrix();
    return dl_dh.cwiseProduct(soft).sum();
  };
  const auto stats = learner.update(learner.policies(), 1);
  CHECK(stats.finite);
  CHECK(remarl_test::relative_error(learner.actor_gradient(), remarl_test::numerical_gradient(surrogate, theta0, 1e-6)) <
        2e-3);
  CHECK(stats.mean_q == Approx(q_of(theta_q, opl_d(b.states), opl_d(b.observations), hard).mean()).epsilon(1e-4));
}

TEST_CASE("Discrete off-policy acting never picks an unavailable action (greedy, epsilon-mixed, uniform)",
          "[unit][offpolicy]") {
  OffPolicyConfig cfg = opl_discrete_config(OffPolicyStyle::kMaddpg);
  // Wider critic layers than the gradient tests': with {7, 5} and this seed every ReLU of the
  // last hidden layer starts dead, Q is constant and the actor gradient exactly 0.
  cfg.critic_hidden = {16, 16};
  remarl::ReMaddpg<2> algo(cfg);
  auto& l = algo.learner();
  Rng rng(12);
  Matrix obs(kOplO, 200);
  remarl::FlagMatrix masks(kOplActions, 200);
  for (Index i = 0; i < obs.size(); ++i) obs.data()[i] = static_cast<float>(rng.uniform(-1, 1));
  for (Index c = 0; c < 200; ++c)
    for (Index j = 0; j < kOplActions; ++j) masks(j, c) = (j == c % kOplActions || rng.below(3) == 0) ? 1 : 0;
  remarl::VectorI a;
  std::vector<int> counts(kOplActions, 0);
  for (int rep = 0; rep < 20; ++rep) {
    l.act(obs, masks, rep % 2 == 0 ? 1.0 : 0.3, rng, a);
    for (Index c = 0; c < 200; ++c) REQUIRE(masks(a(c), c) == 1);
    l.act_uniform(masks, rng, a);
    for (Index c = 0; c < 200; ++c) {
      REQUIRE(masks(a(c), c) == 1);
      ++counts[static_cast<std::size_t>(a(c))];
    }
  }
  for (int k : counts) CHECK(k > 400);  // every action is drawn where available
  l.act_greedy(obs, masks, a);
  for (Index c = 0; c < 200; ++c) CHECK(masks(a(c), c) == 1);
  // A discrete ReMADDPG<2> iteration runs on a discrete batch and changes the actor.
  const ReplayBatch b = opl_discrete_batch(6);
  const Vector before = l.actor_parameters();
  l.set_batch(b);
  const auto& report = algo.update();
  CHECK(report.begin_stats.finite);
  CHECK((l.actor_parameters() - before).norm() > 0);

  // Level 2's straight-through gradient, by value: L = −(1/(B·N)) Σ_{b,i} Q(s_b, h_i, h^(1)_-i)
  // with the hard Gumbel samples h = onehot(argmax(logits_θ + g)) and h^(1) of the level-1 actor
  // (the same noise g, the learner's documented stream); the gradient is that of θ ↦
  // Σ_c ⟨∂L/∂h_c, softmax((logits_θ,c + g_c)/τ)⟩ with ∂L/∂h_c (agent c's own action) by central
  // differences of the critic, held at h.
  const Index N = kOplN, n = kOplActions, B = kOplB;
  l.set_batch(b);
  l.begin_update();
  const auto s0 = l.state();
  l.update(l.policies(), 1);
  const Vector theta1f = l.policies();
  const VecD theta1 = opl_d(theta1f);
  l.restore(s0);
  Rng stream = l.gumbel_stream(0);
  MatD g(n, B * N);
  for (Index i = 0; i < g.size(); ++i) g.data()[i] = stream.gumbel();
  l.update(theta1f, 2);
  const MlpD actor(remarl::nn::layer_sizes(kOplO, cfg.actor_hidden, n));
  const remarl::CentralQCritic<double> critic(MlpD(remarl::nn::layer_sizes(kOplS + N * n, cfg.critic_hidden, 1)), N,
                                              kOplS, n);
  const VecD theta0 = opl_d(s0.actor), theta_q = opl_d(l.critic_parameters());
  MlpD::Cache cache;
  const MatD obs_d = opl_d(b.observations);
  const MatD h = opl_one_hot_argmax(opl_masked_log_softmax(actor.forward(theta0, obs_d, cache) + g, b.action_masks));
  const MatD h1 = opl_one_hot_argmax(opl_masked_log_softmax(actor.forward(theta1, obs_d, cache) + g, b.action_masks));
  MatD joint(N * n, B * N);  // joint sample b·N + i: agent i's own h, the others' h^(1)
  for (Index t = 0; t < B; ++t)
    for (Index i = 0; i < N; ++i)
      for (Index j = 0; j < N; ++j) joint.col(t * N + i).segment(j * n, n) = (j == i ? h : h1).col(t * N + j);
  const MatD dq_dj = remarl_test::numerical_gradient_matrix(
      [&](const MatD& jm) {
        decltype(critic)::Workspace ws;
        return critic.q(theta_q, remarl::JointActionBatch<double>{opl_d(b.states), obs_d, jm, N}, ws).sum();
      },
      joint, 1e-6);
  MatD dl_dh(n, B * N);
  for (Index c = 0; c < B * N; ++c) dl_dh.col(c) = -dq_dj.col(c).segment((c % N) * n, n) / static_cast<double>(B * N);
  auto surrogate = [&](const VecD& th) {
    MlpD::Cache c2;
    const MatD soft =
        opl_masked_log_softmax((actor.forward(th, obs_d, c2) + g) / cfg.gumbel_tau, b.action_masks).array().exp().matrix();
    return dl_dh.cwiseProduct(soft).sum();
  };
  CHECK(remarl_test::relative_error(l.actor_gradient(), remarl_test::numerical_gradient(surrogate, theta0, 1e-6)) <
        2e-3);
}

// ---- MADDPG's original per-agent critics --------------------------------------------------
TEST_CASE("PerAgentQCritic scores joint sample b*N+i with critic i; its gradients match finite differences",
          "[unit][offpolicy]") {
  const remarl::PerAgentQCritic<double> critic(MlpD({kOplS + kOplN * kOplA, 6, 1}, Activation::kTanh), kOplN, kOplS,
                                               kOplA);
  Rng rng(31);
  VecD theta(critic.num_parameters());
  critic.init(theta, rng);
  MatD states(kOplS, 3), obs(kOplO, 3 * kOplN), joint(kOplN * kOplA, 3 * kOplN);
  for (MatD* m : {&states, &obs, &joint})
    for (Index i = 0; i < m->size(); ++i) m->data()[i] = rng.uniform(-1, 1);
  auto q_of = [&](const VecD& th, const MatD& j) {
    decltype(critic)::Workspace ws;
    return VecD(critic.q(th, remarl::JointActionBatch<double>{states, obs, j, kOplN}, ws));
  };
  const VecD q = q_of(theta, joint);
  const MlpD net({kOplS + kOplN * kOplA, 6, 1}, Activation::kTanh);
  const Index P = net.num_parameters();
  for (Index b = 0; b < 3; ++b)
    for (Index i = 0; i < kOplN; ++i) {
      VecD x(kOplS + kOplN * kOplA);
      x << states.col(b), joint.col(b * kOplN + i);
      MlpD::Cache c;
      CHECK(q(b * kOplN + i) == Approx(net.forward(theta.segment(i * P, P), x, c)(0, 0)).epsilon(1e-12));
    }
  VecD dq(q.size());
  for (Index c = 0; c < dq.size(); ++c) dq(c) = 0.3 + 0.1 * static_cast<double>(c);
  decltype(critic)::Workspace ws;
  critic.q(theta, remarl::JointActionBatch<double>{states, obs, joint, kOplN}, ws);
  VecD dtheta = VecD::Zero(theta.size());
  MatD dq_da, dq_da_only;
  critic.backward(theta, ws, dq, dtheta, dq_da);
  critic.backward_actions(theta, ws, dq, dq_da_only);
  CHECK(dq_da_only == dq_da);
  CHECK(remarl_test::relative_error(dtheta, remarl_test::numerical_gradient(
                                                [&](const VecD& th) { return q_of(th, joint).dot(dq); }, theta)) <
        1e-7);
  CHECK(remarl_test::relative_error(dq_da, remarl_test::numerical_gradient_matrix(
                                               [&](const MatD& j) { return q_of(theta, j).dot(dq); }, joint)) < 1e-7);
  CHECK_THROWS_WITH(q_of(theta, joint.leftCols(3)), Catch::Contains("replicas"));
}

TEST_CASE("MADDPG with per-agent critics: each critic fits its own TD target (finite differences)", "[unit][offpolicy]") {
  const OffPolicyConfig cfg = opl_config(OffPolicyStyle::kMaddpg);
  remarl::Recursion<2, remarl::PerAgentMaddpgLearner> re(remarl::maddpg_config(cfg),
                                                         remarl::make_maddpg_per_agent_critic(cfg));
  auto& l = re.learner();
  const ReplayBatch b = opl_batch(13);
  l.set_batch(b);
  const remarl::PerAgentQCritic<double> critic(MlpD(remarl::nn::layer_sizes(kOplS + kOplN * kOplA, cfg.critic_hidden, 1)),
                                               kOplN, kOplS, kOplA);
  const OplReference ref(cfg);
  const MatD next_mu = ref.act(opl_d(l.target_actor_parameters()), opl_d(b.next_observations));
  // Transition t, critic i: joint sample t*N + i of a batch whose joint actions repeat per critic.
  auto replicate = [&](const MatD& agent_actions) {
    const MatD joint = Eigen::Map<const MatD>(agent_actions.data(), kOplN * kOplA, kOplB);
    MatD out(kOplN * kOplA, kOplB * kOplN);
    for (Index t = 0; t < kOplB; ++t)
      for (Index i = 0; i < kOplN; ++i) out.col(t * kOplN + i) = joint.col(t);
    return out;
  };
  const VecD target_critic = opl_d(l.target_critic_parameters());
  auto loss = [&](const VecD& th) {
    decltype(critic)::Workspace w1, w2;
    const VecD q_next = critic.q(target_critic, {opl_d(b.next_states), opl_d(b.next_observations),
                                                 replicate(next_mu), kOplN}, w1);
    const VecD q = critic.q(th, {opl_d(b.states), opl_d(b.observations), replicate(opl_d(b.continuous_actions)), kOplN},
                            w2);
    double sum = 0;  // Σ_i mean_t (Q_i − y_i)²
    for (Index t = 0; t < kOplB; ++t)
      for (Index i = 0; i < kOplN; ++i) {
        const double y = b.rewards(t) + cfg.gamma * (1.0 - b.terminated(t)) * q_next(t * kOplN + i);
        sum += (q(t * kOplN + i) - y) * (q(t * kOplN + i) - y);
      }
    return sum / kOplB;
  };
  const VecD critic0 = opl_d(l.critic_parameters());
  const auto& report = re.update();
  CHECK(remarl_test::relative_error(l.critic_gradient(), remarl_test::numerical_gradient(loss, critic0, 1e-6)) < 2e-3);
  CHECK(report.begin_stats.critic_loss == Approx(loss(critic0) / kOplN).epsilon(1e-4));
  CHECK(report.stats.size() == 2);
}
