// remarl/algorithms/epsilon_greedy.hpp — masked argmax and ε-greedy choice over available discrete actions.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_EPSILON_GREEDY_HPP
#define REMARL_ALGORITHMS_EPSILON_GREEDY_HPP

#include <cstdint>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The available action with the largest value in column `q_col` of `q` (ties: the lowest
/// index); `masks(a, mask_col) != 0` marks action a available (the two columns differ where q
/// holds a slice of the batch the masks cover, as a value-based learner's gradient chunk does).
/// An unavailable action is never returned, whatever its value (NaN included).
/// @throws remarl::Error when no action of the column is available (an env must keep at least one).
template <class Q, class M>
[[nodiscard]] Index masked_argmax(const Q& q, Index q_col, const M& masks, Index mask_col) {
  Index best = -1;
  for (Index a = 0; a < q.rows(); ++a) {
    if (masks(a, mask_col) == 0) continue;
    if (best < 0 || q(a, q_col) > q(best, q_col)) best = a;
  }
  REMARL_CHECK(best >= 0, "remarl::masked_argmax: column ", mask_col,
               " has no available action; the env's action mask must allow at least one (e.g. no-op)");
  return best;
}

/// masked_argmax of column `col` of both `q` and `masks`.
template <class Q, class M>
[[nodiscard]] Index masked_argmax(const Q& q, const M& masks, Index col) {
  return masked_argmax(q, col, masks, col);
}

/// max over the available actions of column `col` (the TD target's max_a Q(o', a)).
template <class Q, class M>
[[nodiscard]] auto masked_max(const Q& q, const M& masks, Index col) {
  return q(masked_argmax(q, masks, col), col);
}

/// A uniformly drawn available action of column `col` (one `rng.below` draw).
template <class M>
[[nodiscard]] Index uniform_available(const M& masks, Index col, Rng& rng) {
  Index count = 0;
  for (Index a = 0; a < masks.rows(); ++a) count += masks(a, col) != 0 ? 1 : 0;
  REMARL_CHECK(count >= 1, "remarl::uniform_available: column ", col,
               " has no available action; the env's action mask must allow at least one (e.g. no-op)");
  auto k = static_cast<Index>(rng.below(static_cast<std::uint64_t>(count)));
  for (Index a = 0; a < masks.rows(); ++a) {
    if (masks(a, col) == 0) continue;
    if (k-- == 0) return a;
  }
  return -1;  // unreachable
}

/// ε-greedy over the available actions, column by column: with probability ε a uniformly
/// drawn available action, else the masked argmax. Draws from `rng` in column order (one
/// `uniform()` per column, plus one `below` when exploring), so a seed gives one sequence.
template <class Q>
void epsilon_greedy(const Q& q, const FlagMatrix& masks, double epsilon, Rng& rng, VectorI& actions) {
  REMARL_CHECK(masks.rows() == q.rows() && masks.cols() == q.cols(), "remarl::epsilon_greedy: masks are ",
               masks.rows(), " x ", masks.cols(), " vs Q values ", q.rows(), " x ", q.cols(),
               " (n_actions x columns expected for both)");
  if (actions.size() != q.cols()) actions.resize(q.cols());
  for (Index c = 0; c < q.cols(); ++c) {
    const bool explore = rng.uniform() < epsilon;
    actions(c) = static_cast<int>(explore ? uniform_available(masks, c, rng) : masked_argmax(q, masks, c));
  }
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_EPSILON_GREEDY_HPP
