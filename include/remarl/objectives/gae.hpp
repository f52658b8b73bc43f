// remarl/objectives/gae.hpp — generalised advantage estimation that tells termination from truncation.
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_GAE_HPP
#define REMARL_OBJECTIVES_GAE_HPP

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Discount and trace settings of GAE (Schulman et al. 2015).
struct GaeParams {
  double gamma = 0.99;   ///< discount γ
  double lambda = 0.95;  ///< GAE trace λ (λ = 1: Monte-Carlo returns, λ = 0: one-step TD)
};

/// Generalised advantage estimates over `T` steps of `C` sequences, with the episode boundaries
/// of auto-resetting batched copies.
///
/// Layout: every per-step quantity is a `C × T` matrix, column `t` holding step `t` of all
/// sequences. Sequences are grouped by environment copy: with `E = terminated.rows()` copies,
/// sequence `c` belongs to copy `c / (C / E)` (one sequence per copy for a centralised V(s),
/// `num_agents` per copy, in agent-column order, for per-agent critics).
///
/// For step t of sequence c, with `v'` the value of the next observation:
///  - terminated: `δ_t = r_t − V_t` (no bootstrap: the episode really ended);
///  - truncated:  `δ_t = r_t + γ·B_t − V_t`, B_t = V(final observation) in `bootstrap_values`
///    (the time limit cut the episode; the state after it still has value);
///  - otherwise:  `δ_t = r_t + γ·V_{t+1} − V_t`, with `V_T = last_values`;
///  - `A_t = δ_t + γλ·(1 − ended_t)·A_{t+1}`, `returns = A + V` (the value targets).
/// Accumulates in double. `bootstrap_values` is read only where `truncated` is set.
///
/// @param rewards, values, bootstrap_values  C × T
/// @param last_values  C: V of the observation after the last step (ignored where it ended)
/// @param terminated, truncated  E × T flags of copy e at step t
/// @param advantages, returns  C × T outputs (resized if needed)
inline void compute_gae(const Matrix& rewards, const Matrix& values, const Matrix& bootstrap_values,
                        const Vector& last_values, const FlagMatrix& terminated, const FlagMatrix& truncated,
                        const GaeParams& params, Matrix& advantages, Matrix& returns) {
  constexpr const char* where = "remarl::compute_gae";
  const Index C = rewards.rows(), T = rewards.cols(), E = terminated.rows();
  REMARL_CHECK(params.gamma >= 0.0 && params.gamma <= 1.0, where, ": gamma is ", params.gamma,
               ", expected in [0, 1]");
  REMARL_CHECK(params.lambda >= 0.0 && params.lambda <= 1.0, where, ": lambda is ", params.lambda,
               ", expected in [0, 1]");
  REMARL_CHECK(E >= 1 && C % E == 0, where, ": ", C, " sequences cannot be grouped over ", E,
               " environment copies (sequences must be a multiple of terminated.rows())");
  check_shape(values, C, T, where, "values", "same shape as rewards");
  check_shape(bootstrap_values, C, T, where, "bootstrap_values", "same shape as rewards");
  check_shape(last_values, C, 1, where, "last_values", "one value per sequence");
  check_shape(terminated, E, T, where, "terminated", "copies x steps");
  check_shape(truncated, E, T, where, "truncated", "copies x steps");
  advantages.resize(C, T);
  returns.resize(C, T);
  const Index group = C / E;
  const double gamma = params.gamma, gl = params.gamma * params.lambda;
  for (Index c = 0; c < C; ++c) {
    const Index e = c / group;
    double next_adv = 0.0;
    double next_value = static_cast<double>(last_values(c));
    for (Index t = T - 1; t >= 0; --t) {
      const double v = values(c, t), r = rewards(c, t);
      double delta, carry;
      if (terminated(e, t)) {
        delta = r - v;
        carry = 0.0;
      } else if (truncated(e, t)) {
        delta = r + gamma * static_cast<double>(bootstrap_values(c, t)) - v;
        carry = 0.0;
      } else {
        delta = r + gamma * next_value - v;
        carry = gl * next_adv;
      }
      const double a = delta + carry;
      advantages(c, t) = static_cast<Scalar>(a);
      returns(c, t) = static_cast<Scalar>(a + v);
      next_adv = a;
      next_value = v;
    }
  }
}

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_GAE_HPP
