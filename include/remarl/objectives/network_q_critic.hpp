// remarl/objectives/network_q_critic.hpp — any Network as a joint-action critic Q(s, a_1..a_N) (one-line adapter).
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_NETWORK_Q_CRITIC_HPP
#define REMARL_OBJECTIVES_NETWORK_Q_CRITIC_HPP

#include <Eigen/Core>
#include <limits>
#include <utility>

#include "remarl/concepts/joint_action_critic.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/network_calls.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {
template <class Net>
struct NetworkScalar {
  using type = Scalar;
};
template <class Net>
  requires requires { typename Net::Scalar; }
struct NetworkScalar<Net> {
  using type = typename Net::Scalar;
};
}  // namespace detail

/// The one-line adapter from the Network convention (concepts/network.hpp: init(θ, rng, gain),
/// forward(θ, x, cache), backward(θ, cache, dy, dθ, dx)) to the JointActionCritic convention
/// (concepts/joint_action_critic.hpp: q(θ, batch, ws), backward(θ, ws, dq, dθ, dq_da)):
/// @code
///   remarl::NetworkQCritic critic(my_net, num_agents, state_dim, action_dim);  // Q(s, a_1..a_N) = my_net([s; a])
/// @endcode
/// The network's input is [s; a_1; …; a_N] (state_dim + num_agents·action_dim rows) and its output
/// one value; the critic is MADDPG's centralised Q (observations unused). It models
/// `OffPolicyCritic` (so OffPolicyLearner<NetworkQCritic<Net>> takes it): init(θ, rng) is
/// detail::init_default (PyTorch's Linear init for nn::Mlp, else the network's init with output
/// gain 1), and the FLOP counts follow nn/flops.hpp (NaN for a network
/// that reports no `multiply_adds()`). ∂Q/∂a is the network's input gradient (its backward with
/// dx, into a scratch dθ for `backward_actions`).
/// @tparam Net a Network (float), or a network over double with the same members, for gradient checks.
/// @tparam T the scalar: Net's `Scalar` when it declares one, else float.
template <class Net, class T = typename detail::NetworkScalar<Net>::type>
class NetworkQCritic {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using QNetwork = Net;  ///< the wrapped network type (not named `Network`: that is the concept)
  /// The J-column buffers (input, its gradient) keep the largest batch's storage (nn::GrowMatrix).
  struct Workspace {
    nn::GrowMatrix<Scalar> input;  ///< (state_dim + N·action_dim) × J
    typename Net::Cache cache;
    detail::InputGradientBuffer<Net, Scalar> dx;
    Vector q;
    Vector scratch;  ///< a discarded parameter gradient (backward_actions of a network without backward_input)
  };

  /// @param net input size must be state_dim + num_agents·action_dim, output size 1.
  /// @param who the name in error messages (CentralQCritic passes its own).
  NetworkQCritic(Net net, Index num_agents, Index state_dim, Index action_dim,
                 const char* who = "remarl::NetworkQCritic")
      : net_(std::move(net)), num_agents_(num_agents), state_dim_(state_dim), action_dim_(action_dim), who_(who) {
    REMARL_CHECK(num_agents >= 1 && state_dim >= 0 && action_dim >= 1, who, ": num_agents ", num_agents,
                 ", state_dim ", state_dim, ", action_dim ", action_dim, ", expected >= 1, >= 0, >= 1");
    REMARL_CHECK(net_.input_size() == state_dim + num_agents * action_dim && net_.output_size() == 1, who,
                 ": network maps ", net_.input_size(), " -> ", net_.output_size(), " vs expected ",
                 state_dim + num_agents * action_dim, " -> 1 (state_dim + num_agents*action_dim inputs, one value)");
  }

  [[nodiscard]] Index num_agents() const noexcept { return num_agents_; }
  [[nodiscard]] Index action_dim() const noexcept { return action_dim_; }
  [[nodiscard]] Index state_dim() const noexcept { return state_dim_; }
  [[nodiscard]] Index num_parameters() const noexcept { return net_.num_parameters(); }
  [[nodiscard]] const Net& network() const noexcept { return net_; }

  /// Q(s_b, joint action c) for every joint sample c (transition b = c / replicas).
  const Vector& q(const Eigen::Ref<const Vector>& theta, const JointActionBatch<Scalar>& batch, Workspace& ws) const {
    REMARL_CHECK(batch.replicas >= 1, who_, "::q: replicas is ", batch.replicas, ", expected >= 1");
    check_shape(batch.states, state_dim_, -1, who_, "states", "state_dim x B");
    check_shape(batch.joint_actions, num_agents_ * action_dim_, batch.states.cols() * batch.replicas, who_,
                "joint actions", "num_agents*action_dim x B*replicas");
    const Index J = batch.num_joint(), R = batch.replicas;
    ws.input.resize(net_.input_size(), J);
    auto input = ws.input.view();
    for (Index c = 0; c < J; ++c) input.col(c).head(state_dim_) = batch.states.col(c / R);
    input.bottomRows(num_agents_ * action_dim_) = batch.joint_actions;
    ws.q = net_.forward(theta, input, ws.cache).transpose();
    return ws.q;
  }

  /// dθ += Σ_c dq(c) ∂Q(c)/∂θ; dq_da = dq(c) ∂Q(c)/∂[a_1; …; a_N] (N·action_dim × J).
  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                Eigen::Ref<Vector> dtheta, Matrix& dq_da) const {
    net_.backward(theta, ws.cache, Eigen::Map<const Matrix>(dq.data(), 1, dq.size()), dtheta, &ws.dx);
    dq_da = nn::view(ws.dx).bottomRows(num_agents_ * action_dim_);
  }

  /// As backward, for dq_da alone (no parameter gradient: an actor step's critic pass; a network
  /// without `backward_input` computes one into a scratch vector, nn/network_calls.hpp).
  void backward_actions(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                        Matrix& dq_da) const {
    detail::input_gradient(net_, theta, ws.cache, Eigen::Map<const Matrix>(dq.data(), 1, dq.size()), ws.dx,
                           ws.scratch);
    dq_da = nn::view(ws.dx).bottomRows(num_agents_ * action_dim_);
  }

  /// PyTorch's default Linear init (FACMAC's MADDPGCritic) for nn::Mlp: U(±1/√fan_in) for weights
  /// and biases; any other network: its own init with output gain 1 (nn/network_calls.hpp).
  void init(Eigen::Ref<Vector> theta, Rng& rng) const { detail::init_default(net_, theta, rng); }

  /// Dense-layer FLOPs of one joint sample's forward (nn/flops.hpp's rule; NaN if unknown).
  [[nodiscard]] double forward_flops() const { return detail::forward_flops(net_); }
  /// FLOPs of one joint sample's forward + backward with parameter gradients (the TD step).
  /// (forward, weight gradients, input gradients: 3 forwards; the TD step asks for dq_da too).
  [[nodiscard]] double train_flops() const { return 3.0 * forward_flops(); }
  /// FLOPs of one joint sample's forward + action-gradient backward (the actor step): 2 forwards
  /// with `backward_input`, 3 when the weight gradients are computed and discarded.
  [[nodiscard]] double action_gradient_flops() const {
    constexpr bool kInputOnly = requires(const Net& n, const Vector& t, typename Net::Cache& c, const Matrix& dy,
                                         Matrix& dx) { n.backward_input(t, c, dy, dx); };
    return (kInputOnly ? 2.0 : 3.0) * forward_flops();
  }

 private:
  Net net_;
  Index num_agents_, state_dim_, action_dim_;
  const char* who_;
};

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_NETWORK_Q_CRITIC_HPP
