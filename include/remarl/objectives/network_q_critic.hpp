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
/// `OffPolicyCritic` (so OffPolicyLearner<NetworkQCritic<Net>> takes it): init(θ, rng) is the
/// network's init with output gain 1, and the FLOP counts follow nn/flops.hpp (NaN for a network
/// that reports no `multiply_adds()`). ∂Q/∂a is the network's input gradient (its backward with
/// dx, into a scratch dθ for `backward_actions`).
/// @tparam Net a Network (float), or a network over double with the same members, for gradient checks.
template <class Net>
class NetworkQCritic {
 public:
  using Scalar = typename detail::NetworkScalar<Net>::type;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  using Network = Net;
  struct Workspace {
    Matrix input;  ///< (state_dim + N·action_dim) × J
    typename Net::Cache cache;
    Matrix dx;
    Vector q;
    Vector scratch;  ///< backward_actions' discarded dθ
  };

  NetworkQCritic(Net net, Index num_agents, Index state_dim, Index action_dim)
      : net_(std::move(net)), num_agents_(num_agents), state_dim_(state_dim), action_dim_(action_dim) {
    REMARL_CHECK(num_agents >= 1 && state_dim >= 0 && action_dim >= 1,
                 "remarl::NetworkQCritic: num_agents = ", num_agents, ", state_dim = ", state_dim,
                 ", action_dim = ", action_dim, ", expected >= 1, >= 0, >= 1");
    REMARL_CHECK(net_.input_size() == state_dim + num_agents * action_dim && net_.output_size() == 1,
                 "remarl::NetworkQCritic: the network maps ", net_.input_size(), " -> ", net_.output_size(),
                 ", expected ", state_dim + num_agents * action_dim,
                 " -> 1 (state_dim + num_agents*action_dim inputs, one value)");
  }

  [[nodiscard]] Index num_agents() const noexcept { return num_agents_; }
  [[nodiscard]] Index action_dim() const noexcept { return action_dim_; }
  [[nodiscard]] Index state_dim() const noexcept { return state_dim_; }
  [[nodiscard]] Index num_parameters() const noexcept { return net_.num_parameters(); }
  [[nodiscard]] const Net& network() const noexcept { return net_; }

  /// Q(s_b, joint action c) for every joint sample c (transition b = c / replicas).
  const Vector& q(const Eigen::Ref<const Vector>& theta, const JointActionBatch<Scalar>& batch, Workspace& ws) const {
    check_shape(batch.states, state_dim_, -1, "remarl::NetworkQCritic::q", "batch.states", "state_dim x B");
    check_shape(batch.joint_actions, num_agents_ * action_dim_, batch.states.cols() * batch.replicas,
                "remarl::NetworkQCritic::q", "batch.joint_actions", "num_agents*action_dim x B*replicas");
    const Index J = batch.num_joint(), R = batch.replicas;
    if (ws.input.rows() != net_.input_size() || ws.input.cols() != J) ws.input.resize(net_.input_size(), J);
    for (Index c = 0; c < J; ++c) ws.input.col(c).head(state_dim_) = batch.states.col(c / R);
    ws.input.bottomRows(num_agents_ * action_dim_) = batch.joint_actions;
    ws.q = net_.forward(theta, ws.input, ws.cache).transpose();
    return ws.q;
  }

  /// dθ += Σ_c dq(c) ∂Q(c)/∂θ; dq_da = dq(c) ∂Q(c)/∂[a_1; …; a_N] (N·action_dim × J).
  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                Eigen::Ref<Vector> dtheta, Matrix& dq_da) const {
    net_.backward(theta, ws.cache, Eigen::Map<const Matrix>(dq.data(), 1, dq.size()), dtheta, &ws.dx);
    dq_da = ws.dx.bottomRows(num_agents_ * action_dim_);
  }

  /// dq_da alone (the actor step); the parameter gradient goes to a scratch vector.
  void backward_actions(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq,
                        Matrix& dq_da) const {
    ws.scratch.setZero(net_.num_parameters());
    backward(theta, ws, dq, ws.scratch, dq_da);
  }

  /// The network's init with output gain 1.
  void init(Eigen::Ref<Vector> theta, Rng& rng) const { net_.init(theta, rng, Scalar(1)); }

  /// FLOPs of one joint sample's forward (nn/flops.hpp's rule: 2 per multiply-add; NaN if unknown).
  [[nodiscard]] double forward_flops() const {
    if constexpr (requires { net_.multiply_adds(); }) {
      return 2.0 * static_cast<double>(net_.multiply_adds());
    } else {
      return std::numeric_limits<double>::quiet_NaN();
    }
  }
  /// Forward, weight gradients and input gradients: 3 forwards (as CentralQCritic counts).
  [[nodiscard]] double train_flops() const { return 3.0 * forward_flops(); }
  /// The actor step's forward and backward (this adapter computes the weight gradients too).
  [[nodiscard]] double action_gradient_flops() const { return 3.0 * forward_flops(); }

 private:
  Net net_;
  Index num_agents_, state_dim_, action_dim_;
};

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_NETWORK_Q_CRITIC_HPP
