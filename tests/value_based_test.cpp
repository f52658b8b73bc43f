// Tests of remarl/algorithms/value_based.hpp (IQL, VDN, QMIX), epsilon_greedy.hpp and the QMIX
// mixer's monotonicity: TD targets on hand-made two-step episodes (terminal and truncated ends)
// against an independent step-by-step evaluation, VDN's sum, gradients against central finite
// differences in double, masked argmax everywhere, checkpoints.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <set>

#include "coordination_game.hpp"
#include "remarl/algorithms/value_based.hpp"
#include "remarl/recursion/recursion.hpp"
#include "remarl/train/checkpoint.hpp"
#include "remarl/train/episode_runner.hpp"

namespace value_based_test {

using remarl::EpisodeBatch;
using remarl::FlagMatrix;
using remarl::Index;
using remarl::ValueMixing;
using Learner = remarl::BasicValueBasedLearner<double>;
using VecD = Eigen::VectorXd;
using MatD = Eigen::MatrixXd;

constexpr Index kN = 2, kD = 3, kS = 2, kA = 3, kT = 2, kB = 2, kH = 5;

remarl::ValueBasedConfig config(ValueMixing m, bool double_q = false) {
  return remarl::ValueBasedConfig{.mixing = m, .num_agents = kN, .obs_dim = kD, .state_dim = kS, .n_actions = kA,
                                  .max_episode_steps = kT, .hidden = kH, .mixer_embed = 3, .mixer_hidden = 4,
                                  .mixer_init_scale = 0.7, .gamma = 0.9, .lr = 1e-2, .double_q = double_q,
                                  .buffer_capacity = 4, .batch_size = kB, .seed = 5};
}

/// Two hand-made episodes of two steps: b = 0 terminates at t = 1, b = 1 is truncated at t = 1
/// (its final observation at t = 2 is bootstrapped from). Random observations and states.
EpisodeBatch two_episodes() {
  remarl::EpisodeSpec spec{.capacity = 4, .max_steps = kT, .num_envs = 1, .num_agents = kN, .obs_dim = kD,
                           .state_dim = kS, .n_actions = kA};
  EpisodeBatch b(spec, kB);
  remarl::Rng rng(11);
  for (Index c = 0; c < b.observations.size(); ++c) b.observations.data()[c] = static_cast<float>(rng.normal());
  for (Index c = 0; c < b.states.size(); ++c) b.states.data()[c] = static_cast<float>(rng.normal());
  b.action_masks.setOnes();
  const int acts[] = {0, 2, 1, 1, 2, 0, 1, 2};  // (t·B + b)·N + i
  for (Index k = 0; k < 8; ++k) b.actions(k) = acts[k];
  b.rewards << 0.3f, 0.1f, 1.0f, 0.2f;  // t·B + b
  b.terminated << 0, 0, 1, 0;           // episode 0 ends in a terminal state at t = 1
  b.filled.setOnes();
  b.lengths << 2, 2;
  b.max_length = 2;
  return b;
}

/// Q_i(τ_t) of sequence (b, i) at every stored step t = 0..T, by running the network step by step
/// from a zero state (independent of the learner's batching and time-major indexing).
MatD sequence_q(const Learner& l, const VecD& theta, const EpisodeBatch& batch, Index b, Index i) {
  const auto& net = l.network();
  Learner::QNetwork::Cache cache;
  MatD h = MatD::Zero(kH, 1), out(kA, kT + 1);
  for (Index t = 0; t <= kT; ++t) {
    MatD x = MatD::Zero(kD + kN, 1);
    x.topRows(kD) = batch.observations.col((t * kB + b) * kN + i).cast<double>();
    x(kD + i, 0) = 1.0;
    out.col(t) = net.step(theta.head(l.num_agent_parameters()), x, h, cache);
  }
  return out;
}

/// max over the available actions of column t of q (written out, independent of masked_argmax).
double avail_max(const MatD& q, const FlagMatrix& masks, Index mask_col, Index t) {
  double best = -1e300;
  for (Index a = 0; a < kA; ++a)
    if (masks(a, mask_col) != 0 && q(a, t) > best) best = q(a, t);
  return best;
}

Index avail_argmax(const MatD& q, const FlagMatrix& masks, Index mask_col, Index t) {
  Index best = -1;
  for (Index a = 0; a < kA; ++a)
    if (masks(a, mask_col) != 0 && (best < 0 || q(a, t) > q(best, t))) best = a;
  return best;
}

void perturb_target(Learner& l) {
  remarl::Rng rng(99);
  for (Index k = 0; k < l.target_parameters().size(); ++k) l.target_parameters()(k) += 0.3 * rng.normal();
}


TEST_CASE("masked_argmax and epsilon_greedy never choose an unavailable action", "[unit][offpolicy]") {
  Eigen::MatrixXf q(4, 3);
  q << 9, 1, 5,  //
      2, 8, 5,   //
      3, 7, std::nanf(""), 1, 0, 4;
  FlagMatrix m = FlagMatrix::Ones(4, 3);
  m(0, 0) = 0;  // the largest value of column 0 is unavailable
  m(1, 1) = 0;
  m(2, 2) = 0;  // a NaN that is unavailable is ignored
  CHECK(remarl::masked_argmax(q, m, 0) == 2);
  CHECK(remarl::masked_argmax(q, m, 1) == 2);
  CHECK(remarl::masked_argmax(q, m, 2) == 0);  // tie 5 vs 5: the lowest index
  CHECK(remarl::masked_max(q, m, 0) == 3.0f);
  FlagMatrix none = FlagMatrix::Zero(4, 3);
  REQUIRE_THROWS_WITH(remarl::masked_argmax(q, none, 0), Catch::Matchers::Contains("no available action"));
  remarl::Rng rng(3);
  remarl::VectorI a;
  std::set<int> seen;
  for (int rep = 0; rep < 400; ++rep) {
    remarl::epsilon_greedy(q, m, 1.0, rng, a);
    for (Index c = 0; c < 3; ++c) REQUIRE(m(a(c), c) == 1);
    seen.insert(a(0));
  }
  CHECK(seen == std::set<int>{1, 2, 3});  // ε = 1: every available action of column 0 is drawn
  remarl::epsilon_greedy(q, m, 0.0, rng, a);
  CHECK(a(0) == 2);
  CHECK(a(1) == 2);
}

TEST_CASE("Value-based TD targets on two-step episodes: termination stops, truncation bootstraps",
          "[unit][offpolicy]") {
  for (const auto mixing : {ValueMixing::kIql, ValueMixing::kVdn, ValueMixing::kQmix}) {
    for (const bool double_q : {false, true}) {
      DYNAMIC_SECTION(remarl::mixing_name(mixing) << (double_q ? " double-Q" : "")) {
        Learner l(config(mixing, double_q));
        perturb_target(l);  // θ⁻ ≠ θ, so the wrong network would be caught
        EpisodeBatch batch = two_episodes();
        const VecD theta = l.policies(), target = l.target_parameters();
        // Hide each agent's best target action at step 1 of episode 0 (the bootstrap of t = 0).
        for (Index i = 0; i < kN; ++i) {
          const MatD qt = sequence_q(l, target, batch, 0, i);
          const MatD qo = sequence_q(l, theta, batch, 0, i);
          const MatD& chooser = double_q ? qo : qt;
          Index best = 0;
          for (Index a = 1; a < kA; ++a)
            if (chooser(a, 1) > chooser(best, 1)) best = a;
          batch.action_masks(best, (1 * kB + 0) * kN + i) = 0;
        }
        VecD grad = VecD::Zero(theta.size());
        l.loss_and_gradient(theta, batch, grad);
        const auto& ws = l.workspace();
        const double gamma = 0.9, scale = 10.0;
        // v'_i(t, b) by hand: the (double-Q: online) masked argmax at t + 1, valued by the target.
        MatD v(kN, kT * kB), taken(kN, kT * kB);
        for (Index b = 0; b < kB; ++b)
          for (Index i = 0; i < kN; ++i) {
            const MatD qt = sequence_q(l, target, batch, b, i);
            const MatD qo = sequence_q(l, theta, batch, b, i);
            for (Index t = 0; t < kT; ++t) {
              const Index next_col = ((t + 1) * kB + b) * kN + i, j = t * kB + b;
              v(i, j) = double_q ? qt(avail_argmax(qo, batch.action_masks, next_col, t + 1), t + 1)
                                 : avail_max(qt, batch.action_masks, next_col, t + 1);
              taken(i, j) = qo(batch.actions((t * kB + b) * kN + i), t);
            }
          }
        CHECK((ws.q_taken - taken).cwiseAbs().maxCoeff() < 1e-12);
        for (Index t = 0; t < kT; ++t)
          for (Index b = 0; b < kB; ++b) {
            const Index j = t * kB + b;
            const bool terminal = (b == 0 && t == 1);
            const double r = scale * static_cast<double>(batch.rewards(j));
            if (mixing == ValueMixing::kIql) {
              for (Index i = 0; i < kN; ++i)
                CHECK(ws.targets(i, j) == Approx(r + (terminal ? 0.0 : gamma * v(i, j))).epsilon(1e-12));
            } else if (mixing == ValueMixing::kVdn) {
              CHECK(ws.targets(0, j) == Approx(r + (terminal ? 0.0 : gamma * v.col(j).sum())).epsilon(1e-12));
              // VDN's Q_tot is the plain sum of the chosen utilities.
              CHECK(ws.q_tot(j) == Approx(taken.col(j).sum()).epsilon(1e-12));
            } else {
              remarl::QmixMixer<double>::Workspace mw;
              const MatD s_next = batch.states.col((t + 1) * kB + b).cast<double>();
              const VecD mix_t = target.tail(l.num_parameters() - l.num_agent_parameters());
              const double f = l.mixer().forward(mix_t, s_next, v.col(j), mw)(0);
              CHECK(ws.targets(0, j) == Approx(r + (terminal ? 0.0 : gamma * f)).epsilon(1e-12));
            }
          }
        // The truncated episode's last step bootstraps from its final observation, not zero.
        if (mixing != ValueMixing::kIql)
          CHECK(std::abs(ws.targets(0, 1 * kB + 1) - scale * batch.rewards(1 * kB + 1)) > 1e-6);
      }
    }
  }
}

TEST_CASE("Value-based loss gradients match central finite differences (double)", "[unit][offpolicy]") {
  for (const auto mixing : {ValueMixing::kIql, ValueMixing::kVdn, ValueMixing::kQmix}) {
    DYNAMIC_SECTION(remarl::mixing_name(mixing)) {
      Learner l(config(mixing));
      perturb_target(l);
      EpisodeBatch batch = two_episodes();
      batch.filled(1 * kB + 0) = 1;
      // A shorter second episode: step 1 of b = 1 is padding and must carry no gradient.
      batch.filled(1 * kB + 1) = 0;
      const VecD theta = l.policies();
      VecD grad = VecD::Zero(theta.size()), scratch = grad;
      l.loss_and_gradient(theta, batch, grad);
      const Index P = theta.size();
      double worst = 0;
      for (Index k = 0; k < P; k += std::max<Index>(1, P / 60)) {
        const double h = 1e-6;
        VecD tp = theta, tm = theta;
        tp(k) += h;
        tm(k) -= h;
        scratch.setZero();
        const double fp = l.loss_and_gradient(tp, batch, scratch).loss;
        const double fm = l.loss_and_gradient(tm, batch, scratch).loss;
        const double fd = (fp - fm) / (2 * h);
        worst = std::max(worst, std::abs(fd - grad(k)) / std::max(1.0, std::abs(fd)));
      }
      if (mixing == ValueMixing::kQmix) {
        // Every mixer coordinate as well.
        for (Index k = l.num_agent_parameters(); k < P; ++k) {
          const double h = 1e-6;
          VecD tp = theta, tm = theta;
          tp(k) += h;
          tm(k) -= h;
          scratch.setZero();
          const double fd = (l.loss_and_gradient(tp, batch, scratch).loss - l.loss_and_gradient(tm, batch, scratch).loss) / (2 * h);
          worst = std::max(worst, std::abs(fd - grad(k)) / std::max(1.0, std::abs(fd)));
        }
      }
      CHECK(worst < 1e-6);
      CHECK(grad.norm() > 0);
    }
  }
}

TEST_CASE("QmixMixer with the paper's init is monotonic in every utility, and its gradients are exact",
          "[unit][offpolicy]") {
  const Index N = 3, S = 4, E = 8, H = 16, J = 40;
  const remarl::QmixMixer<double> mix(N, S, E, H);
  for (const double scale : {1e-3, 1.0}) {
    VecD theta(mix.num_parameters());
    remarl::Rng rng(21);
    mix.init_orthogonal(theta, rng, scale);
    // init_orthogonal: zero biases, kernels of gain `scale` (first hypernetwork layer: W Wᵀ = scale² I).
    if (scale == 1e-3) CHECK(theta.cwiseAbs().maxCoeff() <= 1e-3 + 1e-12);
    MatD s(S, J), q(N, J);
    for (Index c = 0; c < s.size(); ++c) s.data()[c] = 3 * rng.normal();
    for (Index c = 0; c < q.size(); ++c) q.data()[c] = 5 * rng.normal();
    remarl::QmixMixer<double>::Workspace ws;
    mix.forward(theta, s, q, ws);
    VecD dtheta = VecD::Zero(theta.size());
    MatD dq;
    mix.backward(theta, ws, VecD::Ones(J), dtheta, dq);
    CHECK(dq.minCoeff() >= 0.0);  // ∂Q_tot/∂Q_i ≥ 0 for every state: monotonic
    // ∂Q_tot/∂q against central differences, per column, relative to the weights' size.
    double worst = 0;
    for (Index j = 0; j < N; ++j) {
      MatD qp = q, qm = q;
      const double h = 1e-5;
      qp.row(j).array() += h;
      qm.row(j).array() -= h;
      remarl::QmixMixer<double>::Workspace w2;
      const VecD fp = mix.forward(theta, s, qp, w2);
      const VecD fm = mix.forward(theta, s, qm, w2);
      worst = std::max(worst, ((fp - fm) / (2 * h) - dq.row(j).transpose()).cwiseAbs().maxCoeff() /
                                  std::max(1e-12, dq.row(j).cwiseAbs().maxCoeff()));
    }
    CHECK(worst < 1e-5);
  }
}

TEST_CASE("Value-based acting never picks an unavailable action, even the one with the largest Q",
          "[unit][offpolicy]") {
  auto c = config(ValueMixing::kQmix);
  remarl::ValueBasedLearner l(c);
  // The head's bias is the last n_actions entries of the agent network: make action 0 dominant.
  l.parameters()(l.num_agent_parameters() - kA) = 1e3f;
  const Index cols = 4 * kN;
  remarl::Matrix obs = remarl::Matrix::Random(kD, cols), hidden;
  FlagMatrix masks = FlagMatrix::Ones(kA, cols);
  for (Index col = 0; col < cols; col += 2) masks(0, col) = 0;
  remarl::Rng rng(8);
  remarl::VectorI a;
  for (const double eps : {0.0, 0.5, 1.0}) {
    for (int rep = 0; rep < 50; ++rep) {
      l.act(obs, masks, eps, rng, hidden, a);
      for (Index col = 0; col < cols; ++col) REQUIRE(masks(a(col), col) == 1);
    }
  }
  l.act(obs, masks, 0.0, rng, hidden, a);
  for (Index col = 1; col < cols; col += 2) CHECK(a(col) == 0);  // greedy picks it where it is available
  l.reset_memory();
  l.act_greedy(obs, masks, a);
  for (Index col = 0; col < cols; ++col) CHECK((col % 2 == 0 ? a(col) != 0 : a(col) == 0));
}

TEST_CASE("Value-based learner: checkpoint and restore give the same next step; K >= 2 is refused",
          "[unit][offpolicy]") {
  const EpisodeBatch batch = two_episodes();
  auto c = config(ValueMixing::kQmix);
  c.target_update_interval = 2;
  remarl::ValueBasedLearner a(c);
  for (int k = 0; k < 3; ++k) {
    a.set_batch(batch);
    a.update(a.policies(), 1);
    a.finish_update();
  }
  CHECK(a.updates() == 3);
  CHECK(a.target_parameters() != a.policies());  // copied at update 2, trained since
  remarl::CheckpointWriter w;
  a.save(w, "vb/");
  const remarl::CheckpointReader r(w.bytes(), "memory");
  remarl::ValueBasedLearner b(c);
  b.load(r, "vb/");
  const auto snapshot = a.state();
  a.set_batch(batch);
  b.set_batch(batch);
  const auto sa = a.update(a.policies(), 1);
  const auto sb = b.update(b.policies(), 1);
  CHECK(sa.loss == sb.loss);
  CHECK(a.policies() == b.policies());
  a.finish_update();
  CHECK(a.target_parameters() == a.policies());  // update 4: hard copy
  a.restore(snapshot);
  a.set_batch(batch);
  a.update(a.policies(), 1);
  CHECK(a.policies() == b.policies());
  REQUIRE_THROWS_WITH(a.update(a.policies(), 2), Catch::Matchers::Contains("no recursive form"));
  // The Learner contract: Recursion<1, …> runs the plain step.
  remarl::Recursion<1, remarl::ValueBasedLearner> rec(c);
  rec.learner().set_batch(batch);
  rec.update();
  CHECK(rec.learner().grad_steps() == 1);
  auto bad = c;
  bad.mixing = ValueMixing::kVdn;
  remarl::ValueBasedLearner v(bad);
  REQUIRE_THROWS_WITH(v.load(r, "vb/"), Catch::Matchers::Contains("mixing' is 2"));
}

TEST_CASE("EpisodeRunner counts batched steps and transitions apart and rounds a transition budget up",
          "[unit][offpolicy]") {
  const remarl_test::CoordinationGame::Config g{.num_envs = 3, .num_agents = 2, .contexts = 2, .n_actions = 3,
                                                .horizon = 2, .terminate_on_miscoordination = false};
  remarl_test::CoordinationGame game(g);
  remarl::ValueBasedLearner learner(remarl::ValueBasedConfig{
      .num_agents = 2, .obs_dim = game.obs_dim(), .state_dim = game.state_dim(), .n_actions = 3,
      .max_episode_steps = 2, .hidden = 4, .mixer_embed = 2, .mixer_hidden = 2, .buffer_capacity = 16,
      .batch_size = 2, .epochs = 3, .learning_starts = 12, .seed = 1});
  remarl::EpisodeRunner runner(game, learner, 4);
  // 7 transitions from 3 copies: ceil(7 / 3) = 3 batched steps, 9 transitions: below
  // learning_starts (12 env steps), so no gradient step.
  auto st = runner.run(learner, remarl::Transitions{7});
  CHECK(runner.env_steps() == 9);
  CHECK(st.episodes.env_steps == 9);
  CHECK(st.gradient_steps == 0);
  // 2 batched steps: 6 transitions, 15 in all (>= 12; 6 whole 2-step episodes stored): 3 epochs.
  st = runner.run(learner, remarl::BatchedSteps{2});
  CHECK(runner.env_steps() == 15);
  CHECK(st.episodes.env_steps == 6);
  CHECK(st.gradient_steps == 3);
}

}  // namespace value_based_test
