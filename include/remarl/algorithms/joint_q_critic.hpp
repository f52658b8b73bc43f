// remarl/algorithms/joint_q_critic.hpp — MADDPG's centralised Q(s, a) and FACMAC's mixed utilities, as JointActionCritics.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_JOINT_Q_CRITIC_HPP
#define REMARL_ALGORITHMS_JOINT_Q_CRITIC_HPP

#include <concepts>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/nn/network_calls.hpp"
#include "remarl/objectives/deterministic_joint_critic.hpp"
#include "remarl/objectives/mixer.hpp"
#include "remarl/objectives/network_q_critic.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {
/// Checks a JointActionBatch against a critic's sizes (one message per wrong operand).
template <class T>
void check_joint_batch(const JointActionBatch<T>& batch, Index num_agents, Index action_dim, Index state_dim,
                       Index obs_dim, const char* where) {
  const Index B = batch.states.cols();
  REMARL_CHECK(batch.replicas >= 1, where, ": replicas is ", batch.replicas, ", expected >= 1");
  check_shape(batch.states, state_dim, -1, where, "states", "state_dim x B");
  check_shape(batch.joint_actions, num_agents * action_dim, B * batch.replicas, where, "joint actions",
              "num_agents*action_dim x B*replicas");
  if (obs_dim > 0)
    check_shape(batch.observations, obs_dim, B * num_agents, where, "observations", "obs_dim x B*num_agents");
}
/// Checks a critic network on [s; a_1; …; a_N] → 1 (CentralQCritic, PerAgentQCritic).
template <class Net>
void check_state_action_critic(const Net& net, Index num_agents, Index state_dim, Index action_dim, const char* who) {
  REMARL_CHECK(num_agents >= 1 && state_dim >= 1 && action_dim >= 1, who, ": num_agents ", num_agents,
               ", state_dim ", state_dim, ", action_dim ", action_dim, ", expected all >= 1");
  REMARL_CHECK(net.input_size() == state_dim + num_agents * action_dim && net.output_size() == 1, who,
               ": network maps ", net.input_size(), " -> ", net.output_size(), " vs expected ",
               state_dim + num_agents * action_dim, " -> 1 (state_dim + num_agents*action_dim inputs, one value)");
}
}  // namespace detail

/// A critic's network type: nn::BasicMlp<T> (the default, float or double), or a user's float
/// Network (concepts/network.hpp).
template <class Net, class T>
concept CriticNetwork = std::same_as<Net, nn::BasicMlp<T>> || !std::same_as<T, Scalar> || Network<Net>;

/// MADDPG's centralised critic as FACMAC's MADDPG baseline builds it: ONE network
/// Q(s, a_1, …, a_N) with input [s; a_1; …; a_N] (cooperative: one team value), here an MLP with
/// one output. Observations are not used. Models JointActionCritic. The implementation is
/// NetworkQCritic's (objectives/network_q_critic.hpp); this name keeps MADDPG's vocabulary and
/// its error messages.
/// @tparam T float for training, double for gradient checks.
/// @tparam NetT the network Q(s, a) (nn::BasicMlp<T>, or a user's float Network).
template <class T = Scalar, class NetT = nn::BasicMlp<T>>
  requires CriticNetwork<NetT, T>
class CentralQCritic : public NetworkQCritic<NetT, T> {
 public:
  using Net = NetT;
  /// @param net input size must be state_dim + num_agents·action_dim, output size 1.
  CentralQCritic(Net net, Index num_agents, Index state_dim, Index action_dim)
      : NetworkQCritic<NetT, T>(std::move(net), num_agents, state_dim, action_dim, "remarl::CentralQCritic") {}
};

/// Original MADDPG's critics (Lowe et al. 2017): agent i has its OWN centralised critic
/// Q_i(s, a_1, …, a_N), N networks of one architecture, θ = [θ_1; …; θ_N]. Joint samples are
/// read as agent-replicated: with `replicas = N`, joint sample c = b·N + i is scored by Q_i (the
/// DeterministicJointCritic layout, so actor i's step uses its own critic). The TD step needs
/// every critic trained, so `td_replicas()` = N asks the learner to replicate each transition N
/// times there (OffPolicyLearner does), each critic then fitting its own target
/// y_i = r + γ(1 − term) Q_i'(s', μ'(o')). Models JointActionCritic.
/// @tparam T float for training, double for gradient checks.
/// @tparam NetT each agent's critic network (nn::BasicMlp<T>, or a user's float Network).
template <class T = Scalar, class NetT = nn::BasicMlp<T>>
  requires CriticNetwork<NetT, T>
