// remarl/concepts/joint_action_critic.hpp — the JointActionCritic contract (and what an off-policy learner adds to it).
// SPDX-License-Identifier: MIT
#ifndef REMARL_CONCEPTS_JOINT_ACTION_CRITIC_HPP
#define REMARL_CONCEPTS_JOINT_ACTION_CRITIC_HPP

#include <Eigen/Core>
#include <concepts>

#include "remarl/core/abi.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What DeterministicJointCritic (objectives/deterministic_joint_critic.hpp) hands a critic: B transitions and R joint actions per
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

/// `init(θ, rng)`: fills the critic's θ from `rng` alone (OffPolicyLearner calls it once).
template <class C>
concept HasJointCriticInit = requires(const C& c, Eigen::Ref<Eigen::Matrix<typename C::Scalar, Eigen::Dynamic, 1>> theta,
                                      Rng& rng) { c.init(theta, rng); };

/// FLOP counts per joint sample for `update_flops` (nn/flops.hpp's rule): `forward_flops()` (one
/// forward), `train_flops()` (the TD step's forward and backward), `action_gradient_flops()`
/// (the actor step's forward and dq/da); NaN when unknown. OffPolicyLearner's
/// `iteration_flops()` needs them (only that member: a critic without them trains).
template <class C>
concept HasJointCriticFlops = requires(const C& c) {
  { c.forward_flops() } -> std::convertible_to<double>;
  { c.train_flops() } -> std::convertible_to<double>;
  { c.action_gradient_flops() } -> std::convertible_to<double>;
};

/// What OffPolicyLearner<Critic> (algorithms/off_policy_learner.hpp) needs of its critic: a
/// JointActionCritic over float with `init(θ, rng)` (its constructor calls it). Optional members
/// it uses when present or when asked: `backward_actions(θ, ws, dq, dq_da)` (dq/da without the
/// parameter pass), `td_replicas()`, and the HasJointCriticFlops counts for `iteration_flops()`.
/// `NetworkQCritic` (objectives/network_q_critic.hpp) makes one of any Network.
template <class C>
concept OffPolicyCritic = JointActionCritic<C> && std::same_as<typename C::Scalar, Scalar> && HasJointCriticInit<C>;

/// The first requirement of `JointActionCritic` that C misses, as ONE static_assert stating the
/// expected signature; true when C models it. `check_joint_action_critic<C, true>()` checks
/// `OffPolicyCritic` (float, init) too.
template <class C, bool kOffPolicy = false>
consteval bool check_joint_action_critic() {
  if constexpr (!requires { typename C::Scalar; typename C::Workspace; }) {
    static_assert(HasJointCriticSizes<C>,
                  "remarl::JointActionCritic: the critic needs nested types `Scalar` (float or double) and "
                  "`Workspace` (default-constructible; the activations of the last q)");
  } else if constexpr (!HasJointCriticSizes<C>) {
    static_assert(HasJointCriticSizes<C>,
                  "remarl::JointActionCritic: the critic needs `Index num_agents() const`, `Index action_dim() "
                  "const` and `Index num_parameters() const`");
  } else if constexpr (!HasJointQ<C>) {
    static_assert(HasJointQ<C>,
                  "remarl::JointActionCritic: q must be callable as `const Vector& q(const Eigen::Ref<const Vector>& "
                  "theta, const JointActionBatch<Scalar>& batch, Workspace& ws) const` (Vector over Scalar)");
  } else if constexpr (!HasJointQBackward<C>) {
    static_assert(HasJointQBackward<C>,
                  "remarl::JointActionCritic: backward must be callable as `void backward(const Eigen::Ref<const "
                  "Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq, Eigen::Ref<Vector> dtheta, "
                  "Matrix& dq_da) const` (Vector, Matrix over Scalar)");
  } else if constexpr (kOffPolicy && !std::same_as<typename C::Scalar, Scalar>) {
    static_assert(std::same_as<typename C::Scalar, Scalar>,
                  "remarl::OffPolicyCritic: the learner trains in float: `Scalar` must be remarl::Scalar (float)");
  } else if constexpr (kOffPolicy && !HasJointCriticInit<C>) {
    static_assert(HasJointCriticInit<C>,
                  "remarl::OffPolicyCritic: init must be callable as `void init(Eigen::Ref<Vector> theta, Rng& rng) "
                  "const` (OffPolicyLearner initialises the critic's theta with it)");
  }
  if constexpr (kOffPolicy) {
    return OffPolicyCritic<C>;
  } else {
    return JointActionCritic<C>;
  }
}

}  // namespace remarl

#endif  // REMARL_CONCEPTS_JOINT_ACTION_CRITIC_HPP
