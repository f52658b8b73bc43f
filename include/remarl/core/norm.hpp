// remarl/core/norm.hpp — sums of squares of float (or double) arrays, accumulated in double.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_NORM_HPP
#define REMARL_CORE_NORM_HPP

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {
/// Independent double accumulators: enough to cover the FMA latency with AVX-512's 8 doubles
/// per vector (the compiler vectorises the fixed inner loop). The order of the sum is fixed by
/// this code, not by Eigen's reduction, so it is the same for any vector width.
inline constexpr int kNormLanes = 32;

template <class Term>
double lane_sum(Index n, Term&& term) {
  double acc[kNormLanes] = {};
  Index i = 0;
  for (; i + kNormLanes <= n; i += kNormLanes)
    for (int j = 0; j < kNormLanes; ++j) acc[j] += term(i + j);
  for (int w = kNormLanes / 2; w >= 1; w /= 2)
    for (int j = 0; j < w; ++j) acc[j] += acc[j + w];
  double s = acc[0];
  for (; i < n; ++i) s += term(i);
  return s;
}
}  // namespace detail

/// Σ x_i² over `n` contiguous values, each converted to double before it is squared. The
/// gradient clip and the recursion's level steps need the norm of float vectors without float
/// rounding; `v.cast<double>().squaredNorm()` gives the same number to ~1e-15 relative but is
/// not vectorised by Eigen 3.4 (about 10x slower on a 127 k-parameter actor).
template <class T>
[[nodiscard]] double sum_of_squares(const T* x, Index n) noexcept {
  return detail::lane_sum(n, [x](Index i) {
    const double v = static_cast<double>(x[i]);
    return v * v;
  });
}

/// Σ (a_i − b_i)² over `n` contiguous values, the difference taken in double.
template <class T>
[[nodiscard]] double squared_distance(const T* a, const T* b, Index n) noexcept {
  return detail::lane_sum(n, [a, b](Index i) {
    const double v = static_cast<double>(a[i]) - static_cast<double>(b[i]);
    return v * v;
  });
}

}  // namespace remarl

#endif  // REMARL_CORE_NORM_HPP