class PerAgentQCritic {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Net = NetT;
  struct Workspace {
    std::vector<nn::GrowMatrix<T>> input;  ///< per critic: (state_dim + N·action_dim) × its joint samples
    std::vector<typename Net::Cache> cache;
    std::vector<detail::InputGradientBuffer<Net, T>> dx;
    Matrix dq_i;                ///< 1 × a critic's joint samples
    Vector q;
    Vector scratch;             ///< a discarded parameter gradient (see CentralQCritic)
    Index joint = 0;
  };

  /// @param net one critic's architecture: input state_dim + num_agents·action_dim, output 1.
  PerAgentQCritic(Net net, Index num_agents, Index state_dim, Index action_dim)
      : net_(std::move(net)), num_agents_(num_agents), state_dim_(state_dim), action_dim_(action_dim) {
    detail::check_state_action_critic(net_, num_agents, state_dim, action_dim, "remarl::PerAgentQCritic");
  }

  [[nodiscard]] Index num_agents() const noexcept { return num_agents_; }
  [[nodiscard]] Index action_dim() const noexcept { return action_dim_; }
  [[nodiscard]] Index state_dim() const noexcept { return state_dim_; }
  [[nodiscard]] Index num_parameters() const noexcept { return num_agents_ * net_.num_parameters(); }
  /// The TD step replicates each transition once per critic.
  [[nodiscard]] Index td_replicas() const noexcept { return num_agents_; }
  [[nodiscard]] const Net& network() const noexcept { return net_; }

  /// Q_{c mod N}(s_b, joint action c) for every joint sample c; `replicas` must be N.
  const Vector& q(const Eigen::Ref<const Vector>& theta, const JointActionBatch<T>& batch, Workspace& ws) const {
    constexpr const char* where = "remarl::PerAgentQCritic::q";
    detail::check_joint_batch(batch, num_agents_, action_dim_, state_dim_, 0, where);
    REMARL_CHECK(batch.replicas == num_agents_, where, ": replicas is ", batch.replicas, " vs expected ", num_agents_,
                 " (joint sample b*N + i is scored by agent i's critic)");
    check_theta(theta, where);
    const Index J = batch.num_joint(), N = num_agents_, n = J / N, P = net_.num_parameters();
    ws.input.resize(static_cast<std::size_t>(N));
    ws.cache.resize(static_cast<std::size_t>(N));
    ws.dx.resize(static_cast<std::size_t>(N));
    ws.q.resize(J);
    ws.joint = J;
    for (Index i = 0; i < N; ++i) {
      nn::GrowMatrix<T>& xs = ws.input[static_cast<std::size_t>(i)];
      xs.resize(net_.input_size(), n);
      auto x = xs.view();
      for (Index b = 0; b < n; ++b) {
        x.col(b).head(state_dim_) = batch.states.col(b);
        x.col(b).tail(N * action_dim_) = batch.joint_actions.col(b * N + i);
      }
      const Matrix& y = net_.forward(theta.segment(i * P, P), x, ws.cache[static_cast<std::size_t>(i)]);
      for (Index b = 0; b < n; ++b) ws.q(b * N + i) = y(0, b);
    }
    return ws.q;
  }

