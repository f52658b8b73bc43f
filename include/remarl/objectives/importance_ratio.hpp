// remarl/objectives/importance_ratio.hpp — ReMAPPO's joint importance ratio r'_i (paper eq. 7-8).
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_IMPORTANCE_RATIO_HPP
#define REMARL_OBJECTIVES_IMPORTANCE_RATIO_HPP

#include <algorithm>
#include <cmath>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// ReMAPPO's importance ratio for agent i at sample t (paper eq. 7-8):
///
///   r'_i = π'_i(a_i|o_i) / π_i(a_i|o_i) · Π_{j≠i} π^(k−1)_j(a_j|o_j) / π_j(a_j|o_j),
///
/// where π is the behaviour (rollout) policy, π' the policy being optimised and π^(k−1) the
/// others' policies of the previous reasoning level. The non-self product is a constant weight
/// (no gradient flows into it), computed once per level by `non_self_log_factor`, in log space
/// (`Σ_{j≠i} log π^(k−1)_j − log π_j`): with 27 agents the product of raw ratios over- or
/// underflows float long before the sum of logs does. The PPO clip then applies to the whole
/// product r'_i (`clipped_surrogate` in ppo_loss.hpp). At level 1, π^(0) = π and the factor is
/// exactly 1, which makes the loss MAPPO's eq. 5.
///
/// Dead or masked agents (`active` = 0) have factor 1 (log factor 0), are left out of the others'
/// products (an absent agent took no action), and contribute no loss (the learner skips them).
///
/// Layout: agent columns `s * n_agents + i` (sample s, agent i), as the environments write them.
struct ImportanceRatio {
  /// |log r'| is clamped here before the one `exp`, so the ratio, the loss and its gradient stay
  /// finite in float (e^30 ≈ 1e13). Beyond the clamp the surrogate's gradient is that of the
  /// clamped ratio (straight-through); the PPO clip has long since cut every branch that matters.
  static constexpr double kMaxLogRatio = 30.0;

  /// Writes `log Π_{j≠i, active} π^(k−1)_j / π_j` for every agent column.
  /// @param logp_prev  log π^(k−1)(a_j|o_j) per agent column (the previous level's policies)
  /// @param logp_old   log π(a_j|o_j) per agent column (the behaviour policy at collection)
  /// @param active     1 where the agent was alive (nullptr: all alive)
  /// @param n_agents   agents per sample (any number: 27 and more)
  /// @param log_factor output, same length; 0 for inactive columns
  static void non_self_log_factor(const Eigen::Ref<const Vector>& logp_prev,
                                  const Eigen::Ref<const Vector>& logp_old, const Flags* active,
                                  Index n_agents, Eigen::Ref<Vector> log_factor) {
    constexpr const char* where = "remarl::ImportanceRatio::non_self_log_factor";
    const Index n = logp_prev.size();
    REMARL_CHECK(n_agents >= 1 && n % n_agents == 0, where, ": ", n, " agent columns are not a multiple of ",
                 n_agents, " agents (columns are sample * n_agents + agent)");
    check_shape(logp_old, n, 1, where, "logp_old", "one entry per agent column, as logp_prev");
    check_shape(log_factor, n, 1, where, "log_factor", "one entry per agent column, as logp_prev");
    if (active != nullptr) check_shape(*active, n, 1, where, "active", "one flag per agent column");
    for (Index s = 0; s < n / n_agents; ++s) {
      const Index base = s * n_agents;
      double total = 0.0;  // Σ_j log π^(k−1)_j − log π_j over the live agents of sample s
      for (Index j = 0; j < n_agents; ++j)
        if (active == nullptr || (*active)(base + j))
          total += static_cast<double>(logp_prev(base + j)) - static_cast<double>(logp_old(base + j));
      for (Index i = 0; i < n_agents; ++i) {
        const bool live = active == nullptr || (*active)(base + i);
        const double own = static_cast<double>(logp_prev(base + i)) - static_cast<double>(logp_old(base + i));
        log_factor(base + i) = live ? static_cast<Scalar>(total - own) : Scalar(0);
      }
    }
  }

  /// The full ratio r'_i = exp(log π'_i − log π_i + log factor), with the log clamped to
  /// ±kMaxLogRatio (in the precision of T).
  template <class T>
  [[nodiscard]] static T ratio(T logp, T logp_old, T log_factor) noexcept {
    const T log_r = std::clamp<T>(logp - logp_old + log_factor, T(-kMaxLogRatio), T(kMaxLogRatio));
    return std::exp(log_r);
  }
};

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_IMPORTANCE_RATIO_HPP
