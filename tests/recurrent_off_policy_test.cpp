// Tests of remarl/algorithms/recurrent_off_policy_learner.hpp (recurrent MADDPG / FACMAC on whole
// episodes): the actor's straight-through gradient through the GRU unrolled over padded episodes
// and through the critic against central finite differences in double (networks rebuilt here in
// double, the critic's action gradient itself by finite differences), the TD gradient likewise,
// padded steps changing nothing (bit for bit), K = 1 of Recursion bit-identical to the plain
// iteration, level 2 against far-away others differing from level 1, save/load and its checks, and
// the workspaces keeping their largest size (no large allocation once the longest episode was seen).
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>
#include <vector>

#include "alloc_counter.hpp"
#include "gradient_check.hpp"
#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/algorithms/recurrent_off_policy_learner.hpp"
#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/recursion/recursion.hpp"
#include "remarl/train/checkpoint.hpp"

using remarl::EpisodeBatch;
using remarl::EpisodeBuffer;
using remarl::FlagMatrix;
using remarl::Index;
using remarl::Matrix;
using remarl::OffPolicyStyle;
using remarl::RecurrentOffPolicyConfig;
using remarl::Rng;
using remarl::Vector;
using MatD = Eigen::MatrixXd;
using VecD = Eigen::VectorXd;

