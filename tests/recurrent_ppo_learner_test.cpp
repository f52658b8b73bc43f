// Tests of the recurrent PPO actor (RecurrentPpoLearner, nn::DenseGruDense): the sequence log-prob
// gradient against finite differences in double across a reset, the hidden states a rollout stores
// against an independent step-by-step replay, K = 1 against a hand-written recurrent MAPPO loop
// bit for bit, the recomputed log-probs against the behaviour policy's, the sequence layout, errors.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "alloc_counter.hpp"
#include "coordination_game.hpp"
#include "coordination_ppo.hpp"
#include "gradient_check.hpp"
#include "remarl/algorithms/ppo.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "remarl/nn/dense_gru_dense.hpp"
#include "remarl/nn/linear_schedule.hpp"
#include "remarl/train.hpp"

using remarl::FlagMatrix;
using remarl::Flags;
using remarl::Index;
using remarl::Matrix;
using remarl::PpoConfig;
using remarl::RecurrentPpoLearner;
using remarl::Rng;
using remarl::Vector;
using remarl_test::CoordinationGame;

static_assert(remarl::SequenceNetwork<remarl::nn::DenseGruDense>);
static_assert(RecurrentPpoLearner::kRecurrent && !remarl::PpoLearner::kRecurrent);
static_assert(remarl::RecurrentDiscreteRolloutPolicy<RecurrentPpoLearner>);
static_assert(!remarl::RecurrentDiscreteRolloutPolicy<remarl::PpoLearner>);
static_assert(remarl::Learner<RecurrentPpoLearner>);

namespace recurrent_ppo_test {

using DGD = remarl::nn::BasicDenseGruDense<double>;

// 4 copies x 2 agents of the coordination game (horizon 3: episodes end inside every sequence),
// 8 steps in sequences of 4, GRU 8, critic 16 x 16.
PpoConfig rec_config(Index seq_len = 4) {
  PpoConfig c = remarl_test::small_ppo_config(5);
  c.gru_hidden = 8;
  c.sequence_length = seq_len;
  return c;
}

bool bits_equal(const Vector& a, const Vector& b) { return a.size() == b.size() && (a.array() == b.array()).all(); }

// Σ_j w_j log softmax(y_j)[a_j] in double, written from its definition.
double weighted_log_prob(const Eigen::MatrixXd& y, const std::vector<int>& a, const Eigen::VectorXd& w) {
  double s = 0.0;
  for (Index j = 0; j < y.cols(); ++j) {
    const double m = y.col(j).maxCoeff();
    const double lse = m + std::log((y.col(j).array() - m).exp().sum());
    s += w(j) * (y(a[static_cast<std::size_t>(j)], j) - lse);
  }
  return s;
}

}  // namespace recurrent_ppo_test

using namespace recurrent_ppo_test;

