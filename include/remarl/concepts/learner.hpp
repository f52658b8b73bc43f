// remarl/concepts/learner.hpp — the Learner contract that Recursion<K, Learner> and gsppm need.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CONCEPTS_LEARNER_HPP
#define REMARL_CONCEPTS_LEARNER_HPP

#include <Eigen/Core>
#include <cmath>
#include <concepts>
#include <type_traits>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/core/norm.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A *learner* owns every agent's parameters and optimiser state and runs one full update of
/// its algorithm (all epochs and minibatches, or one gradient step) on its current data, with
/// every agent responding to the non-self policies it is handed (docs/recursion.md, "The Learner contract").
/// Skeleton (one comment per member; see docs/recursion.md for a complete 30-line learner):
/// @code
/// struct MyLearner {
///   using State = ...;     // params + optimiser moments + counters (+ any RNG used in update)
///   using Policies = ...;  // what the others respond to, e.g. the actors' flat parameters
///   const State& state() const;          // a copyable snapshot (a reference avoids a copy)
///   void restore(const State& s);        // state() == s afterwards, bit for bit
///   const Policies& policies() const;    // the current policies of all agents
///   Stats update(const Policies& p, int level);  // level k: agent i steps against p's non-self
///                                        // part, theta^(k-1) (eq. 1-2); `update(p)` also works
///   // optional: B begin_update();  E end_update();   (once per Recursion::update; results in the report)
///   // optional: double distance(const Policies& a, const Policies& b) const;
///   // optional: void save_state(State& out) const;  (the snapshot into existing storage)
/// };
/// @endcode
/// Each requirement is its own named concept, so a compiler names the one that is missing
/// ("required for the satisfaction of 'HasRestore<L>' ... 'l.restore(s)' is invalid").

/// `L::State` exists and `state()` (const) returns a snapshot: parameters, optimiser moments,
/// step counters and any RNG the update draws from. Returning `const State&` avoids a copy.
template <class L>
concept HasState = requires(const L& cl) {
  typename L::State;
  requires std::copy_constructible<typename L::State>;
  { cl.state() } -> std::convertible_to<typename L::State>;
};

/// The optional `save_state(out)`: writes the snapshot `state()` returns into `out`, reusing its
/// storage. Recursion keeps one level-0 snapshot across updates and fills it through this hook
/// when present: a `state()` returning a reference to the learner's own snapshot storage would
/// otherwise cost two copies of the parameters and moments per update, not one.
template <class L>
concept HasSaveState = HasState<L> && requires(const L& cl, typename L::State& s) {
  cl.save_state(s);
};

/// `restore(s)` puts the learner back exactly in snapshot `s` (level k restarts from it).
template <class L>
concept HasRestore = requires(L& l, const typename L::State& s) {
  l.restore(s);
};

/// `L::Policies` exists and `policies()` (const) returns what the other agents respond to
/// (for PPO: the actor's flat parameter vector). Recursion keeps one copy, the level-(k-1)
/// policies, and reuses its storage across levels and updates.
template <class L>
concept HasPolicies = requires(const L& cl) {
  typename L::Policies;
  requires std::copy_constructible<typename L::Policies>;
  { cl.policies() } -> std::convertible_to<typename L::Policies>;
};

/// The level-aware update `update(p, level)`: recursion level `level` (>= 1) of the algorithm's
/// full update, every agent i responding to the non-self part of `p`, the level-(k-1) policies.
/// At level 1 the others play the policies that produced the learner's data (p is then the
/// pre-update policies): a PPO learner's non-self factor is exactly 1, an off-policy learner
/// takes the others' actions from its replay buffer; at level k >= 2 they play `p`.
template <class L>
concept HasLevelUpdate = requires(L& l, const typename L::Policies& p, int level) {
  l.update(p, level);
};

/// `update(p)` (level-unaware) runs the algorithm's full update with every agent i responding to
/// the non-self part of `p` (at level 1, `p` is the pre-update policies).
template <class L>
concept HasPlainUpdate = requires(L& l, const typename L::Policies& p) {
  l.update(p);
};

/// A learner updates through `update(p, level)` (preferred: it is told its level) or `update(p)`.
/// Either may return a stats value.
template <class L>
concept HasUpdate = HasLevelUpdate<L> || HasPlainUpdate<L>;

/// The contract of Recursion<K, Learner> and gsppm (docs/recursion.md, "The Learner contract"). See the file comment above.
template <class L>
concept Learner = HasState<L> && HasRestore<L> && HasPolicies<L> && HasUpdate<L>;

/// The first requirement of `Learner` that L misses, as ONE static_assert stating the expected
/// member; true when L models Learner. `Recursion<K, L>` checks its learner with it; write
/// `static_assert(remarl::check_learner<MyLearner>());` next to a learner.
template <class L>
consteval bool check_learner() {
  if constexpr (!requires { typename L::State; }) {
    static_assert(HasState<L>,
                  "remarl::Learner: the learner needs a nested copyable type `State` (the snapshot Recursion "
                  "restores before each level)");
  } else if constexpr (!HasState<L>) {
    static_assert(HasState<L>, "remarl::Learner: `State` must be copy-constructible and `State state() const` callable");
  } else if constexpr (!HasRestore<L>) {
    static_assert(HasRestore<L>, "remarl::Learner: restore must be callable as `void restore(const State& s)`");
  } else if constexpr (!requires { typename L::Policies; }) {
    static_assert(HasPolicies<L>,
                  "remarl::Learner: the learner needs a nested copyable type `Policies` (theta of every agent, "
                  "what level k-1 hands to level k)");
  } else if constexpr (!HasPolicies<L>) {
    static_assert(HasPolicies<L>,
                  "remarl::Learner: `Policies` must be copy-constructible and `Policies policies() const` callable");
  } else if constexpr (!HasUpdate<L>) {
    static_assert(HasUpdate<L>,
                  "remarl::Learner: update must be callable as `update(const Policies& previous_level, int level)` "
                  "or `update(const Policies& previous_level)`");
  }
  return Learner<L>;
}