namespace {

constexpr Index kRoN = 2, kRoO = 3, kRoS = 4, kRoA = 3, kRoT = 5, kRoB = 4;

RecurrentOffPolicyConfig ro_config(OffPolicyStyle style) {
  RecurrentOffPolicyConfig c;
  c.num_agents = kRoN;
  c.obs_dim = kRoO;
  c.state_dim = kRoS;
  c.n_actions = kRoA;
  c.max_episode_steps = kRoT;
  c.hidden = 5;
  c.critic_hidden = {6, 5};
  c.batch_size = kRoB;
  c.buffer_capacity = 16;
  c.style = style;
  c.gamma = 0.9;
  c.max_grad_norm = 1e9;  // the gradients compared are the unclipped ones
  c.target_update_interval = 2;
  c.seed = 11;
  return c;
}

using RoMaddpg = remarl::RecurrentOffPolicyLearner<remarl::CentralQCritic<float>>;
using RoFacmac = remarl::RecurrentOffPolicyLearner<remarl::FactoredQCritic<remarl::QmixMixer<float>>>;

RoMaddpg make_maddpg(RecurrentOffPolicyConfig c) {
  c.style = OffPolicyStyle::kMaddpg;
  return RoMaddpg(c, remarl::make_maddpg_critic(c));
}
RoFacmac make_facmac(RecurrentOffPolicyConfig c) {
  c.style = OffPolicyStyle::kFacmac;
  return RoFacmac(c, remarl::make_facmac_critic(c, 3, 4));
}

/// An episode buffer with episodes of lengths 1..kRoT (random observations, states, masks with at
/// least one available action, actions among the available ones, rewards; odd episodes truncated),
/// and a batch of kRoB episodes sampled from it whose lengths differ (so padding is exercised).
struct RoData {
  EpisodeBuffer buffer;
  EpisodeBatch batch;
  explicit RoData(std::uint64_t seed, const RecurrentOffPolicyConfig& c)
      : buffer(c.episode_spec(1)), batch(buffer.spec(), c.batch_size) {
    Rng rng(seed);
    const auto fill = [&](Matrix& m) {
      for (Index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(rng.uniform(-1, 1));
    };
    Matrix obs(kRoO, kRoN), state(kRoS, 1), fobs(kRoO, kRoN), fstate(kRoS, 1);
    FlagMatrix masks(kRoA, kRoN), fmasks(kRoA, kRoN);
    const auto fill_masks = [&](FlagMatrix& m) {
      for (Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform() < 0.7 ? 1 : 0;
      for (Index c2 = 0; c2 < m.cols(); ++c2) m(static_cast<Index>(rng.below(kRoA)), c2) = 1;
    };
    remarl::VectorI actions(kRoN);
    Vector reward(1);
    remarl::Flags term(1), trunc(1);
    for (Index ep = 0; ep < 6; ++ep) {
      const Index len = 1 + ep % kRoT;
      for (Index t = 0; t < len; ++t) {
        fill(obs);
        fill(state);
        fill_masks(masks);
        for (Index i = 0; i < kRoN; ++i) actions(i) = static_cast<int>(remarl::uniform_available(masks, i, rng));
        reward(0) = static_cast<float>(rng.uniform(-1, 1));
        const bool last = t + 1 == len;
        term(0) = last && ep % 2 == 0 ? 1 : 0;
        trunc(0) = last && ep % 2 == 1 ? 1 : 0;
        fill(fobs);
        fill(fstate);
        fill_masks(fmasks);
        buffer.add_step(obs, masks, state, actions, reward, term, trunc, fobs, fstate, fmasks);
      }
    }
    Rng sampler(seed + 1);
    for (int tries = 0; tries < 100; ++tries) {
      buffer.sample(sampler, batch);
      bool varied = false;
      for (Index b = 1; b < kRoB; ++b) varied = varied || batch.lengths(b) != batch.lengths(0);
      if (varied && batch.max_length >= 3) return;
    }
    FAIL("no batch with varied episode lengths");
  }
};

MatD to_d(const Matrix& m) { return m.cast<double>(); }

/// softmax((logits + g)/τ) over the available actions of each column (0 elsewhere), in double.
MatD masked_softmax(const MatD& z, const FlagMatrix& masks) {
  MatD s = MatD::Zero(z.rows(), z.cols());
  for (Index c = 0; c < z.cols(); ++c) {
    double mx = -1e300;
    for (Index a = 0; a < z.rows(); ++a)
      if (masks(a, c) != 0) mx = std::max(mx, z(a, c));
    double sum = 0;
    for (Index a = 0; a < z.rows(); ++a)
      if (masks(a, c) != 0) sum += (s(a, c) = std::exp(z(a, c) - mx));
    s.col(c) /= sum;
  }
  return s;
}

/// The learner's actor and input layout rebuilt in double: logits of steps 0..steps−1 of the
/// whole batch (one chunk), columns (t·B + b)·N + i.
struct RoActorD {
  remarl::nn::BasicDenseGruDense<double> net;
  MatD x;
  FlagMatrix masks;
  Index sequences;
  RoActorD(const RecurrentOffPolicyConfig& c, const EpisodeBatch& b)
      : net(c.actor_input().size(), c.hidden, {}, c.n_actions), sequences(c.batch_size * c.num_agents) {
    Matrix xf;
    c.actor_input().write(b, 0, c.batch_size, b.max_length + 1, xf, masks);
    x = to_d(xf);
  }
  MatD logits(const VecD& theta, Index steps) const {
    typename remarl::nn::BasicDenseGruDense<double>::Cache cache;
    const MatD h0 = MatD::Zero(net.hidden_size(), sequences);
    const FlagMatrix resets = FlagMatrix::Zero(sequences, steps);
    return net.forward(theta, x.leftCols(steps * sequences), h0, resets, cache);
  }
};

/// The Gumbel noise the learner draws for chunk 0 in this iteration (float, as GumbelSoftmax keeps it).
template <class L>
MatD gumbel_noise(const L& learner, Index rows, Index cols) {
  Rng rng = learner.gumbel_stream(0);
  MatD g(rows, cols);
  for (Index i = 0; i < g.size(); ++i) g.data()[i] = static_cast<double>(static_cast<float>(rng.gumbel()));
  return g;
}

MatD hard_of(const MatD& z, const FlagMatrix& masks) {
  MatD y = MatD::Zero(z.rows(), z.cols());
  for (Index c = 0; c < z.cols(); ++c) {
    Index best = -1;
    for (Index a = 0; a < z.rows(); ++a)
      if (masks(a, c) != 0 && (best < 0 || z(a, c) > z(best, c))) best = a;
    y(best, c) = 1;
  }
  return y;
}

/// Q in double of joint samples: MADDPG's central critic or FACMAC's mixed utilities, rebuilt.
struct RoCriticD {
  bool facmac;
  remarl::CentralQCritic<double> central;
  remarl::FactoredQCritic<remarl::QmixMixer<double>> factored;
  explicit RoCriticD(const RecurrentOffPolicyConfig& c)
      : facmac(c.style == OffPolicyStyle::kFacmac),
        central(remarl::nn::BasicMlp<double>(remarl::nn::layer_sizes(c.state_dim + c.num_agents * c.n_actions,
                                                                     c.critic_hidden, 1)),
                c.num_agents, c.state_dim, c.n_actions),
        factored(remarl::nn::BasicMlp<double>(remarl::nn::layer_sizes(c.obs_dim + c.n_actions, c.critic_hidden, 1)),
                 remarl::QmixMixer<double>(c.num_agents, c.state_dim, 3, 4, true), c.num_agents, c.obs_dim,
                 c.state_dim, c.n_actions) {}
  /// Q of joint actions (N·A × J) at states (S × J) and observations (O × J·N).
  VecD q(const VecD& theta, const MatD& states, const MatD& obs, const MatD& joint) {
    const remarl::JointActionBatch<double> batch{states, obs, joint, 1};
    if (facmac) {
      typename decltype(factored)::Workspace ws;
      return factored.q(theta, batch, ws);
    }
    typename decltype(central)::Workspace ws;
    return central.q(theta, batch, ws);
  }
};

/// Steps 0..L−1 of the batch as transitions j = t·B + b: states, observations, buffer one-hots, filled weights.
struct RoSteps {
  MatD states, obs, one_hot;
  VecD w;
  double count = 0;
  RoSteps(const EpisodeBatch& b, Index first_step) {
    const Index B = b.batch_size(), N = kRoN, L = b.max_length, S = b.spec().state_dim;
    states = to_d(b.states.middleCols(first_step * B, L * B));
    obs = to_d(b.observations.middleCols(first_step * B * N, L * B * N));
    one_hot = MatD::Zero(kRoA, L * B * N);
    w.resize(L * B);
    for (Index j = 0; j < L * B; ++j) {
      w(j) = b.filled(j) != 0 ? 1.0 : 0.0;
      count += w(j);
      for (Index i = 0; i < N; ++i)
        if (w(j) != 0) one_hot(b.actions(j * N + i), j * N + i) = 1;
    }
    (void)S;
  }
};

/// G(:, j·N + i) = ∂(actor loss)/∂a_i of transition j at the hard actions, by central differences
/// on the double critic (the input of the straight-through estimator), for `level` with `prev`
/// the others' one-hot actions (level 1 MADDPG: the buffer's; FACMAC level 1: unused).
MatD action_gradient_fd(RoCriticD& critic, const VecD& phi, const RoSteps& st, const MatD& own, const MatD& prev,
                        bool centralised, bool facmac) {
  const Index N = kRoN, A = kRoA, J = st.w.size();
  MatD G = MatD::Zero(A, J * N);
  const double weight = facmac ? 1.0 / st.count : 1.0 / (st.count * static_cast<double>(N));
  for (Index j = 0; j < J; ++j) {
    if (st.w(j) == 0) continue;
    const MatD s = st.states.col(j), o = st.obs.middleCols(j * N, N);
    for (Index i = 0; i < N; ++i) {
      MatD joint(N * A, 1);
      for (Index k = 0; k < N; ++k)
        joint.block(k * A, 0, A, 1) = (k == i || centralised ? own : prev).col(j * N + k);
      for (Index a = 0; a < A; ++a) {
        MatD jp = joint, jm = joint;
        jp(i * A + a, 0) += 1e-6;
        jm(i * A + a, 0) -= 1e-6;
        G(a, j * N + i) = -weight * (critic.q(phi, s, o, jp)(0) - critic.q(phi, s, o, jm)(0)) / 2e-6;
      }
    }
  }
  return G;
}

/// The straight-through surrogate of level `level`: Σ G ⊙ softmax((logits_θ + g)/τ), G fixed at
/// the hard actions of θ0; its θ-gradient at θ0 is the actor's straight-through gradient.
template <class L>
VecD actor_gradient_reference(L& learner, const EpisodeBatch& b, int level, const Vector& others) {
  const RecurrentOffPolicyConfig& c = learner.config();
  const Index N = kRoN, A = kRoA, Lm = b.max_length, cols = Lm * c.batch_size * N;
  RoActorD actor(c, b);
  RoCriticD critic(c);
  const VecD theta0 = learner.actor_parameters().template cast<double>();
  const VecD phi = learner.critic_parameters().template cast<double>();
  const FlagMatrix masks = actor.masks.leftCols(cols);
  const MatD g = gumbel_noise(learner, A, cols);
  const MatD own = hard_of(actor.logits(theta0, Lm) + g, masks);
  const RoSteps st(b, 0);
  const bool centralised = level == 1 && c.style == OffPolicyStyle::kFacmac;
  MatD prev = st.one_hot;
  if (level >= 2) prev = hard_of(actor.logits(others.cast<double>(), Lm) + g, masks);
  const MatD G = action_gradient_fd(critic, phi, st, own, prev, centralised, c.style == OffPolicyStyle::kFacmac);
  const auto surrogate = [&](const VecD& theta) {
    return (G.array() * masked_softmax((actor.logits(theta, Lm) + g) / c.gumbel_tau, masks).array()).sum();
  };
  return remarl_test::numerical_gradient(surrogate, theta0, 1e-5);
}

/// A checkpoint writer that stores "l/iterations" as -3 (a damaged counter).
struct BadCounter {
  remarl::CheckpointWriter& w;
  std::string_view bad_key;
  std::int64_t bad_value;
  void put(std::string_view key, std::int64_t v) { w.put(key, key == bad_key ? bad_value : v); }
  template <class M>
  void put(std::string_view key, const M& m) {
    w.put(key, m);
  }
};

}  // namespace

TEST_CASE("recurrent off-policy: actor gradient through the unrolled GRU and the critic matches finite differences",
          "[recurrent_offpolicy]") {
  const auto check = [](auto learner, int level, const char* what) {
    INFO(what);
    RoData data(3, learner.config());
    learner.set_batch(data.batch);
    // Far-away others for level 2: another initialisation, scaled up.
    Vector others = learner.actor_parameters();
    Rng rng(99);
    for (Index k = 0; k < others.size(); ++k) others(k) = static_cast<float>(rng.uniform(-1.5, 1.5));
    const VecD want = actor_gradient_reference(learner, data.batch, level, others);
    learner.update(others, level);
    const VecD got = learner.actor_gradient().template cast<double>();
    CHECK(got.norm() > 1e-4);
    CHECK(remarl_test::relative_error(got, want) < 2e-3);
  };
  check(make_maddpg(ro_config(OffPolicyStyle::kMaddpg)), 1, "MADDPG level 1 (buffer actions of the others)");
  check(make_maddpg(ro_config(OffPolicyStyle::kMaddpg)), 2, "MADDPG level 2 (far-away others)");
  check(make_facmac(ro_config(OffPolicyStyle::kFacmac)), 1, "FACMAC level 1 (centralised)");
  check(make_facmac(ro_config(OffPolicyStyle::kFacmac)), 2, "FACMAC level 2 (far-away others)");
}

/// The λ-return of every filled step by the forward view (Sutton & Barto eq. 12.3, episodic):
/// G^λ_t = (1 − λ) Σ_{n=1}^{H−1} λ^{n−1} G^(n)_t + λ^{H−1} G^(H)_t over the H = length − t steps left,
/// G^(n)_t = Σ_{k<n} γ^k r_{t+k} + γ^n Q'(s_{t+n}) (0 after a terminated last step); qn(j) is
/// Q'(s_{t+1}) of entry j = t·B + b. Padded entries get the one-step value (they weigh 0).
VecD lambda_returns(const EpisodeBatch& b, const VecD& qn, double gamma, double lambda) {
  const Index B = b.batch_size(), Lm = b.max_length;
  VecD y(Lm * B);
  for (Index bb = 0; bb < B; ++bb) {
    const Index len = b.lengths(bb);
    for (Index t = 0; t < Lm; ++t) {
      const Index j = t * B + bb;
      if (t >= len) {
        y(j) = b.rewards(j) + (b.terminated(j) != 0 ? 0.0 : gamma) * qn(j);
        continue;
      }
      const Index H = len - t;
      double total = 0;
      for (Index n = 1; n <= H; ++n) {
        double g = 0;
        for (Index k = 0; k < n; ++k) g += std::pow(gamma, static_cast<double>(k)) * b.rewards((t + k) * B + bb);
        const Index last = (t + n - 1) * B + bb;
        g += std::pow(gamma, static_cast<double>(n)) * (b.terminated(last) != 0 ? 0.0 : qn(last));
        const double w = n < H ? (1 - lambda) * std::pow(lambda, static_cast<double>(n - 1))
                               : std::pow(lambda, static_cast<double>(H - 1));
        total += w * g;
      }
      y(j) = total;
    }
  }
  return y;
}

TEST_CASE("recurrent off-policy: the TD gradient over the filled steps matches finite differences",
          "[recurrent_offpolicy]") {
  // One-step targets and TD(λ) (FACMAC's 0.8, and 1: Monte Carlo to the episode's end or bootstrap).
  for (const double lambda : {0.0, 0.8, 1.0})
  for (const auto style : {OffPolicyStyle::kMaddpg, OffPolicyStyle::kFacmac}) {
    CAPTURE(lambda, style == OffPolicyStyle::kMaddpg);
    RecurrentOffPolicyConfig c = ro_config(style);
    c.td_lambda = lambda;
    const auto run = [&](auto learner) {
      RoData data(5, learner.config());
      learner.set_batch(data.batch);
      const EpisodeBatch& b = data.batch;
      const Index B = kRoB, N = kRoN, Lm = b.max_length;
      RoActorD actor(c, b);
      RoCriticD critic(c);
      // Targets: the target actor's masked argmax at steps 1..L, the target critic there.
      const MatD next_logits = actor.logits(learner.target_actor_parameters().template cast<double>(), Lm + 1);
      const MatD next = hard_of(next_logits.rightCols(Lm * B * N), actor.masks.rightCols(Lm * B * N));
      const RoSteps now(b, 0), later(b, 1);
      const VecD qn = critic.q(learner.target_critic_parameters().template cast<double>(), later.states, later.obs,
                               Eigen::Map<const MatD>(next.data(), N * kRoA, Lm * B));
      const VecD y = lambda_returns(b, qn, c.gamma, lambda);
      const auto loss = [&](const VecD& phi) {
        const VecD q = critic.q(phi, now.states, now.obs, Eigen::Map<const MatD>(now.one_hot.data(), N * kRoA, Lm * B));
        return (now.w.array() * (q - y).array().square()).sum() / now.count;
      };
      const VecD phi0 = learner.critic_parameters().template cast<double>();
      const VecD want = remarl_test::numerical_gradient(loss, phi0);
      const auto st = learner.begin_update();
      CHECK(std::abs(st.critic_loss - loss(phi0)) < 1e-5 * (1.0 + loss(phi0)));
      const double mean_y = (now.w.array() * y.array()).sum() / now.count;
      CHECK(std::abs(st.mean_target - mean_y) < 1e-5 * (1.0 + std::abs(mean_y)));
      CHECK(remarl_test::relative_error(learner.critic_gradient().template cast<double>(), want) < 1e-3);
    };
    if (style == OffPolicyStyle::kMaddpg) run(make_maddpg(c));
    else run(make_facmac(c));
  }
  RecurrentOffPolicyConfig bad = ro_config(OffPolicyStyle::kFacmac);
  bad.td_lambda = 1.5;
  CHECK_THROWS_WITH(bad.validate(), Catch::Contains("td_lambda is 1.5, expected 0 <= td_lambda <= 1"));
}

TEST_CASE("recurrent off-policy: a padded step changes nothing (bit for bit)", "[recurrent_offpolicy]") {
  const auto check = [](auto a, auto b) {
    RoData da(7, a.config());
    EpisodeBatch changed = da.batch;
    // Scribble over every padded entry: steps after each episode's final observation (t > length),
    // and the action, reward and flags of every step at or after its length (filled = 0).
    Rng rng(1234);
    const Index B = kRoB, N = kRoN;
    for (Index t = 0; t <= kRoT; ++t)
      for (Index e = 0; e < B; ++e) {
        const Index len = changed.lengths(e);
        if (t > len) {
          for (Index i = 0; i < N; ++i) {
            for (Index r = 0; r < kRoO; ++r) changed.observations(r, (t * B + e) * N + i) = static_cast<float>(rng.uniform(-3, 3));
            for (Index r = 0; r < kRoA; ++r) changed.action_masks(r, (t * B + e) * N + i) = r == 0 || rng.uniform() < 0.5;
          }
          for (Index r = 0; r < kRoS; ++r) changed.states(r, t * B + e) = static_cast<float>(rng.uniform(-3, 3));
        }
        if (t < kRoT && t >= len) {
          REQUIRE(changed.filled(t * B + e) == 0);
          for (Index i = 0; i < N; ++i) changed.actions((t * B + e) * N + i) = static_cast<int>(rng.below(kRoA));
          changed.rewards(t * B + e) = static_cast<float>(rng.uniform(-5, 5));
          changed.terminated(t * B + e) = rng.uniform() < 0.5;
        }
      }
    REQUIRE((changed.observations.array() != da.batch.observations.array()).any());
    for (auto* l : {&a, &b}) {
      l->set_batch(l == &a ? da.batch : changed);
      l->begin_update();
      l->update(l->policies(), 1);
    }
    CHECK(a.critic_gradient() == b.critic_gradient());
    CHECK(a.actor_gradient() == b.actor_gradient());
    CHECK(a.critic_parameters() == b.critic_parameters());
    CHECK(a.actor_parameters() == b.actor_parameters());
    CHECK(a.critic_gradient().norm() > 0);
    CHECK(a.actor_gradient().norm() > 0);
  };
  check(make_maddpg(ro_config(OffPolicyStyle::kMaddpg)), make_maddpg(ro_config(OffPolicyStyle::kMaddpg)));
  check(make_facmac(ro_config(OffPolicyStyle::kFacmac)), make_facmac(ro_config(OffPolicyStyle::kFacmac)));
}

TEST_CASE("recurrent off-policy: Recursion<1> is the plain iteration bit for bit; level 2 differs from level 1",
          "[recurrent_offpolicy]") {
  const RecurrentOffPolicyConfig c = [] {
    RecurrentOffPolicyConfig r = ro_config(OffPolicyStyle::kFacmac);
    r.style = OffPolicyStyle::kFacmac;
    return r;
  }();
  RoData data(9, c);
  RoFacmac plain = make_facmac(c);
  remarl::Recursion<1, RoFacmac> rec1(c, remarl::make_facmac_critic(c, 3, 4));
  remarl::Recursion<2, RoFacmac> rec2(c, remarl::make_facmac_critic(c, 3, 4));
  for (int it = 0; it < 3; ++it) {
    plain.set_batch(data.batch);
    plain.begin_update();
    plain.update(plain.policies(), 1);
    plain.end_update();
    rec1.learner().set_batch(data.batch);
    rec1.update();
    rec2.learner().set_batch(data.batch);
    rec2.update();
  }
  CHECK(plain.actor_parameters() == rec1.learner().actor_parameters());
  CHECK(plain.critic_parameters() == rec1.learner().critic_parameters());
  CHECK(plain.target_actor_parameters() == rec1.learner().target_actor_parameters());  // 2 iterations: copied once
  CHECK(plain.target_actor_parameters() != RoFacmac(make_facmac(c)).actor_parameters());
  CHECK(plain.iterations() == 3);
  // K = 2 takes other actor steps (level 2 answers the level-1 actors), from the same critic steps
  // here: the critic sees the actors only through the target's argmax actions, unchanged by them.
  CHECK(rec2.learner().actor_parameters() != rec1.learner().actor_parameters());
  // Level 2 against far-away others vs level 1, from one state: the gradients differ clearly.
  RoFacmac l = make_facmac(c);
  l.set_batch(data.batch);
  l.begin_update();
  const auto s0 = l.state();
  l.update(l.policies(), 1);
  const Vector g1 = l.actor_gradient();
  l.restore(s0);
  Vector far = l.actor_parameters();
  Rng rng(5);
  for (Index k = 0; k < far.size(); ++k) far(k) = static_cast<float>(rng.uniform(-1.5, 1.5));
  l.update(far, 2);
  const Vector g2 = l.actor_gradient();
  // FACMAC: the others' actions reach agent i's gradient only through the mixer's nonlinearity
  // (docs/algorithms/refacmac.md#levels), so the change is small; it must still be far above the
  // float32 rounding of the gradient (relative ~1e-6), here by a factor of 10.
  CHECK((g2 - g1).norm() / g1.norm() > 1e-5);
  // Level 2 against the learner's own θ is level 1 (FACMAC: every action then is μ_θ's).
  l.restore(s0);
  l.update(s0.actor, 2);
  CHECK(remarl_test::relative_error(l.actor_gradient(), g1) < 1e-5);
}

TEST_CASE("recurrent off-policy: MADDPG's level 2 against far-away others differs from level 1",
          "[recurrent_offpolicy]") {
  const RecurrentOffPolicyConfig c = ro_config(OffPolicyStyle::kMaddpg);
  RoData data(9, c);
  RoMaddpg l = make_maddpg(c);
  l.set_batch(data.batch);
  l.begin_update();
  const auto s0 = l.state();
  l.update(l.policies(), 1);
  const Vector g1 = l.actor_gradient();
  l.restore(s0);
  Vector far = l.actor_parameters();
  Rng rng(5);
  for (Index k = 0; k < far.size(); ++k) far(k) = static_cast<float>(rng.uniform(-1.5, 1.5));
  l.update(far, 2);
  CHECK((l.actor_gradient() - g1).norm() / g1.norm() > 0.05);  // the central critic sees the others' actions directly
}

TEST_CASE("recurrent off-policy: level step 'gradient', K = 2, is theta - eta grad then the optimiser's step; "
          "diagnostics", "[recurrent_offpolicy]") {
  RecurrentOffPolicyConfig c = ro_config(OffPolicyStyle::kFacmac);
  RoData data(9, c);
  RecurrentOffPolicyConfig cg = c;
  cg.level_step = remarl::LevelStep::kGradient;
  {  // η_look such that the level-1 step ‖η g_1‖ is 5: the others' hard samples then change somewhere
    RoFacmac probe = make_facmac(c);
    probe.set_batch(data.batch);
    probe.begin_update();
    probe.update(probe.policies(), 1);
    cg.level_lr = 5.0 / probe.actor_gradient().cast<double>().norm();
  }
  remarl::Recursion<2, RoFacmac> re(cg, remarl::make_facmac_critic(cg, 3, 4));
  RoFacmac bare = make_facmac(c);  // the same init, optimiser mode, sequenced by hand
  REQUIRE(bare.actor_parameters() == re.learner().actor_parameters());
  re.learner().set_batch(data.batch);
  bare.set_batch(data.batch);
  const auto& report = re.update();
  bare.begin_update();
  const auto s0 = bare.state();
  bare.update(bare.policies(), 1);
  const Vector g1 = bare.actor_gradient();  // pre-clip (max_grad_norm is 1e9 here anyway)
  Vector theta1 = s0.actor;
  theta1.noalias() -= static_cast<float>(cg.level_lr) * g1;
  bare.restore(s0);
  bare.update(theta1, 2);
  const Vector g2 = bare.actor_gradient();
  bare.end_update();
  CHECK(re.learner().actor_parameters() == bare.actor_parameters());
  CHECK(re.learner().critic_parameters() == bare.critic_parameters());
  CHECK(re.learner().state().adam.step == 1);  // level 1 took no Adam step
  REQUIRE(report.step_sizes.size() == 2);
  CHECK(report.step_sizes[0] == Approx((theta1 - s0.actor).cast<double>().norm()).epsilon(1e-5));
  const auto& st = report.stats;
  CHECK(std::isnan(st[0].grad_change));
  CHECK(st[1].grad_change == Approx((g2 - g1).cast<double>().norm() / g1.cast<double>().norm()).epsilon(1e-5));
  CHECK(st[1].others_change > 0);  // the level-1 actor's samples differ from θ's somewhere
  CHECK(st[1].others_change <= std::sqrt(2.0 / kRoA));  // one-hot changes: at most 2 entries of A per column
  // Against θ itself (optimiser mode, FACMAC): the others play level 1's own samples, unchanged.
  remarl::Recursion<2, RoFacmac> same(c, remarl::make_facmac_critic(c, 3, 4));
  same.learner().set_batch(data.batch);
  same.learner().plan_levels(2);
  same.learner().begin_update();
  const auto t0 = same.learner().state();
  same.learner().update(same.learner().policies(), 1);
  same.learner().restore(t0);
  const auto at_theta = same.learner().update(t0.actor, 2);
  CHECK(at_theta.others_change == 0.0);
  CHECK(at_theta.grad_change < 1e-5);
}

TEST_CASE("recurrent off-policy: MADDPG's level 1 with the others' policy actions is level 2 against theta",
          "[recurrent_offpolicy]") {
  const RecurrentOffPolicyConfig c = ro_config(OffPolicyStyle::kMaddpg);
  RecurrentOffPolicyConfig cp = c;
  cp.maddpg_others = remarl::MaddpgOthers::kPolicy;
  RoData data(9, c);
  RoMaddpg buffer = make_maddpg(c), policy = make_maddpg(cp);
  buffer.set_batch(data.batch);
  policy.set_batch(data.batch);
  buffer.begin_update();
  policy.begin_update();
  const auto s0 = buffer.state();
  buffer.update(buffer.policies(), 1);
  const Vector g_buffer = buffer.actor_gradient();
  buffer.restore(s0);
  buffer.update(s0.actor, 2);
  policy.update(policy.policies(), 1);
  CHECK(policy.actor_gradient() == buffer.actor_gradient());
  CHECK(policy.actor_parameters() == buffer.actor_parameters());
  CHECK((policy.actor_gradient() - g_buffer).norm() > 1e-3f * g_buffer.norm());
}

TEST_CASE("recurrent off-policy: acting carries the GRU state and the last action; save/load round-trips and checks",
          "[recurrent_offpolicy]") {
  const RecurrentOffPolicyConfig c = ro_config(OffPolicyStyle::kMaddpg);
  RoMaddpg a = make_maddpg(c), b = make_maddpg(c);
  RoData data(13, c);
  a.set_batch(data.batch);
  a.begin_update();
  a.update(a.policies(), 1);
  a.end_update();
  remarl::CheckpointWriter w;
  a.save(w, "l/");
  const remarl::CheckpointReader r(w.bytes(), "in-memory checkpoint");
  b.load(r, "l/");
  CHECK(a.actor_parameters() == b.actor_parameters());
  CHECK(a.critic_parameters() == b.critic_parameters());
  CHECK(a.iterations() == b.iterations());
  // Acting: memory = [h ; last one-hot]; the same inputs give the same actions on both.
  Matrix obs = Matrix::Random(kRoO, 2 * kRoN);
  FlagMatrix masks = FlagMatrix::Ones(kRoA, 2 * kRoN);
  Matrix ma, mb;
  remarl::VectorI xa, xb;
  Rng ra(1), rb(1);
  a.act(obs, masks, 0.3, ra, ma, xa);
  b.act(obs, masks, 0.3, rb, mb, xb);
  CHECK(xa == xb);
  CHECK(ma == mb);
  REQUIRE(ma.rows() == c.hidden + kRoA);
  for (Index col = 0; col < ma.cols(); ++col) CHECK(ma(c.hidden + xa(col), col) == 1.0f);
  CHECK(ma.topRows(c.hidden).norm() > 0);
  // A damaged checkpoint: a NaN parameter and a negative counter are refused, the learner unchanged.
  RoMaddpg nan = make_maddpg(c);
  nan.load(r, "l/");
  nan.actor_parameters()(0) = std::numeric_limits<float>::quiet_NaN();
  remarl::CheckpointWriter bad;
  nan.save(bad, "l/");
  const remarl::CheckpointReader rb2(bad.bytes(), "bad");
  CHECK_THROWS_WITH(b.load(rb2, "l/"), Catch::Contains("'l/actor'"));  // get_adam_network's or this loader's check
  remarl::CheckpointWriter bad2;
  BadCounter neg{bad2, "l/iterations", -3};
  a.save(neg, "l/");
  const remarl::CheckpointReader rb3(bad2.bytes(), "bad");
  CHECK_THROWS_WITH(b.load(rb3, "l/"), Catch::Contains("entry 'l/iterations' is -3, expected 0..9007199254740992"));
  // A counter beyond any run (above 2^53, OffPolicyParameters::load's bound) is refused too.
  remarl::CheckpointWriter bad3;
  BadCounter huge{bad3, "l/critic_steps", (std::int64_t{1} << 53) + 1};
  a.save(huge, "l/");
  const remarl::CheckpointReader rb4(bad3.bytes(), "bad");
  CHECK_THROWS_WITH(b.load(rb4, "l/"), Catch::Contains("entry 'l/critic_steps' is 9007199254740993"));
  CHECK(b.actor_parameters() == a.actor_parameters());
}

namespace {
/// An episode buffer of `episodes` episodes with lengths 1..max_steps (random data as RoData's),
/// for the workspace test below.
EpisodeBuffer varied_length_buffer(const RecurrentOffPolicyConfig& c, Index episodes, std::uint64_t seed) {
  EpisodeBuffer buffer(c.episode_spec(1));
  Rng rng(seed);
  const Index N = c.num_agents, A = c.n_actions;
  Matrix obs(c.obs_dim, N), state(c.state_dim, 1);
  FlagMatrix masks = FlagMatrix::Ones(A, N);
  remarl::VectorI actions(N);
  Vector reward(1);
  remarl::Flags term(1), trunc(1);
  for (Index ep = 0; ep < episodes; ++ep) {
    const Index len = 1 + (ep * 7) % c.max_episode_steps;
    for (Index t = 0; t < len; ++t) {
      for (Index i = 0; i < obs.size(); ++i) obs.data()[i] = static_cast<float>(rng.uniform(-1, 1));
      for (Index i = 0; i < state.size(); ++i) state.data()[i] = static_cast<float>(rng.uniform(-1, 1));
      for (Index i = 0; i < N; ++i) actions(i) = static_cast<int>(rng.below(A));
      reward(0) = static_cast<float>(rng.uniform(-1, 1));
      term(0) = t + 1 == len && ep % 2 == 0 ? 1 : 0;
      trunc(0) = t + 1 == len && ep % 2 == 1 ? 1 : 0;
      buffer.add_step(obs, masks, state, actions, reward, term, trunc, obs, state, masks);
    }
  }
  return buffer;
}

/// Runs K = 2 iterations on batches of varying longest episodes: once a batch of the longest
/// episode has been trained on, batches of that length or shorter request no heap block of
/// kLargeBlock bytes or more (docs/architecture.md#freed-memory).
///
/// What that covers, with workspace_config's sizes (SMAX-like: observations and states much
/// wider than the actor's hidden layer and the action one-hots): the buffers whose rows are
/// observation or state features or the critic's hidden units, i.e. the critic's batched
/// inputs, hidden activations and input gradients in the actor step's one batched pass over
/// N·B·N joint samples and in the TD step, the learner's chunk inputs (actor inputs, states,
/// observations) and the actor's input layer (17-140 KB each at the longest episode here;
/// the critic's are 50-190 MB on smax:3s5z_vs_3s6z). Grow-only too but below the threshold
/// here: the DeterministicJointCritic's joint actions, the GRU's input copy. Still reallocated
/// when the length changes, all below 16 KB here (the largest 15.4 KB, the N·n_actions × J
/// action gradients): what the networks and critics return by `const Matrix&` or write into a
/// caller's `Matrix&` under their contracts (a network's output, the GRU's states, Q values,
/// action gradients), of at most max(hidden, N·n_actions) rows.
template <class Rec>
void check_no_large_allocation(Rec& rec, const RecurrentOffPolicyConfig& c) {
  constexpr std::size_t kLargeBlock = 16384;
  const EpisodeBuffer buffer = varied_length_buffer(c, 3 * c.max_episode_steps, 31);
  EpisodeBatch batch(buffer.spec(), c.batch_size);
  Rng sampler(5);
  const auto iterate = [&] {
    rec.learner().set_batch(batch);
    rec.update();
  };
  // Warm up: a batch holding the longest episode.
  do buffer.sample(sampler, batch);
  while (batch.max_length != c.max_episode_steps);
  {
    const remarl_test::LargeAllocationScope warm(kLargeBlock);
    iterate();
    if (remarl_test::counts_malloc()) CHECK(warm.count() > 0);  // the counter sees the first sizing
  }
  std::vector<Index> lengths;
  std::uint64_t large = 0;
  std::size_t largest = 0;
  for (int it = 0; it < 12; ++it) {
    buffer.sample(sampler, batch);
    lengths.push_back(batch.max_length);
    const remarl_test::LargeAllocationScope scope(kLargeBlock);
    iterate();
    large += scope.count();
    largest = std::max(largest, scope.largest());
  }
  // The lengths did vary (the buffer holds episodes of 1..max_steps steps).
  CHECK(*std::min_element(lengths.begin(), lengths.end()) < *std::max_element(lengths.begin(), lengths.end()));
  CHECK(rec.learner().iterations() == 13);
  if (!remarl_test::counts_malloc()) {
    WARN("malloc is not counted in this build (AddressSanitizer); the allocation check is skipped");
    return;
  }
  INFO("large blocks " << large << ", the largest " << largest << " bytes");
  CHECK(large == 0);
}

RecurrentOffPolicyConfig workspace_config(OffPolicyStyle style) {
  RecurrentOffPolicyConfig c;
  c.num_agents = 4;
  c.obs_dim = 48;
  c.state_dim = 64;
  c.n_actions = 6;
  c.max_episode_steps = 10;
  c.hidden = 8;
  c.critic_hidden = {32, 32};
  c.batch_size = 8;
  c.buffer_capacity = 64;
  c.gradient_chunks = 2;
  c.style = style;
  c.seed = 3;
  return c;
}
}  // namespace

TEST_CASE("recurrent off-policy: the workspaces keep their largest size across iterations (FACMAC and MADDPG, K = 2)",
          "[recurrent_offpolicy][offpolicy]") {
  SECTION("FACMAC") {
    const RecurrentOffPolicyConfig c = workspace_config(OffPolicyStyle::kFacmac);
    remarl::Recursion<2, RoFacmac> rec(c, remarl::make_facmac_critic(c, 3, 4));
    check_no_large_allocation(rec, c);
  }
  SECTION("MADDPG") {
    const RecurrentOffPolicyConfig c = workspace_config(OffPolicyStyle::kMaddpg);
    remarl::Recursion<2, RoMaddpg> rec(c, remarl::make_maddpg_critic(c));
    check_no_large_allocation(rec, c);
  }
}