  /// dθ_i += Σ_{c: c mod N = i} dq(c) ∂Q_i(c)/∂θ_i; dq_da = dq(c) ∂Q_{c mod N}(c)/∂[a_1; …; a_N].
  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                Eigen::Ref<Vector> dtheta, Matrix& dq_da) const {
    run_backward(theta, ws, dq, &dtheta, dq_da);
  }
  /// As backward, for dq_da alone.
  void backward_actions(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                        Matrix& dq_da) const {
    run_backward(theta, ws, dq, nullptr, dq_da);
  }

  /// PyTorch's default Linear init for each critic.
  void init(Eigen::Ref<Vector> theta, Rng& rng) const {
    check_theta(theta, "remarl::PerAgentQCritic::init");
    const Index P = net_.num_parameters();
    for (Index i = 0; i < num_agents_; ++i) detail::init_default(net_, theta.segment(i * P, P), rng);
  }

  /// Per joint sample (one critic scores it): the nn/flops.hpp counts of one network.
  [[nodiscard]] double forward_flops() const { return detail::forward_flops(net_); }
  [[nodiscard]] double train_flops() const { return 3.0 * forward_flops(); }
  [[nodiscard]] double action_gradient_flops() const { return 2.0 * forward_flops(); }

 private:
  void check_theta(const Eigen::Ref<const Vector>& theta, const char* where) const {
    REMARL_CHECK(theta.size() == num_parameters(), where, ": theta has ", theta.size(), " entries vs expected ",
                 num_parameters(), " (", num_agents_, " critics of ", net_.num_parameters(), ")");
  }
  void run_backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                    Eigen::Ref<Vector>* dtheta, Matrix& dq_da) const {
    const Index N = num_agents_, J = ws.joint, n = J / N, P = net_.num_parameters();
    REMARL_CHECK(J > 0 && dq.size() == J, "remarl::PerAgentQCritic::backward: dq has ", dq.size(),
                 " entries vs expected ", J, " (the joint samples of the last q)");
    if (dq_da.rows() != N * action_dim_ || dq_da.cols() != J) dq_da.resize(N * action_dim_, J);
    ws.dq_i.resize(1, n);
    for (Index i = 0; i < N; ++i) {
      for (Index b = 0; b < n; ++b) ws.dq_i(0, b) = dq(b * N + i);
      auto& cache = ws.cache[static_cast<std::size_t>(i)];
      auto& dx = ws.dx[static_cast<std::size_t>(i)];
      if (dtheta != nullptr) {
        net_.backward(theta.segment(i * P, P), cache, ws.dq_i, dtheta->segment(i * P, P), &dx);
      } else {
        detail::input_gradient(net_, theta.segment(i * P, P), cache, ws.dq_i, dx, ws.scratch);
      }
      const auto& dxv = nn::view(dx);
      for (Index b = 0; b < n; ++b) dq_da.col(b * N + i) = dxv.col(b).tail(N * action_dim_);
    }
  }

  Net net_;
  Index num_agents_, state_dim_, action_dim_;
};

/// FACMAC's critic: one utility network shared by all agents, Q_j = U(o_j, a_j) with input
/// [o_j; a_j] (no agent id, FACMAC's MAMuJoCo setting), mixed by a state-conditioned Mixer:
/// Q_tot = F(s, Q_1, …, Q_N). θ = [θ_U ; θ_F]. Models JointActionCritic.
///
/// Every joint sample evaluates its N utilities, so the actor step runs N·B·N utility columns
/// (the j ≠ i ones repeat across i; deduplicating them to 2·N·B is a possible optimisation).
/// @tparam MixerT a Mixer (VdnMixer<T>, or a QMIX-style monotonic mixer).
/// @tparam NetT the utility network U (nn::BasicMlp of the mixer's scalar, or a user's float Network).
template <Mixer MixerT, class NetT = nn::BasicMlp<typename MixerT::Scalar>>
  requires CriticNetwork<NetT, typename MixerT::Scalar>
class FactoredQCritic {
 public:
  using Scalar = typename MixerT::Scalar;
  using T = Scalar;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Net = NetT;
  /// The J·N-column buffers (input, its gradient) keep the largest batch's storage (nn::GrowMatrix).
  struct Workspace {
    nn::GrowMatrix<T> input;  ///< (obs_dim + action_dim) × J·N, column c·N + j = [o_{b(c),j}; a_j of c]
    typename Net::Cache cache;
    Matrix utilities;  ///< N × J
    Matrix states;     ///< state_dim × J: the states repeated per joint sample, for a mixer without replicas
    typename MixerT::Workspace mixer;
    Matrix dutil;      ///< N × J
    detail::InputGradientBuffer<Net, T> dx;
    Vector q;
    Vector mixer_scratch;  ///< the mixer's discarded parameter gradient in backward_actions
    Vector scratch;        ///< the utility's discarded one (a network without backward_input)
  };