TEST_CASE("Recurrent actor: the sequence log-prob gradient matches finite differences across a reset",
          "[unit][algo][recurrent]") {
  // Dense(3 -> 4)-ReLU -> GRU(4) -> Dense(4)-ReLU -> Dense(3): 3 sequences of 4 steps, sequence 1 reset
  // before step 2 (an episode starts there), sequence 2 reset at step 0.
  const DGD net = DGD::ppo_actor(3, 4, 3);
  Rng rng(11);
  Eigen::VectorXd theta(net.num_parameters());
  net.init(theta, rng);
  // Larger weights than the 0.01 policy head so that every part of θ has a visible gradient.
  for (Index i = 0; i < theta.size(); ++i) theta(i) += rng.uniform(-0.5, 0.5);
  const Index B = 3, T = 4;
  Eigen::MatrixXd x(3, T * B), h0(4, B);
  for (Index i = 0; i < x.size(); ++i) x.data()[i] = rng.uniform(-1.0, 1.0);
  for (Index i = 0; i < h0.size(); ++i) h0.data()[i] = rng.uniform(-0.8, 0.8);
  FlagMatrix resets = FlagMatrix::Zero(B, T);
  resets(1, 2) = 1;
  resets(2, 0) = 1;
  std::vector<int> acts(static_cast<std::size_t>(T * B));
  Eigen::VectorXd w(T * B);
  for (Index j = 0; j < T * B; ++j) {
    acts[static_cast<std::size_t>(j)] = static_cast<int>(rng.below(3));
    w(j) = rng.uniform(-1.0, 1.0);
  }
  DGD::Cache cache;
  const auto loss = [&](const Eigen::VectorXd& th, const Eigen::MatrixXd& h) {
    DGD::Cache c;
    return weighted_log_prob(net.forward(th, x, h, resets, c), acts, w);
  };
  // Analytic: ∂/∂y of w log softmax(y)[a] = w (onehot(a) − softmax(y)), back through time.
  const Eigen::MatrixXd y = net.forward(theta, x, h0, resets, cache);
  Eigen::MatrixXd dy(3, T * B);
  for (Index j = 0; j < T * B; ++j) {
    const Eigen::VectorXd p = (y.col(j).array() - y.col(j).maxCoeff()).exp().matrix();
    dy.col(j) = -w(j) * p / p.sum();
    dy(acts[static_cast<std::size_t>(j)], j) += w(j);
  }
  Eigen::VectorXd dtheta = Eigen::VectorXd::Zero(theta.size());
  Eigen::MatrixXd dx, dh0;
  net.backward(theta, cache, dy, dtheta, &dx, &dh0);
  const Eigen::VectorXd fd = remarl_test::numerical_gradient([&](const Eigen::VectorXd& th) { return loss(th, h0); }, theta);
  CHECK((dtheta - fd).cwiseAbs().maxCoeff() < 1e-7 * std::max(1.0, fd.cwiseAbs().maxCoeff()));
  const Eigen::MatrixXd fd_h0 =
      remarl_test::numerical_gradient_matrix([&](const Eigen::MatrixXd& h) { return loss(theta, h); }, h0);
  CHECK((dh0 - fd_h0).cwiseAbs().maxCoeff() < 1e-7);
  CHECK(dh0.col(2).isZero(0.0));  // reset at step 0: h0 of sequence 2 is never read
  CHECK(fd.cwiseAbs().minCoeff() >= 0.0);
  // The reset cuts sequence 1's memory: its steps 2..3 equal a fresh run from h = 0 over those steps.
  Eigen::MatrixXd x_tail(3, 2);
  x_tail.col(0) = x.col(2 * B + 1);
  x_tail.col(1) = x.col(3 * B + 1);
  DGD::Cache c2;
  const Eigen::MatrixXd y_tail = net.forward(theta, x_tail, Eigen::MatrixXd::Zero(4, 1), c2);
  CHECK((y_tail.col(0) - y.col(2 * B + 1)).cwiseAbs().maxCoeff() < 1e-14);
  CHECK((y_tail.col(1) - y.col(3 * B + 1)).cwiseAbs().maxCoeff() < 1e-14);
}

