// A user-written network (one tanh hidden layer, defined here) plugged into MAPPO and ReMAPPO
// through the Network concept: finite differences, the equivalent nn::Mlp, K = 1 identities.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <vector>

#include "coordination_game.hpp"
#include "coordination_ppo.hpp"
#include "remarl/algorithms/ppo.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/nn/gradient_check.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/train.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::PpoConfig;
using remarl::Vector;

namespace {

/// y = W2 tanh(W1 x + b1) + b2, written with plain Eigen (nothing of nn::Mlp). θ holds W1
/// (hidden × in, column-major), b1, W2 (out × hidden), b2: the layout nn::Mlp documents, so the
/// same θ can drive the equivalent Mlp({in, hidden, out}, tanh).
class TanhNet {
 public:
  struct Cache {
    Matrix x, h, y;
  };
  TanhNet(Index in, Index hidden, Index out) : in_(in), h_(hidden), out_(out) {}

  [[nodiscard]] Index num_parameters() const { return h_ * (in_ + 1) + out_ * (h_ + 1); }
  [[nodiscard]] Index input_size() const { return in_; }
  [[nodiscard]] Index output_size() const { return out_; }

  /// Uniform in ±1/√fan_in, the output layer scaled by `output_gain`; biases 0.
  void init(Eigen::Ref<Vector> theta, remarl::Rng& rng, float output_gain) const {
    theta.setZero();
    for (Index j = 0; j < h_ * in_; ++j)
      theta(j) = static_cast<float>((2.0 * rng.uniform() - 1.0) / std::sqrt(static_cast<double>(in_)));
    const Index o2 = h_ * (in_ + 1);
    for (Index j = 0; j < out_ * h_; ++j)
      theta(o2 + j) =
          output_gain * static_cast<float>((2.0 * rng.uniform() - 1.0) / std::sqrt(static_cast<double>(h_)));
  }

  const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x, Cache& c) const {
    c.x = x;
    c.h = ((w1(theta) * x).colwise() + b1(theta)).array().tanh().matrix();
    c.y = (w2(theta) * c.h).colwise() + b2(theta);
    return c.y;
  }

  // dy = ∂L/∂y; dz = ∂L/∂(W1 x + b1) = (W2ᵀ dy) ⊙ (1 − h²).
  void backward(Eigen::Ref<const Vector> theta, Cache& c, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, Matrix* dx) const {
    const Index o2 = h_ * (in_ + 1);
    const Matrix dz = ((w2(theta).transpose() * dy).array() * (1.0f - c.h.array().square())).matrix();
    Eigen::Map<Matrix>(dtheta.data(), h_, in_) += dz * c.x.transpose();
    dtheta.segment(h_ * in_, h_) += dz.rowwise().sum();
    Eigen::Map<Matrix>(dtheta.data() + o2, out_, h_) += dy * c.h.transpose();
    dtheta.segment(o2 + out_ * h_, out_) += dy.rowwise().sum();
    if (dx != nullptr) *dx = w1(theta).transpose() * dz;
  }

 private:
  [[nodiscard]] Eigen::Map<const Matrix> w1(const Eigen::Ref<const Vector>& t) const { return {t.data(), h_, in_}; }
  [[nodiscard]] Eigen::Map<const Vector> b1(const Eigen::Ref<const Vector>& t) const { return {t.data() + h_ * in_, h_}; }
  [[nodiscard]] Eigen::Map<const Matrix> w2(const Eigen::Ref<const Vector>& t) const {
    return {t.data() + h_ * (in_ + 1), out_, h_};
  }
  [[nodiscard]] Eigen::Map<const Vector> b2(const Eigen::Ref<const Vector>& t) const {
    return {t.data() + h_ * (in_ + 1) + out_ * h_, out_};
  }
  Index in_, h_, out_;
};

static_assert(remarl::Network<TanhNet>);
static_assert(remarl::Network<remarl::nn::Mlp>);
struct NoBackward {
  struct Cache {};
  Index num_parameters() const;
  Index input_size() const;
  Index output_size() const;
  void init(Eigen::Ref<Vector>, remarl::Rng&, float) const;
  const Matrix& forward(Eigen::Ref<const Vector>, const Eigen::Ref<const Matrix>&, Cache&) const;
};
static_assert(!remarl::Network<NoBackward> && !remarl::HasNetworkBackward<NoBackward>);

using remarl_test::CoordinationGame;

// The PPO unit tests' game and settings (`hidden` is not read: the networks are TanhNets).
PpoConfig user_net_config() { return remarl_test::small_ppo_config(9); }

constexpr Index kHidden = 12;
TanhNet user_actor(const PpoConfig& c) { return {c.obs_dim + c.num_agents, kHidden, c.n_actions}; }
TanhNet user_critic(const PpoConfig& c) { return {c.state_dim, kHidden, 1}; }

template <class Learner>
void collect_batch(Learner& learner, remarl::RolloutBuffer& buf) {
  CoordinationGame game(remarl_test::small_game_config());
  remarl::OnPolicyRunner runner(game, learner.config().num_steps, 4);
  runner.collect(learner, buf);
}

bool bit_equal(const Vector& a, const Vector& b) { return a.size() == b.size() && (a.array() == b.array()).all(); }

}  // namespace

