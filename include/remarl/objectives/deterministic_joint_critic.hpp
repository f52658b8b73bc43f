// remarl/objectives/deterministic_joint_critic.hpp — ∂Q/∂a_i at "own action here, level-(k−1) actions elsewhere" (eq. 11/12).
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_DETERMINISTIC_JOINT_CRITIC_HPP
#define REMARL_OBJECTIVES_DETERMINISTIC_JOINT_CRITIC_HPP

#include <concepts>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What DeterministicJointCritic hands a critic: B transitions and R joint actions per
/// transition (R = N for the actor step, R = 1 for a plain evaluation such as the TD loss).
/// Joint sample c = b·R + r belongs to transition b = c / R.
template <class T>
struct JointActionBatch {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  Eigen::Ref<const Matrix> states;         ///< state_dim × B
  Eigen::Ref<const Matrix> observations;   ///< obs_dim × B·N, column b·N + j
  Eigen::Ref<const Matrix> joint_actions;  ///< N·action_dim × B·R, column c = [a_1; …; a_N]
  Index replicas = 1;                      ///< R
  [[nodiscard]] Index num_joint() const noexcept { return joint_actions.cols(); }
};

/// Sizes a joint-action critic reports.
template <class C>
concept HasJointCriticSizes = requires(const C& c) {
  typename C::Scalar;
  typename C::Workspace;
  { c.num_agents() } -> std::convertible_to<Index>;
  { c.action_dim() } -> std::convertible_to<Index>;
  { c.num_parameters() } -> std::convertible_to<Index>;
};

/// `q(θ, batch, ws)`: the joint value of each of the batch's `num_joint()` joint samples.
template <class C>
concept HasJointQ = HasJointCriticSizes<C> &&
    requires(const C& c, const Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, 1>& theta,
             const JointActionBatch<typename C::Scalar>& batch, typename C::Workspace& ws) {
  { c.q(theta, batch, ws) } -> std::convertible_to<const Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, 1>&>;
};

/// `backward(θ, ws, dq, dθ, dq_da)`: through the last `q`, dθ += Σ_c dq(c) ∂Q(c)/∂θ and
/// dq_da (N·action_dim × num_joint) = dq(c) ∂Q(c)/∂[a_1; …; a_N] (the critic's input gradient).
template <class C>
concept HasJointQBackward = HasJointCriticSizes<C> &&
    requires(const C& c, const Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, 1>& v,
             Eigen::Ref<Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, 1>> dtheta,
             Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, Eigen::Dynamic>& dq_da, typename C::Workspace& ws) {
  c.backward(v, ws, v, dtheta, dq_da);
};

/// A critic of joint actions, a pure function of its flat parameters θ: the centralised
/// Q(s, a_1..a_N) of MADDPG and the mixed utilities F(s, Q_1(o_1,a_1), …, Q_N(o_N,a_N)) of FACMAC
/// (algorithms/joint_q_critic.hpp) both model it.
template <class C>
concept JointActionCritic = HasJointQ<C> && HasJointQBackward<C>;

namespace detail {
template <class C>
using CriticVector = Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, 1>;
template <class C>
using CriticMatrix = Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, Eigen::Dynamic>;
}  // namespace detail

/// dq_da = ∂(Σ_c dq(c) Q(c))/∂(joint actions) through the critic's last `q` on `ws`, without the
/// parameter gradient where the critic offers `backward_actions`; otherwise through `backward`
/// into `scratch` (sized here, then discarded). The actor side of every DDPG-style step.
template <JointActionCritic C>
void critic_action_gradient(const C& critic, const Eigen::Ref<const detail::CriticVector<C>>& theta,
                            typename C::Workspace& ws, const Eigen::Ref<const detail::CriticVector<C>>& dq,
                            detail::CriticMatrix<C>& dq_da, detail::CriticVector<C>& scratch) {
  if constexpr (requires { critic.backward_actions(theta, ws, dq, dq_da); }) {
    critic.backward_actions(theta, ws, dq, dq_da);
  } else {
    scratch.setZero(critic.num_parameters());
    critic.backward(theta, ws, dq, scratch, dq_da);
  }
}