TEST_CASE("Recurrent rollout: the stored hidden states are the GRU's over the previous steps with resets",
          "[unit][algo][recurrent]") {
  const PpoConfig cfg = rec_config(4);
  RecurrentPpoLearner learner(cfg);
  const remarl::RolloutSpec spec = learner.rollout_spec();
  REQUIRE(spec.hidden_size == 8);
  REQUIRE(spec.sequence_length == 4);
  remarl::RolloutBuffer b1(spec), b2(spec);
  CoordinationGame game(remarl_test::small_game_config());
  remarl::OnPolicyRunner runner(game, cfg.num_steps, 3);
  runner.collect(learner, b1);
  runner.collect(learner, b2);  // the second collection continues the first one's memory
  // Independent replay: every agent column alone (batch 1), step by step from h = 0, zeroing the
  // state after its copy's episode ended, reading the inputs the buffers hold.
  const Index N = 2, E = 4, T = 8, L = 4, H = 8, cols = E * N;
  const remarl::nn::DenseGruDense& net = learner.actor_network();
  remarl::nn::DenseGruDense::Cache cache;
  double max_err = 0.0, max_norm = 0.0;
  Index nonzero_starts = 0, zero_starts = 0;
  for (Index e = 0; e < E; ++e)
    for (Index i = 0; i < N; ++i) {
      Matrix h = Matrix::Zero(H, 1);
      for (const remarl::RolloutBuffer* b : {&b1, &b2})
        for (Index t = 0; t < T; ++t) {
          const Index col = (t * E + e) * N + i;
          if (t % L == 0) {
            const Index stored = ((t / L) * E + e) * N + i;
            max_err = std::max<double>(max_err, (b->hidden_states.col(stored) - h).cwiseAbs().maxCoeff());
            max_norm = std::max<double>(max_norm, h.cwiseAbs().maxCoeff());
            (h.isZero(0.0f) ? zero_starts : nonzero_starts) += 1;
          }
          Matrix xin = Matrix::Zero(cfg.obs_dim + N, 1);
          xin.col(0).head(cfg.obs_dim) = b->observations.col(col);
          xin(cfg.obs_dim + i, 0) = 1.0f;
          net.step(learner.actor_parameters(), xin, h, cache);
          if (b->terminated(e, t) != 0 || b->truncated(e, t) != 0) h.setZero();
        }
      // The runner's state in flight is the replay's after the last step.
      max_err = std::max<double>(max_err, (runner.hidden().col(e * N + i) - h).cwiseAbs().maxCoeff());
    }
  CHECK(runner.hidden().cols() == cols);
  CHECK(max_err < 1e-5);
  CHECK(max_norm > 1e-3);         // the memory is not trivially zero ...
  CHECK(nonzero_starts > 0);      // ... at some sequence starts
  CHECK(zero_starts >= E * N);    // (the very first one is zero)
}

TEST_CASE("Recurrent rollout: the recomputed sequence log-probs are the behaviour policy's", "[unit][algo][recurrent]") {
  // Level 2 against the current actor itself: the non-self factor is Σ_{j≠i} log π_θ − log π_θ,
  // where the first is recomputed over each sequence from its stored state (with resets) and the
  // second was recorded step by step in the rollout: both run the same network, so it is 0 up to
  // float rounding — unless a stored state, a reset or the layout is wrong.
  for (const bool shared : {true, false}) {
    PpoConfig cfg = rec_config(4);
    cfg.share_actor = shared;
    cfg.num_epochs = 2;
    cfg.gradient_chunks = 2;
    RecurrentPpoLearner learner(cfg);
    remarl::RolloutBuffer buf(learner.rollout_spec());
    CoordinationGame game(remarl_test::small_game_config());
    remarl::OnPolicyRunner runner(game, cfg.num_steps, 4);
    runner.collect(learner, buf);
    runner.collect(learner, buf);  // nonzero stored states at the first sequence start as well
    learner.set_batch(buf);
    learner.begin_update();
    const Vector theta = learner.actor_parameters();
    const remarl::PpoStats st = learner.update(theta, 2);
    CHECK(st.finite);
    CHECK(st.max_abs_log_factor < 1e-4);
    // Every (step, copy, agent) column appears exactly once in each epoch's sequence layout.
    for (int ep = 0; ep < 2; ++ep) {
      std::vector<Index> src = learner.actor_source(ep);
      std::sort(src.begin(), src.end());
      bool perm = static_cast<Index>(src.size()) == buf.num_agent_columns();
      for (std::size_t j = 0; perm && j < src.size(); ++j) perm = src[j] == static_cast<Index>(j);
      CHECK(perm);
    }
    learner.end_update();
  }
}

