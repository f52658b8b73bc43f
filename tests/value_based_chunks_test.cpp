// Tests of the value-based learners' gradient chunks (ValueBasedConfig::gradient_chunks,
// set_communicator): one chunk is the one-pass step the learner took before chunks existed
// (transcribed below from the public pieces: the Q network, the mixers, masked_argmax, the clip
// and Adam), two chunks give the exact (double, finite-difference-checked) gradient up to float
// rounding, and QMIX over two thread "ranks" is bit-identical to one process with each rank
// computing and sending only its half of the chunk gradients.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <algorithm>
#include <cstddef>
#include <string>
#include <vector>

#include "counting_communicator.hpp"
#include "remarl/algorithms/value_based.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "thread_communicator.hpp"

namespace value_based_chunks_test {

using remarl::EpisodeBatch;
using remarl::Index;
using remarl::ValueMixing;
using Vec = remarl::Vector;
using Mat = remarl::Matrix;

constexpr Index kN = 3, kD = 4, kS = 5, kA = 4, kT = 5, kB = 6, kH = 8;

remarl::ValueBasedConfig config(ValueMixing m, double max_grad_norm) {
  return remarl::ValueBasedConfig{.mixing = m, .num_agents = kN, .obs_dim = kD, .state_dim = kS, .n_actions = kA,
                                  .max_episode_steps = kT, .hidden = kH, .mixer_embed = 3, .mixer_hidden = 6,
                                  .mixer_init_scale = 0.5, .gamma = 0.9, .lr = 1e-2, .max_grad_norm = max_grad_norm,
                                  .target_update_interval = 2, .buffer_capacity = 8, .batch_size = kB, .seed = 3};
}

/// B episodes laid out as EpisodeBuffer::sample writes them (time-major): random lengths 1..T,
/// even episodes terminated, odd ones truncated (their step `length` holds the final
/// observation), random observations, states, rewards and masks (every column keeps an
/// available action, the taken one is available); padding as the buffer pads (zeros, all
/// actions available, filled 0).
EpisodeBatch random_batch(std::uint64_t seed) {
  const remarl::EpisodeSpec spec{.capacity = 8, .max_steps = kT, .num_envs = 1, .num_agents = kN, .obs_dim = kD,
                                 .state_dim = kS, .n_actions = kA};
  EpisodeBatch b(spec, kB);
  remarl::Rng rng(seed);
  b.max_length = 0;
  for (Index e = 0; e < kB; ++e) {
    const auto len = static_cast<Index>(1 + rng.below(kT));
    b.lengths(e) = static_cast<int>(len);
    b.max_length = std::max(b.max_length, len);
    for (Index t = 0; t <= kT; ++t) {
      b.states.col(t * kB + e).setZero();
      if (t <= len)
        for (Index r = 0; r < kS; ++r) b.states(r, t * kB + e) = static_cast<float>(rng.normal());
      for (Index i = 0; i < kN; ++i) {
        const Index col = (t * kB + e) * kN + i;
        b.observations.col(col).setZero();
        b.action_masks.col(col).setOnes();
        if (t > len) continue;
        for (Index r = 0; r < kD; ++r) b.observations(r, col) = static_cast<float>(rng.normal());
        for (Index a = 0; a < kA; ++a) b.action_masks(a, col) = rng.uniform() < 0.6 ? 1 : 0;
        b.action_masks(static_cast<Index>(rng.below(kA)), col) = 1;
      }
    }
    for (Index t = 0; t < kT; ++t) {
      const Index j = t * kB + e;
      const bool on = t < len;
      b.filled(j) = on ? 1 : 0;
      b.terminated(j) = on && t + 1 == len && e % 2 == 0 ? 1 : 0;
      b.rewards(j) = on ? static_cast<float>(rng.uniform(-1.0, 1.0)) : 0.0f;
      for (Index i = 0; i < kN; ++i) {
        const Index col = (t * kB + e) * kN + i;
        int a = 0;
        if (on)
          do a = static_cast<int>(rng.below(kA));
          while (b.action_masks(a, col) == 0);
        b.actions(col) = a;
      }
    }
  }
  return b;
}

/// What the one-pass step computed.
struct OnePass {
  Vec grad;
  double loss = 0;
};

/// The learner's gradient step as it was before gradient chunks (one pass over the whole
/// batch), written out here through the public pieces in the same float operations and order:
/// the reference a one-chunk learner must reproduce bit for bit.
OnePass one_pass(const remarl::ValueBasedLearner& l, const Vec& theta, const Vec& target, const EpisodeBatch& batch) {
  const remarl::ValueBasedConfig& cfg = l.config();
  const Index B = batch.batch_size(), N = cfg.num_agents, L = batch.max_length, S = L + 1, A = cfg.n_actions;
  const Index BN = B * N, cols = S * BN, lb = L * B, D = cfg.obs_dim;
  const Index pa = l.num_agent_parameters(), pm = l.num_parameters() - pa;
  OnePass out;
  out.grad = Vec::Zero(l.num_parameters());
  Mat x(cfg.input_size(), cols);
  x.topRows(D) = batch.observations.leftCols(cols);
  x.bottomRows(N).setZero();
  for (Index c = 0; c < cols; ++c) x(D + c % N, c) = 1.0f;
  const Mat h0 = Mat::Zero(cfg.hidden, BN);
  remarl::ValueBasedLearner::QNetwork::Cache cache, target_cache;
  const Mat q = l.network().forward(theta.head(pa), x, h0, cache);
  const Mat qt = l.network().forward(target.head(pa), x, h0, target_cache);
  Mat taken(N, lb), v_next(N, lb);
  for (Index t = 0; t < L; ++t)
    for (Index b = 0; b < B; ++b)
      for (Index i = 0; i < N; ++i) {
        const Index col = (t * B + b) * N + i, next = col + BN, j = t * B + b;
        taken(i, j) = q(batch.actions(col), col);
        v_next(i, j) = qt(remarl::masked_argmax(qt, batch.action_masks, next), next);
      }
  double filled = 0;
  for (Index j = 0; j < lb; ++j) filled += batch.filled(j) != 0 ? 1.0 : 0.0;
  const float gamma = static_cast<float>(cfg.gamma), scale = static_cast<float>(cfg.reward_scale);
  const auto discount = [&](Index j) { return batch.terminated(j) != 0 ? 0.0f : gamma; };
  Mat dq = Mat::Zero(N, lb);
  double loss = 0;
  if (cfg.mixing == ValueMixing::kIql) {
    const double m = filled * static_cast<double>(N);
    for (Index j = 0; j < lb; ++j)
      for (Index i = 0; i < N; ++i) {
        const float y = scale * batch.rewards(j) + discount(j) * v_next(i, j);
        if (batch.filled(j) == 0) continue;
        const float d = taken(i, j) - y;
        loss += static_cast<double>(d) * static_cast<double>(d);
        dq(i, j) = static_cast<float>(2.0 / m) * d;
      }
    out.loss = loss / m;
  } else {
    remarl::VdnMixer<float> vdn;
    remarl::VdnMixer<float>::Workspace vdn_ws;
    remarl::QmixMixer<float>::Workspace mix_ws, mix_target_ws;
    Vec q_tot, next_tot;
    if (cfg.mixing == ValueMixing::kVdn) {
      q_tot = vdn.forward(Vec(), Mat(), taken, vdn_ws);
      next_tot = v_next.colwise().sum().transpose();
    } else {
      const Mat s_now = batch.states.leftCols(lb), s_next = batch.states.middleCols(B, lb);
      next_tot = l.mixer().forward(target.tail(pm), s_next, v_next, mix_target_ws);
      q_tot = l.mixer().forward(theta.tail(pm), s_now, taken, mix_ws);
    }
    Vec dq_tot = Vec::Zero(lb);
    for (Index j = 0; j < lb; ++j) {
      const float y = scale * batch.rewards(j) + discount(j) * next_tot(j);
      if (batch.filled(j) == 0) continue;
      const float d = q_tot(j) - y;
      loss += static_cast<double>(d) * static_cast<double>(d);
      dq_tot(j) = static_cast<float>(2.0 / filled) * d;
    }
    out.loss = loss / filled;
    if (cfg.mixing == ValueMixing::kVdn) {
      vdn.backward(Vec(), vdn_ws, dq_tot, Eigen::Ref<Vec>(out.grad.head(0)), dq);
    } else {
      auto dmix = out.grad.tail(pm);
      l.mixer().backward(theta.tail(pm), mix_ws, dq_tot, dmix, dq);
    }
  }
  Mat dq_all = Mat::Zero(A, cols);
  for (Index t = 0; t < L; ++t)
    for (Index b = 0; b < B; ++b)
      for (Index i = 0; i < N; ++i) {
        const Index col = (t * B + b) * N + i;
        dq_all(batch.actions(col), col) += dq(i, t * B + b);
      }
  auto dagent = out.grad.head(pa);
  l.network().backward(theta.head(pa), cache, dq_all, dagent);
  return out;
}

TEST_CASE("Value-based learner with one gradient chunk takes the one-pass step of before, bit for bit",
          "[unit][offpolicy]") {
  for (const auto mixing : {ValueMixing::kIql, ValueMixing::kVdn, ValueMixing::kQmix}) {
    for (const double clip : {1e3, 1e-2}) {  // no clip, and a clip on every step
      DYNAMIC_SECTION(remarl::mixing_name(mixing) << " max_grad_norm " << clip) {
        remarl::ValueBasedLearner l(config(mixing, clip));
        Vec theta = l.policies(), target = l.target_parameters();
        remarl::nn::Adam adam(theta.size(), remarl::nn::AdamConfig{.lr = l.config().lr, .eps = l.config().adam_eps});
        for (int k = 0; k < 4; ++k) {
          const EpisodeBatch batch = random_batch(40 + static_cast<std::uint64_t>(k));
          l.set_batch(batch);
          const remarl::ValueBasedStats st = l.update(l.policies(), 1);
          l.finish_update();
          OnePass ref = one_pass(l, theta, target, batch);
          const double norm = remarl::nn::clip_grad_norm({Eigen::Ref<Vec>(ref.grad)}, clip);
          adam.step(theta, ref.grad);
          if ((k + 1) % 2 == 0) target = theta;  // target_update_interval 2
          INFO("update " << k);
          CHECK(st.loss == ref.loss);
          CHECK(st.grad_norm == norm);
          CHECK((clip < 1 ? norm > clip : norm < clip));  // the clip path is (or is not) taken
          REQUIRE(l.policies() == theta);
          REQUIRE(l.target_parameters() == target);
        }
      }
    }
  }
}

TEST_CASE("Value-based gradient chunks give the exact gradient up to float rounding, as one chunk does",
          "[unit][offpolicy]") {
  // Reference: the double-precision learner's one-pass gradient at the same θ and θ⁻ (checked
  // against central finite differences in value_based_test.cpp). Float's unit roundoff is
  // u = 6e-8 and an entry of the gradient sums at most S·B·N = 108 column terms (each through a
  // 6-step GRU, a mixer and a few products), so the first-order rounding bound of such a sum is
  // about 108·u ≈ 6.5e-6 relative to the terms' magnitudes: a tolerance of 1e-5 of ‖g‖∞. (Measured:
  // 0.6-1.3e-7 for one, two and four chunks.) Any wrong or missing term — a chunk that dropped an
  // episode, a per-chunk normaliser, a mis-indexed mask — moves entries by O(1) relative.
  constexpr double kTol = 1e-5;
  for (const auto mixing : {ValueMixing::kIql, ValueMixing::kVdn, ValueMixing::kQmix}) {
    DYNAMIC_SECTION(remarl::mixing_name(mixing)) {
      const remarl::ValueBasedConfig cfg = config(mixing, 1e9);  // no clip: the raw sum is compared
      const EpisodeBatch batch = random_batch(7);
      remarl::ValueBasedLearner one(cfg);
      remarl::Rng rng(5);
      for (Index k = 0; k < one.target_parameters().size(); ++k)
        one.target_parameters()(k) += static_cast<float>(0.2 * rng.normal());  // θ⁻ ≠ θ
      remarl::BasicValueBasedLearner<double> exact(cfg);
      exact.parameters() = one.policies().cast<double>();
      exact.target_parameters() = one.target_parameters().cast<double>();
      Eigen::VectorXd g_exact = Eigen::VectorXd::Zero(exact.num_parameters());
      const double loss_exact = exact.loss_and_gradient(exact.policies(), batch, g_exact).loss;
      const double scale = g_exact.cwiseAbs().maxCoeff();
      REQUIRE(scale > 0);
      const Vec target = one.target_parameters();
      one.set_batch(batch);
      const double loss_one = one.update(one.policies(), 1).loss;
      const Eigen::VectorXd g_one = one.gradient().cast<double>();
      const double err_one = (g_one - g_exact).cwiseAbs().maxCoeff() / scale;
      CHECK(err_one < kTol);
      CHECK(std::abs(loss_one - loss_exact) < kTol * loss_exact);
      for (const int chunks : {2, 4}) {  // 4 chunks of 6 episodes: uneven sizes 1, 2, 1, 2
        remarl::ValueBasedConfig c = cfg;
        c.gradient_chunks = chunks;
        remarl::ValueBasedLearner split(c);
        split.target_parameters() = target;
        REQUIRE(split.policies() == exact.policies().cast<float>());
        split.set_batch(batch);
        const double loss_split = split.update(split.policies(), 1).loss;
        const double err = (split.gradient().cast<double>() - g_exact).cwiseAbs().maxCoeff() / scale;
        INFO(chunks << " chunks: error " << err << " (one chunk: " << err_one << ")");
        CHECK(err < kTol);
        CHECK(std::abs(loss_split - loss_exact) < kTol * loss_exact);
        CHECK((split.gradient().cast<double>() - g_one).cwiseAbs().maxCoeff() < 2 * kTol * scale);
      }
    }
  }
}


TEST_CASE("QMIX over 2 ranks (gradient chunks split) is bit-identical to one process", "[unit][offpolicy][mpi]") {
  remarl::ValueBasedConfig cfg = config(ValueMixing::kQmix, 0.5);
  cfg.gradient_chunks = 2;
  constexpr int kUpdates = 3;  // the hard target copy at update 2, trained since
  remarl::ValueBasedLearner one(cfg);
  std::vector<remarl::ValueBasedStats> stats_one;
  for (int k = 0; k < kUpdates; ++k) {
    const EpisodeBatch b = random_batch(70 + static_cast<std::uint64_t>(k));
    one.set_batch(b);
    stats_one.push_back(one.update(one.policies(), 1));
    one.finish_update();
  }
  std::vector<Vec> theta(2), target(2);
  std::vector<std::vector<remarl::ValueBasedStats>> stats(2);
  std::vector<std::size_t> sent(2);
  std::vector<std::string> refused(2);
  remarl_test::ThreadCommunicator::run(2, [&](remarl::Communicator& comm) {
    remarl_test::CountingCommunicator counting(comm);
    const auto r = static_cast<std::size_t>(comm.rank());
    remarl::ValueBasedLearner two(cfg);
    two.set_communicator(&counting);
    for (int k = 0; k < kUpdates; ++k) {
      const EpisodeBatch b = random_batch(70 + static_cast<std::uint64_t>(k));  // every rank: the same batch
      two.set_batch(b);
      stats[r].push_back(two.update(two.policies(), 1));
      two.finish_update();
    }
    theta[r] = two.policies();
    target[r] = two.target_parameters();
    sent[r] = counting.sent;
    remarl::ValueBasedConfig three = cfg;
    three.gradient_chunks = 3;
    remarl::ValueBasedLearner odd(three);
    try {
      odd.set_communicator(&comm);
    } catch (const remarl::Error& e) {
      refused[r] = e.what();
    }
  });
  const auto params = static_cast<std::size_t>(one.num_parameters());
  for (std::size_t r = 0; r < 2; ++r) {
    INFO("rank " << r);
    CHECK(theta[r] == one.policies());
    CHECK(target[r] == one.target_parameters());
    for (int k = 0; k < kUpdates; ++k) {
      const auto& a = stats[r][static_cast<std::size_t>(k)];
      const auto& b = stats_one[static_cast<std::size_t>(k)];
      CHECK(a.loss == b.loss);
      CHECK(a.mean_q == b.mean_q);
      CHECK(a.mean_target == b.mean_target);
      CHECK(a.grad_norm == b.grad_norm);
      CHECK(a.flops == b.flops);
    }
    // Per step this rank sent one of the two chunk gradients and that chunk's four loss terms.
    CHECK(sent[r] == kUpdates * (params * sizeof(float) + 4 * sizeof(double)));
    CHECK_THAT(refused[r], Catch::Contains("3 gradient chunks over 2 ranks"));
  }
  CHECK(one.policies() != one.target_parameters());
}

TEST_CASE("Value-based gradient_chunks is checked against the batch", "[unit][offpolicy]") {
  remarl::ValueBasedConfig cfg = config(ValueMixing::kVdn, 1.0);
  cfg.gradient_chunks = kB + 1;
  CHECK_THROWS_WITH(remarl::ValueBasedLearner(cfg), Catch::Contains("gradient_chunks is 7, expected in [1, batch_size = 6]"));
  cfg.gradient_chunks = 4;
  remarl::ValueBasedLearner l(cfg);
  const remarl::EpisodeSpec spec{.capacity = 8, .max_steps = kT, .num_envs = 1, .num_agents = kN, .obs_dim = kD,
                                 .state_dim = kS, .n_actions = kA};
  EpisodeBatch small(spec, 3);
  small.max_length = 1;
  small.lengths.setOnes();
  small.filled.head(3).setOnes();
  l.set_batch(small);
  CHECK_THROWS_WITH(l.update(l.policies(), 1), Catch::Contains("3 episodes for 4 gradient chunks"));
}

}  // namespace value_based_chunks_test