TEST_CASE("TanhNet's backward matches central finite differences", "[unit][nn][algo]") {
  const TanhNet net(3, 5, 2);
  remarl::Rng rng(11);
  Vector theta(net.num_parameters());
  net.init(theta, rng, 1.0f);
  const Matrix x = Matrix::Random(3, 4);
  // remarl::check_gradients on a float network: θ and x perturbed in float by 1e-2, L = Σ R ⊙ y
  // summed in double; every entry of ∂L/∂θ and ∂L/∂x within 2e-3 of the difference quotient.
  const remarl::GradientReport rep = remarl::check_gradients(net, theta, x, {.step = 1e-2});
  INFO(rep.describe());
  CHECK(rep.worst_abs_error < 2e-3);
  CHECK(rep.max_dx_abs_error < 2e-3);
  CHECK(rep.analytic_dx.size() == x.size());
}

TEST_CASE("MAPPO on a user network takes the step of the equivalent nn::Mlp", "[unit][algo]") {
  const PpoConfig cfg = user_net_config();
  remarl::BasicMappo<TanhNet> user(cfg, user_actor(cfg), user_critic(cfg));
  // The same functions as remarl's MLP (tanh hidden layer, same parameter layout), handed over
  // through the same constructor; its parameters are overwritten with the user network's.
  using remarl::nn::Activation;
  remarl::Mappo mlp(cfg, remarl::nn::Mlp({cfg.obs_dim + 2, kHidden, 4}, Activation::kTanh),
                    remarl::nn::Mlp({cfg.state_dim, kHidden, 1}, Activation::kTanh));
  auto& a = user.learner();
  auto& b = mlp.learner();
  REQUIRE(a.actor_parameters().size() == b.actor_parameters().size());
  b.actor_parameters() = a.actor_parameters();
  b.critic_parameters() = a.critic_parameters();
  remarl::RolloutBuffer buf(a.rollout_spec());
  collect_batch(a, buf);
  const Vector theta0 = a.actor_parameters(), phi0 = a.critic_parameters();
  a.set_batch(buf);
  b.set_batch(buf);
  user.update();
  mlp.update();
  // Different summation orders (plain Eigen vs remarl's GEMM), the same update up to rounding,
  // and a real step: Adam moves each parameter by up to lr = 1e-2 per minibatch.
  CHECK((a.actor_parameters() - theta0).cwiseAbs().maxCoeff() > 1e-3);
  CHECK((a.critic_parameters() - phi0).cwiseAbs().maxCoeff() > 1e-3);
  CHECK((a.actor_parameters() - b.actor_parameters()).cwiseAbs().maxCoeff() < 1e-5);
  CHECK((a.critic_parameters() - b.critic_parameters()).cwiseAbs().maxCoeff() < 1e-5);
  CHECK(std::isnan(a.update_flops(1)));  // TanhNet reports no FLOP count
  CHECK(b.update_flops(1) > 0);
}

TEST_CASE("ReMappo<1> and Mappo on a user network equal its plain update bit for bit; level 2 moves on",
          "[unit][algo][recursion]") {
  const PpoConfig cfg = user_net_config();
  remarl::BasicPpoLearner<TanhNet> plain(cfg, user_actor(cfg), user_critic(cfg));
  remarl::BasicMappo<TanhNet> mappo(cfg, user_actor(cfg), user_critic(cfg));
  remarl::ReMappo<1, TanhNet> re1(cfg, user_actor(cfg), user_critic(cfg));
  remarl::ReMappo<2, TanhNet> re2(cfg, user_actor(cfg), user_critic(cfg));
  REQUIRE(bit_equal(plain.actor_parameters(), re2.learner().actor_parameters()));  // same seed, same init
  remarl::RolloutBuffer buf(plain.rollout_spec());
  collect_batch(plain, buf);
  const Vector theta0 = plain.actor_parameters();
  // The plain update: level 1 against the pre-update policies, then the critic.
  plain.set_batch(buf);
  plain.begin_update();
  plain.update(theta0, 1);
  plain.end_update();
  for (auto* l : {&mappo.learner(), &re1.learner(), &re2.learner()}) l->set_batch(buf);
  mappo.update();
  re1.update();
  const auto& report = re2.update();
  CHECK(!bit_equal(plain.actor_parameters(), theta0));
  CHECK(bit_equal(mappo.learner().actor_parameters(), plain.actor_parameters()));
  CHECK(bit_equal(re1.learner().actor_parameters(), plain.actor_parameters()));
  CHECK(bit_equal(mappo.learner().critic_parameters(), plain.critic_parameters()));
  // Level 2 restarts from θ and responds to the level-1 actor: its step from level 1 is
  // non-zero, and the critic (updated once, after the last level) matches the plain one.
  REQUIRE(report.step_sizes.size() == 2);
  CHECK(report.step_sizes[1] > 0.0);
  CHECK(!bit_equal(re2.learner().actor_parameters(), plain.actor_parameters()));
  CHECK(bit_equal(re2.learner().critic_parameters(), plain.critic_parameters()));
}

TEST_CASE("a user network of the wrong size is a clear error", "[unit][algo]") {
  const PpoConfig cfg = user_net_config();
  CHECK_THROWS_WITH((remarl::BasicPpoLearner<TanhNet>(cfg, TanhNet(cfg.obs_dim, kHidden, 4), user_critic(cfg))),
                    Catch::Contains("remarl::MultiAgentActor: the network maps " + std::to_string(cfg.obs_dim) +
                                    " -> 4 vs the actor's " + std::to_string(cfg.obs_dim + 2) + " -> 4"));
  CHECK_THROWS_WITH((remarl::BasicPpoLearner<TanhNet>(cfg, user_actor(cfg), TanhNet(cfg.state_dim, kHidden, 2))),
                    Catch::Contains("remarl::ValueCritic: the network maps " + std::to_string(cfg.state_dim) +
                                    " -> 2 vs " + std::to_string(cfg.state_dim) + " -> 1"));
}