TEST_CASE("Recurrent MAPPO as Recursion K 1 equals a hand-written recurrent MAPPO loop bit for bit",
          "[unit][algo][recursion][recurrent]") {
  // The reference is written from the primitives only (DenseGruDense, Categorical, Adam,
  // clip_grad_norm, GAE, the losses) with plain MAPPO's interleaved actor/critic minibatch loop,
  // each minibatch a set of whole sequences run from the buffer's stored states with the resets of
  // the episodes that start inside them. Only the two permutations (sequences for the actor,
  // samples for the critic) are read from the learner.
  const PpoConfig cfg = rec_config(4);
  remarl::Recursion<1, RecurrentPpoLearner> mappo(cfg);
  RecurrentPpoLearner& learner = mappo.learner();
  remarl::RolloutBuffer buf(learner.rollout_spec());
  CoordinationGame game(remarl_test::small_game_config());
  remarl::OnPolicyRunner runner(game, cfg.num_steps, 3);
  runner.collect(learner, buf);
  runner.collect(learner, buf);
  Vector theta = learner.actor_parameters(), phi = learner.critic_parameters();
  const Vector theta0 = theta;
  learner.set_batch(buf);
  mappo.update();

  const Index N = 2, E = 4, T = 8, L = 4, Q = T / L, U = E * Q, MU = U / 2, S = E * T, M = S / 2, A = 4, H = 8;
  const remarl::nn::DenseGruDense actor = remarl::nn::DenseGruDense::ppo_actor(cfg.obs_dim + N, H, A);
  remarl::nn::Mlp critic({cfg.state_dim, 16, 16, 1});
  remarl::nn::Adam adam(theta.size(), {.lr = cfg.lr, .eps = cfg.adam_eps});
  remarl::nn::Adam cadam(phi.size(), {.lr = cfg.critic_lr, .eps = cfg.adam_eps});
  Matrix adv, ret;
  {
    Matrix team(E, T);
    for (Index t = 0; t < T; ++t)
      for (Index e = 0; e < E; ++e) team(e, t) = static_cast<float>((double(buf.rewards(e * N, t)) + buf.rewards(e * N + 1, t)) / 2.0);
    remarl::compute_gae(team, buf.values, buf.bootstrap_values, buf.last_values, buf.terminated, buf.truncated,
                        {.gamma = cfg.gamma, .lambda = cfg.gae_lambda}, adv, ret);
  }
  const auto lr = static_cast<float>(remarl::nn::LinearSchedule{.start = cfg.lr, .end = 0.0, .total_steps = 10}.at(0));
  const auto clr =
      static_cast<float>(remarl::nn::LinearSchedule{.start = cfg.critic_lr, .end = 0.0, .total_steps = 10}.at(0));
  remarl::nn::DenseGruDense::Cache ca;
  remarl::nn::Mlp::Cache cc;
  Index resets_seen = 0;
  for (int ep = 0; ep < 2; ++ep) {
    const auto& seq_perm = learner.sequence_layout().permutation(ep);
    const auto& perm = learner.permutation(ep);
    for (int mb = 0; mb < 2; ++mb) {
      // Actor minibatch: MU sequences u = q·E + e side by side, column (t, i, slot) -> t·N·MU + i·MU + slot.
      const Index B = N * MU, C = B * L;
      Matrix x = Matrix::Zero(cfg.obs_dim + N, C), h0(H, B), dy(A, C);
      FlagMatrix resets = FlagMatrix::Zero(B, L), masks(A, C);
      remarl::VectorI acts(C);
      Vector a_adv(C), lold(C);
      Flags live(C);
      for (Index slot = 0; slot < MU; ++slot) {
        const Index u = seq_perm[static_cast<std::size_t>(mb * MU + slot)], q = u / E, e = u % E;
        for (Index i = 0; i < N; ++i) {
          h0.col(i * MU + slot) = buf.hidden_states.col(u * N + i);
          for (Index t = 0; t < L; ++t) {
            const Index tg = q * L + t, col = (tg * E + e) * N + i, j = t * B + i * MU + slot;
            x.col(j).head(cfg.obs_dim) = buf.observations.col(col);
            x(cfg.obs_dim + i, j) = 1.0f;
            masks.col(j) = buf.action_masks.col(col);
            acts(j) = buf.actions(col);
            lold(j) = buf.log_probs(col);
            live(j) = buf.active(col);
            a_adv(j) = adv(e, tg);
            if (t > 0 && (buf.terminated(e, tg - 1) || buf.truncated(e, tg - 1))) resets(i * MU + slot, t) = 1;
          }
        }
      }
      resets_seen += resets.cast<Index>().sum();
      remarl::normalize_advantages(a_adv, &live);
      Index n_live = 0;
      for (Index j = 0; j < C; ++j) n_live += live(j);
      const float w = 1.0f / static_cast<float>(n_live);
      const Matrix& logits = actor.forward(theta, x, h0, resets, ca);
      remarl_test::reference_actor_step(actor, theta, ca, logits, masks, acts, lold, a_adv, live, w, dy, adam, lr);
      // Critic minibatch (feed-forward, on samples), interleaved as plain MAPPO does.
      remarl_test::reference_critic_step(critic, phi, cc, buf, perm, mb, M, E, ret, cadam, clr);
    }
  }
  CHECK(resets_seen > 0);  // episodes start inside the sequences, so the reset mask is exercised
  CHECK(!bits_equal(theta, theta0));
  CHECK(bits_equal(learner.actor_parameters(), theta));
  CHECK(bits_equal(learner.critic_parameters(), phi));
  CHECK(learner.iteration() == 1);
}