/// The optional hook `begin_update()`, called once before the first level. Its return value (if
/// any) lands in the report's `begin_stats`.
template <class L>
concept HasBeginUpdate = requires(L& l) {
  l.begin_update();
};

/// The optional hook `end_update()`, called once after the last level (a PPO learner updates
/// its critic there: critics are updated once per iteration, only actors recurse).
template <class L>
concept HasEndUpdate = requires(L& l) {
  l.end_update();
};

namespace detail {
/// What `update_at_level(l, p, level)` returns: the learner's level-aware `update(p, level)`'s
/// result, else `update(p)`'s. Spelled out (not `decltype(auto)`) so that naming the type never
/// instantiates the function body (a learner may only declare its members, as concept tests do).
template <class L>
struct LevelUpdateResultOf {
  using type = decltype(std::declval<L&>().update(std::declval<const typename L::Policies&>()));
};
template <class L>
  requires HasLevelUpdate<L>
struct LevelUpdateResultOf<L> {
  using type = decltype(std::declval<L&>().update(std::declval<const typename L::Policies&>(), 1));
};
}  // namespace detail

/// Runs level `level` of `l`'s update against `p`: `update(p, level)` when the learner is
/// level-aware, else `update(p)`. Returns what the learner returns.
template <class L>
  requires HasUpdate<L>
typename detail::LevelUpdateResultOf<L>::type update_at_level(L& l, const typename L::Policies& p, int level) {
  if constexpr (HasLevelUpdate<L>) {
    return l.update(p, level);
  } else {
    return l.update(p);
  }
}

/// Customisation point 1 for the level step size: a member `distance(a, b)` returning
/// `||a - b||` (as a double) between two `Policies` values.
template <class L>
concept HasMemberDistance = HasPolicies<L> && requires(const L& cl, const typename L::Policies& a) {
  { cl.distance(a, a) } -> std::convertible_to<double>;
};

/// Customisation point 2: a free function `policy_distance(a, b)` found by argument-dependent
/// lookup (declare it in the namespace of your Policies type).
template <class L>
concept HasAdlDistance = HasPolicies<L> && requires(const typename L::Policies& a) {
  { policy_distance(a, a) } -> std::convertible_to<double>;
};

namespace detail {
template <class T>
inline constexpr bool kIsEigenDense = std::is_base_of_v<Eigen::DenseBase<T>, T>;
}  // namespace detail

/// Default: an Eigen dense `Policies` (vector or matrix) uses the 2-norm of the difference,
/// accumulated in double; a plain arithmetic `Policies` uses the absolute difference.
template <class L>
concept HasDefaultDistance = HasPolicies<L> &&
    (detail::kIsEigenDense<typename L::Policies> || std::is_arithmetic_v<typename L::Policies>);

/// Recursion can measure `||theta^(k) - theta^(k-1)||` for this learner's policies.
template <class L>
concept HasPolicyDistance = HasMemberDistance<L> || HasAdlDistance<L> || HasDefaultDistance<L>;

/// `||a - b||` between two policies of learner `l`, in double. Order of preference: the
/// member `l.distance(a, b)`, then ADL `policy_distance(a, b)`, then the Eigen / arithmetic
/// default. A Policies type with none of these is rejected by a static_assert with a sentence.
template <class L>
[[nodiscard]] double policy_distance_of(const L& l, const typename L::Policies& a,
                                        const typename L::Policies& b) {
  using P = typename L::Policies;
  if constexpr (HasMemberDistance<L>) {
    return static_cast<double>(l.distance(a, b));
  } else if constexpr (HasAdlDistance<L>) {
    return static_cast<double>(policy_distance(a, b));
  } else if constexpr (detail::kIsEigenDense<P>) {
    // Differences taken in double so float parameters lose nothing.
    if constexpr (std::is_base_of_v<Eigen::PlainObjectBase<P>, P>) {
      if (a.size() == b.size()) return std::sqrt(squared_distance(a.data(), b.data(), a.size()));
    }
    return std::sqrt((a.template cast<double>() - b.template cast<double>()).squaredNorm());
  } else if constexpr (std::is_arithmetic_v<P>) {
    return std::abs(static_cast<double>(a) - static_cast<double>(b));
  } else {
    static_assert(HasPolicyDistance<L>,
                  "remarl::Recursion: cannot measure the level step ||theta^(k) - theta^(k-1)|| "
                  "for Learner::Policies. Make Policies an Eigen vector, or give the learner a "
                  "member `double distance(const Policies& a, const Policies& b) const`, or "
                  "declare `double policy_distance(const Policies&, const Policies&)` in the "
                  "namespace of Policies (found by ADL). See docs/recursion.md#distance.");
    return 0.0;
  }
}

}  // namespace remarl

#endif  // REMARL_CONCEPTS_LEARNER_HPP
