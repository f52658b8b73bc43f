// remarl/algorithms/joint_action_layout.hpp — agent-column actions laid out as a JointActionCritic's joint actions (views, TD replicas).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_JOINT_ACTION_LAYOUT_HPP
#define REMARL_ALGORITHMS_JOINT_ACTION_LAYOUT_HPP

#include <Eigen/Core>

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::detail {

/// Joint samples per transition in a TD step: the critic's `td_replicas()` (one per agent for
/// MADDPG's per-agent critics, algorithms/joint_q_critic.hpp) when it has one, else 1.
template <class Critic>
[[nodiscard]] Index td_replicas(const Critic& critic) {
  if constexpr (requires { critic.td_replicas(); }) {
    return static_cast<Index>(critic.td_replicas());
  } else {
    return 1;
  }
}

/// A `width` × n·N agent-column matrix (column t·N + i: agent i of sample t) read as the
/// N·width × n joint actions (the same memory).
template <class M>
[[nodiscard]] Eigen::Map<const Matrix> joint_view(const M& agent_columns, Index num_agents, Index width) {
  return {agent_columns.data(), num_agents * width, agent_columns.cols() / num_agents};
}

/// `joint` (N·A × n) itself when R = 1, else its columns repeated R times each into `out`.
[[nodiscard]] inline Eigen::Map<const Matrix> replicated(const Eigen::Map<const Matrix>& joint, Index R, Matrix& out) {
  if (R == 1) return joint;
  out.resize(joint.rows(), joint.cols() * R);
  for (Index t = 0; t < joint.cols(); ++t) out.middleCols(t * R, R).colwise() = joint.col(t);
  return {out.data(), out.rows(), out.cols()};
}

}  // namespace remarl::inline REMARL_ABI_NAMESPACE::detail

#endif  // REMARL_ALGORITHMS_JOINT_ACTION_LAYOUT_HPP