  /// @param utility input obs_dim + action_dim, output 1.
  FactoredQCritic(Net utility, MixerT mixer, Index num_agents, Index obs_dim, Index state_dim, Index action_dim)
      : net_(std::move(utility)), mixer_(std::move(mixer)), num_agents_(num_agents), obs_dim_(obs_dim),
        state_dim_(state_dim), action_dim_(action_dim) {
    REMARL_CHECK(num_agents >= 1 && obs_dim >= 1 && state_dim >= 1 && action_dim >= 1,
                 "remarl::FactoredQCritic: num_agents ", num_agents, ", obs_dim ", obs_dim, ", state_dim ", state_dim,
                 ", action_dim ", action_dim, ", expected all >= 1");
    REMARL_CHECK(net_.input_size() == obs_dim + action_dim && net_.output_size() == 1,
                 "remarl::FactoredQCritic: utility network maps ", net_.input_size(), " -> ", net_.output_size(),
                 " vs expected ", obs_dim + action_dim, " -> 1 (obs_dim + action_dim inputs, one utility)");
  }

  [[nodiscard]] Index num_agents() const noexcept { return num_agents_; }
  [[nodiscard]] Index action_dim() const noexcept { return action_dim_; }
  [[nodiscard]] Index num_parameters() const noexcept { return net_.num_parameters() + mixer_.num_parameters(); }
  [[nodiscard]] const Net& utility() const noexcept { return net_; }
  [[nodiscard]] const MixerT& mixer() const noexcept { return mixer_; }