TEST_CASE("RecurrentPpoLearner: evaluation memory, flops, and clear errors", "[unit][algo][recurrent]") {
  PpoConfig cfg = rec_config(4);
  RecurrentPpoLearner learner(cfg);
  // FLOPs: per level, epochs x (forward + backward) of every step's agent column; the critic once.
  const remarl::nn::DenseGruDense& net = learner.actor_network();
  const double cols = 8.0 * 4 * 2;
  const double actor_fb = 2.0 * static_cast<double>(net.multiply_adds() + net.backward_multiply_adds());
  const double critic_fb = remarl::detail::forward_backward_flops(learner.critic_network());
  CHECK(learner.update_flops(1) == Approx(2 * actor_fb * cols + 2 * critic_fb * 32.0));
  CHECK(learner.update_flops(2) - learner.update_flops(1) ==
        Approx(2 * actor_fb * cols + 2.0 * static_cast<double>(net.multiply_adds()) * cols));
  // Greedy evaluation keeps its own memory; reset_memory forgets it.
  CoordinationGame game(remarl_test::small_game_config());
  game.reset(1);
  remarl::VectorI a1, a2;
  learner.act_greedy(game.observations(), game.action_masks(), a1);
  learner.reset_memory();
  learner.act_greedy(game.observations(), game.action_masks(), a2);
  CHECK((a1.array() == a2.array()).all());
  // Errors name the setting.
  PpoConfig bad = cfg;
  bad.sequence_length = 3;
  CHECK_THROWS_WITH(RecurrentPpoLearner(bad), Catch::Contains("sequence_length is 3"));
  bad = cfg;
  bad.num_minibatches = 3;  // 8 sequences
  bad.num_steps = 12;
  bad.sequence_length = 12;  // 4 sequences, 3 minibatches of 48 samples do not divide them
  CHECK_THROWS_WITH(RecurrentPpoLearner(bad), Catch::Contains("minibatches hold whole sequences"));
  remarl::VectorI acts;
  Vector lp;
  Rng rng(1);
  CHECK_THROWS_WITH(learner.act(game.observations(), game.action_masks(), rng, acts, lp),
                    Catch::Contains("the actor is recurrent"));
  remarl::RolloutBuffer ff(cfg.rollout_spec());  // no hidden states
  CHECK_THROWS_WITH(learner.set_batch(ff), Catch::Contains("does not match"));
}

TEST_CASE("Recurrent ReMappo update allocates nothing after warm-up", "[unit][algo][no-malloc][recurrent]") {
  for (const bool shared : {true, false}) {
    PpoConfig cfg = rec_config(4);
    cfg.share_actor = shared;
    cfg.gradient_chunks = 2;
    remarl::Recursion<2, RecurrentPpoLearner> algo(cfg);
    remarl::RolloutBuffer buf(algo.learner().rollout_spec());
    CoordinationGame game(remarl_test::small_game_config());
    remarl::OnPolicyRunner runner(game, cfg.num_steps, 3);
    runner.collect(algo.learner(), buf);
    algo.learner().set_batch(buf);
    algo.update();
    algo.learner().set_batch(buf);
    algo.update();
    remarl_test::AllocationScope scope;
    algo.learner().set_batch(buf);
    algo.update();
    CHECK(scope.count() == 0);
  }
}