/// The actor-side evaluation of ReMADDPG (eq. 11) and ReFACMAC (eq. 12). For B transitions and
/// every agent i it forms the joint action
///   a^(i) = (a_1^(k−1), …, a_i = μ_i(o_i), …, a_N^(k−1)),
/// evaluates all N·B joint actions in ONE batched critic pass and returns Q(s, a^(i)) and
/// ∂Q(s, a^(i))/∂a_i, the vector actor i back-propagates (−∂Q/∂a_i into μ_i, DPG).
///
/// The caller passes the "others" matrix, which fixes the level (docs/algorithms/refacmac.md):
/// level 1 of MADDPG passes the buffer's actions, level 1 of FACMAC the current actors' actions
/// (then every a^(i) is μ(o) and the gradients are FACMAC's centralised ones), level k ≥ 2 the
/// level-(k−1) actors' actions. Discrete (Gumbel-softmax) actions are one-hot vectors:
/// action_dim = n_actions.
///
/// Layout: agent column b·N + i throughout, as the actors' batches: `own`, `others` and
/// `action_gradient()` are action_dim × B·N, `q()` is B·N. The constructor's `batch_size`
/// sizes this object's matrices; the first `evaluate` of a batch size sizes the critic's
/// workspaces, and later ones allocate nothing.
///
/// @tparam Critic a JointActionCritic (its Scalar fixes float or double).
template <JointActionCritic Critic>
class DeterministicJointCritic {
 public:
  using Scalar = typename Critic::Scalar;
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

  /// @param critic the critic's architecture (copied; it holds no parameters).
  /// @param batch_size B to preallocate for (0: allocate on first use).
  explicit DeterministicJointCritic(Critic critic, Index batch_size = 0) : critic_(std::move(critic)) {
    REMARL_CHECK(batch_size >= 0, "remarl::DeterministicJointCritic: batch_size is ", batch_size, ", expected >= 0");
    if (batch_size > 0) prepare(batch_size);
  }

  [[nodiscard]] const Critic& critic() const noexcept { return critic_; }

  /// Evaluates the N·B joint actions "a_i = own, a_j = others for j ≠ i".
  /// @param theta the critic's parameters; @param states state_dim × B;
  /// @param observations obs_dim × B·N; @param own action_dim × B·N, μ_i(o_i) of the current actors;
  /// @param others action_dim × B·N, the level-(k−1) actions (level 1: see the class comment).
  void evaluate(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& states,
                const Eigen::Ref<const Matrix>& observations, const Eigen::Ref<const Matrix>& own,
                const Eigen::Ref<const Matrix>& others) {
    constexpr const char* where = "remarl::DeterministicJointCritic::evaluate";
    const Index N = critic_.num_agents(), A = critic_.action_dim(), B = states.cols();
    REMARL_CHECK(theta.size() == critic_.num_parameters(), where, ": theta has ", theta.size(),
                 " entries vs expected ", critic_.num_parameters(), " (the critic's num_parameters())");
    check_shape(own, A, B * N, where, "own actions", "action_dim x B*N, B = states.cols()");
    check_shape(others, A, B * N, where, "others' actions", "action_dim x B*N, B = states.cols()");
    check_shape(observations, -1, B * N, where, "observations", "obs_dim x B*N, B = states.cols()");
    prepare(B);
    // Agent column block b·N … b·N+N−1 of an action_dim × B·N matrix is transition b's stacked
    // joint action [a_1; …; a_N], so column b·N + i of `joint_` starts as others(b) and then
    // gets own_i in rows i·A … i·A+A−1.
    for (Index b = 0; b < B; ++b) {
      for (Index i = 0; i < N; ++i) {
        auto col = joint_.col(b * N + i);
        for (Index j = 0; j < N; ++j) col.segment(j * A, A) = (j == i ? own : others).col(b * N + j);
      }
    }
    const JointActionBatch<Scalar> batch{states, observations, joint_, N};
    q_ = critic_.q(theta, batch, ws_);
    // ∂Q(c)/∂(joint action c) with a unit seed per joint sample; θ's gradient is not needed.
    critic_action_gradient(critic_, theta, ws_, ones_, dq_da_, dtheta_);
    for (Index c = 0; c < B * N; ++c) grad_.col(c) = dq_da_.col(c).segment((c % N) * A, A);
  }

  /// B·N: entry b·N + i is Q(s_b, a^(i)), the value agent i's actor step maximises.
  [[nodiscard]] const Vector& q() const noexcept { return q_; }
  /// action_dim × B·N: column b·N + i is ∂Q(s_b, a^(i))/∂a_i at a_i = own.
  [[nodiscard]] const Matrix& action_gradient() const noexcept { return grad_; }
  /// N·action_dim × B·N: the joint actions of the last evaluate (column b·N + i = a^(i)).
  [[nodiscard]] const Matrix& joint_actions() const noexcept { return joint_; }

 private:
  void prepare(Index B) {
    const Index N = critic_.num_agents(), A = critic_.action_dim();
    if (joint_.cols() == B * N) return;
    joint_.resize(N * A, B * N);
    q_.resize(B * N);
    ones_.setOnes(B * N);
    grad_.resize(A, B * N);
    dq_da_.resize(N * A, B * N);
  }

  Critic critic_;
  typename Critic::Workspace ws_;
  Matrix joint_;
  Vector q_;
  Vector ones_;
  Vector dtheta_;  ///< scratch of critic_action_gradient (critics without backward_actions)
  Matrix dq_da_;
  Matrix grad_;
};

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_DETERMINISTIC_JOINT_CRITIC_HPP
