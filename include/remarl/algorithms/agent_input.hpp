// remarl/algorithms/agent_input.hpp — the agent-id one-hot input [o_i ; one-hot i] of shared networks.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_AGENT_INPUT_HPP
#define REMARL_ALGORITHMS_AGENT_INPUT_HPP

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A network shared by all agents (MAPPO's actor, IPPO's V(o_i), FACMAC's utilities) tells the
/// agents apart by an agent-id one-hot appended to the observation (docs/architecture.md,
/// "Core decisions", Parameter sharing): input column = `[o_i ; e_i]`, `obs_dim + num_agents`
/// rows. These two functions are the only places the one-hot is written.

/// Writes `[obs ; one-hot(agent)]` into the column `dst` (`obs.size() + num_agents` rows).
template <class Dst, class Obs>
void write_agent_input(Dst&& dst, const Obs& obs, Index agent, Index num_agents) {
  const Index d = obs.size();
  dst.head(d) = obs;
  dst.tail(num_agents).setZero();
  dst(d + agent) = Scalar(1);
}

/// `out = [obs ; one-hot]` for rollout columns (`obs_dim × E·N`, column `e·N + i` is agent i),
/// resized to `(obs_dim + num_agents) × E·N`.
/// @throws remarl::Error when the column count is not a multiple of `num_agents`.
inline void agent_inputs(const Matrix& obs, Index num_agents, Matrix& out) {
  const Index cols = obs.cols(), d = obs.rows();
  REMARL_CHECK(num_agents >= 1 && cols % num_agents == 0, "remarl::agent_inputs: ", cols,
               " observation columns are not a multiple of ", num_agents,
               " agents (columns are copy * num_agents + agent)");
  out.resize(d + num_agents, cols);
  out.topRows(d) = obs;
  out.bottomRows(num_agents).setZero();
  for (Index c = 0; c < cols; ++c) out(d + c % num_agents, c) = Scalar(1);
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_AGENT_INPUT_HPP
