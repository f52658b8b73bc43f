// remarl/objectives/deterministic_joint_critic.hpp — ∂Q/∂a_i at "own action here, level-(k−1) actions elsewhere" (eq. 11/12).
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_DETERMINISTIC_JOINT_CRITIC_HPP
#define REMARL_OBJECTIVES_DETERMINISTIC_JOINT_CRITIC_HPP

#include <concepts>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/concepts/joint_action_critic.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/grow_matrix.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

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
    auto joint = joint_.view();
    for (Index b = 0; b < B; ++b) {
      for (Index i = 0; i < N; ++i) {
        auto col = joint.col(b * N + i);
        for (Index j = 0; j < N; ++j) col.segment(j * A, A) = (j == i ? own : others).col(b * N + j);
      }
    }
    const JointActionBatch<Scalar> batch{states, observations, joint, N};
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
  [[nodiscard]] typename nn::GrowMatrix<Scalar>::ConstView joint_actions() const noexcept { return joint_.view(); }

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
  nn::GrowMatrix<Scalar> joint_;  ///< keeps the largest B's storage (N·action_dim × B·N, the largest buffer here)
  Vector q_;
  Vector ones_;
  Vector dtheta_;  ///< scratch of critic_action_gradient (critics without backward_actions)
  Matrix dq_da_;
  Matrix grad_;
};

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_DETERMINISTIC_JOINT_CRITIC_HPP
