// remarl/recursion/gsppm.hpp — gsppm(): recursion to the k -> infinity fixed point (paper eq. 16).
// SPDX-License-Identifier: MIT
#ifndef REMARL_RECURSION_GSPPM_HPP
#define REMARL_RECURSION_GSPPM_HPP

#include <cmath>
#include <cstddef>
#include <optional>
#include <variant>
#include <vector>

#include "remarl/concepts/learner.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/recursion/recursion.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What gsppm() reached.
struct GsppmResult {
  /// The last level run; the learner holds theta^(levels).
  int levels = 0;
  /// `step_sizes[k-1] = ||theta^(k) - theta^(k-1)||`, one per level run.
  std::vector<double> step_sizes;
  /// True when the last step size is below `tol` (the fixed point was reached to `tol`).
  bool converged = false;
};

/// The Generalized Semi-Proximal Point Method (paper eq. 16): runs recursion levels
/// `theta_i^(k) = theta_i + eta_i grad_i J_i(theta_i, theta_-i^(k-1))`, every level from the same
/// snapshot, until `||theta^(k) - theta^(k-1)|| < tol` or `max_levels` levels have run. The
/// limit solves `theta_i^(inf) = theta_i + eta_i grad_i J_i(theta_i, theta_-i^(inf))`; Theorem 6.2
/// guarantees it when `eta < 1 / (L (N - 1))`. Not converging is reported, not thrown. The
/// optional hooks `begin_update()` / `end_update()` are called once, as by Recursion::update.
/// @param learner     any remarl::Learner; left at the last level reached
/// @param tol         step-size threshold (> 0, finite)
/// @param max_levels  level budget (>= 1)
/// @throws remarl::Error when `tol <= 0`, `tol` is not finite or `max_levels < 1`.
template <Learner L>
GsppmResult gsppm(L& learner, double tol, int max_levels) {
  static_assert(HasPolicyDistance<L>,
                "remarl::gsppm: cannot measure ||theta^(k) - theta^(k-1)|| for Learner::Policies; "
                "see the customisation points in remarl/concepts/learner.hpp.");
  REMARL_CHECK(std::isfinite(tol) && tol > 0.0, "remarl::gsppm: tol must be finite and > 0 (", tol,
               " vs > 0). It is the step size ||theta^(k) - theta^(k-1)|| at which to stop, e.g. 1e-10.");
  REMARL_CHECK(max_levels >= 1, "remarl::gsppm: max_levels must be >= 1 (", max_levels,
               " vs >= 1). It bounds the number of recursion levels run.");
  GsppmResult result;
  result.step_sizes.reserve(static_cast<std::size_t>(max_levels));
  std::monostate ignored;
  detail::call_hook<false>(learner, ignored);
  using State = typename L::State;
  using Policies = typename L::Policies;
  const State s0 = learner.state();
  std::optional<Policies> prev;
  detail::assign_into(prev, learner.policies());
  // Recursion's level loop, stopping at the first step below tol.
  result.levels = detail::run_levels(learner, &s0, prev, 1, max_levels, [&](int, auto&&, double step) {
    result.step_sizes.push_back(step);
    result.converged = step < tol;
    return result.converged;
  });
  detail::call_hook<true>(learner, ignored);
  return result;
}

}  // namespace remarl

#endif  // REMARL_RECURSION_GSPPM_HPP