  const Vector& q(const Eigen::Ref<const Vector>& theta, const JointActionBatch<T>& batch, Workspace& ws) const {
    detail::check_joint_batch(batch, num_agents_, action_dim_, state_dim_, obs_dim_, "remarl::FactoredQCritic::q");
    check_theta(theta, "q");
    const Index J = batch.num_joint(), R = batch.replicas, N = num_agents_, A = action_dim_;
    ws.input.resize(obs_dim_ + A, J * N);
    auto input = ws.input.view();
    for (Index c = 0; c < J; ++c) {
      const Index b = c / R;
      for (Index j = 0; j < N; ++j) {
        input.col(c * N + j).head(obs_dim_) = batch.observations.col(b * N + j);
        input.col(c * N + j).tail(A) = batch.joint_actions.col(c).segment(j * A, A);
      }
    }
    const Matrix& u = net_.forward(theta.head(net_.num_parameters()), input, ws.cache);  // 1 × J·N
    ws.utilities = Eigen::Map<const Matrix>(u.data(), N, J);
    const auto theta_f = theta.tail(mixer_.num_parameters());
    if constexpr (MixerTakesReplicas<MixerT>) {
      // The R joint samples of a transition share its state: one state-conditioned pass each.
      ws.q = mixer_.forward(theta_f, batch.states, ws.utilities, ws.mixer, R);
    } else {
      if (ws.states.rows() != state_dim_ || ws.states.cols() != J) ws.states.resize(state_dim_, J);
      for (Index c = 0; c < J; ++c) ws.states.col(c) = batch.states.col(c / R);
      ws.q = mixer_.forward(theta_f, ws.states, ws.utilities, ws.mixer);
    }
    return ws.q;
  }

  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                Eigen::Ref<Vector> dtheta, Matrix& dq_da) const {
    check_theta(theta, "backward");
    const Index P = net_.num_parameters(), N = num_agents_, J = dq.size();
    mixer_.backward(theta.tail(mixer_.num_parameters()), ws.mixer, dq, dtheta.tail(mixer_.num_parameters()),
                    ws.dutil);
    // ∂L/∂Q_j of joint sample c is utility column c·N + j (the N × J matrix read as 1 × J·N).
    net_.backward(theta.head(P), ws.cache, Eigen::Map<const Matrix>(ws.dutil.data(), 1, J * N), dtheta.head(P),
                  &ws.dx);
    gather_action_gradient(ws, J, dq_da);
  }

  /// As backward, for dq_da alone: the utilities' parameter gradient is skipped, and the mixer's
  /// too when it has `backward_utilities` (else it goes to a scratch vector in `ws`). An actor
  /// step's critic pass.
  void backward_actions(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                        Matrix& dq_da) const {
    check_theta(theta, "backward_actions");
    const Index N = num_agents_, J = dq.size();
    if constexpr (MixerHasBackwardUtilities<MixerT>) {
      mixer_.backward_utilities(theta.tail(mixer_.num_parameters()), ws.mixer, dq, ws.dutil);
    } else {
      ws.mixer_scratch.setZero(mixer_.num_parameters());
      mixer_.backward(theta.tail(mixer_.num_parameters()), ws.mixer, dq, ws.mixer_scratch, ws.dutil);
    }
    detail::input_gradient(net_, theta.head(net_.num_parameters()), ws.cache,
                           Eigen::Map<const Matrix>(ws.dutil.data(), 1, J * N), ws.dx, ws.scratch);
    gather_action_gradient(ws, J, dq_da);
  }

  /// PyTorch's default Linear init for the utility network (FACMACCritic), then the mixer's own
  /// init when it has parameters (QmixMixer, VdnStateMixer).
  void init(Eigen::Ref<Vector> theta, Rng& rng) const {
    check_theta(theta, "init");
    detail::init_default(net_, theta.head(net_.num_parameters()), rng);
    if constexpr (requires(Eigen::Ref<Vector> t) { mixer_.init(t, rng); }) {
      if (mixer_.num_parameters() > 0) mixer_.init(theta.tail(mixer_.num_parameters()), rng);
    }
  }

  /// Dense-layer FLOPs of one joint sample's forward: N utilities (the mixer's small
  /// hypernetworks, O(state_dim·64) per sample, are not counted; nn/flops.hpp).
  [[nodiscard]] double forward_flops() const { return static_cast<double>(num_agents_) * detail::forward_flops(net_); }
  /// FLOPs of one joint sample's forward + backward with parameter gradients (the TD step).
  /// (forward, weight gradients, input gradients: 3 forwards; the TD step asks for dq_da too).
  [[nodiscard]] double train_flops() const { return 3.0 * forward_flops(); }
  /// FLOPs of one joint sample's forward + action-gradient backward (the actor step).
  [[nodiscard]] double action_gradient_flops() const { return 2.0 * forward_flops(); }

 private:
  /// dq_da(:, c) = [∂/∂a_1; …; ∂/∂a_N] of joint sample c, read from the utilities' input gradient
  /// (utility column c·N + j, its action rows).
  void gather_action_gradient(const Workspace& ws, Index J, Matrix& dq_da) const {
    const Index N = num_agents_, A = action_dim_;
    if (dq_da.rows() != N * A || dq_da.cols() != J) dq_da.resize(N * A, J);
    const auto& dx = nn::view(ws.dx);
    for (Index c = 0; c < J; ++c)
      for (Index j = 0; j < N; ++j) dq_da.col(c).segment(j * A, A) = dx.col(c * N + j).tail(A);
  }

  void check_theta(const Eigen::Ref<const Vector>& theta, const char* where) const {
    REMARL_CHECK(theta.size() == num_parameters(), "remarl::FactoredQCritic::", where, ": theta has ", theta.size(),
                 " entries vs expected ", num_parameters(), " (utility ", net_.num_parameters(), " + mixer ",
                 mixer_.num_parameters(), ")");
  }

  Net net_;
  MixerT mixer_;
  Index num_agents_, obs_dim_, state_dim_, action_dim_;
};

static_assert(JointActionCritic<CentralQCritic<float>> && JointActionCritic<CentralQCritic<double>>);
static_assert(JointActionCritic<PerAgentQCritic<float>> && JointActionCritic<PerAgentQCritic<double>>);
static_assert(JointActionCritic<FactoredQCritic<VdnMixer<float>>> &&
              JointActionCritic<FactoredQCritic<VdnMixer<double>>>);

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_JOINT_Q_CRITIC_HPP
