// remarl/nn/linear_schedule.hpp — linear annealing of a learning rate (or any coefficient).
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_LINEAR_SCHEDULE_HPP
#define REMARL_NN_LINEAR_SCHEDULE_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// `at(step)` goes linearly from `start` (step 0) to `end` (step >= total_steps) and stays
/// there, as PPO's learning-rate annealing (`lr · (1 − update / num_updates)`) does.
/// @code
/// nn::LinearSchedule lr{.start = 3e-4, .end = 0.0, .total_steps = num_updates};
/// adam.step(theta, grad, static_cast<float>(lr.at(update)));
/// @endcode
struct LinearSchedule {
  double start = 0.0;
  double end = 0.0;
  std::int64_t total_steps = 1;  ///< >= 1

  /// Throws remarl::Error if start/end are not finite or total_steps < 1.
  void validate() const {
    REMARL_CHECK(std::isfinite(start) && std::isfinite(end), "remarl::LinearSchedule: start = ",
                 start, ", end = ", end, ", expected finite values");
    REMARL_CHECK(total_steps >= 1, "remarl::LinearSchedule: total_steps = ", total_steps,
                 ", expected >= 1");
  }
  /// Value at `step` (>= 0), clamped to `end` after total_steps.
  [[nodiscard]] double at(std::int64_t step) const {
    validate();
    REMARL_CHECK(step >= 0, "remarl::LinearSchedule::at: step = ", step, ", expected >= 0");
    const double frac = static_cast<double>(std::min(step, total_steps)) / static_cast<double>(total_steps);
    return start + (end - start) * frac;
  }
};

}  // namespace remarl::nn

#endif  // REMARL_NN_LINEAR_SCHEDULE_HPP
