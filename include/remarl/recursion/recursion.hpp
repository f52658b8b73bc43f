// remarl/recursion/recursion.hpp — Recursion<K, Learner>: k levels of recursive reasoning (paper §4, §6).
// SPDX-License-Identifier: MIT
#ifndef REMARL_RECURSION_RECURSION_HPP
#define REMARL_RECURSION_RECURSION_HPP

#include <concepts>
#include <optional>
#include <type_traits>
#include <utility>
#include <variant>
#include <vector>

#include "remarl/concepts/learner.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {

/// `T`, or `std::monostate` where `T` is void (a learner whose update returns nothing).
template <class T>
using StatsSlot = std::conditional_t<std::is_void_v<T>, std::monostate, std::decay_t<T>>;

/// Assigns into an optional, reusing the stored object's memory when it is copy-assignable.
template <class T, class U>
void assign_into(std::optional<T>& slot, const U& value) {
  if constexpr (std::is_copy_assignable_v<T>) {
    if (slot) {
      *slot = value;
      return;
    }
  }
  slot.emplace(value);
}

/// The return type of the optional hook `begin_update()` (`end_update()` when `End`); void when
/// it returns nothing or is absent. A trait, so naming it instantiates no function body.
template <bool End, class L>
struct HookResultOf {
  using type = void;
};
template <class L>
  requires HasEndUpdate<L>
struct HookResultOf<true, L> {
  using type = decltype(std::declval<L&>().end_update());
};
template <class L>
  requires HasBeginUpdate<L>
struct HookResultOf<false, L> {
  using type = decltype(std::declval<L&>().begin_update());
};
template <bool End, class L>
using HookResult = typename HookResultOf<End, L>::type;

/// Calls the optional hook `begin_update()` (`end_update()` when `End`) and returns its result;
/// void when the learner has no such hook.
template <bool End, class L>
HookResult<End, L> invoke_hook(L& learner) {
  if constexpr (End) {
    if constexpr (HasEndUpdate<L>) return learner.end_update();
  } else {
    if constexpr (HasBeginUpdate<L>) return learner.begin_update();
  }
}

/// What a level's update returns (void allowed).
template <class L>
using LevelUpdateResult = typename LevelUpdateResultOf<L>::type;

/// Calls the optional hook `begin_update()` (`end_update()` when `End`), storing its result in
/// `out` when it returns one that `out` can hold.
template <bool End, class L, class Out>
void call_hook(L& learner, Out& out) {
  using R = HookResult<End, L>;
  if constexpr (std::is_void_v<R> || !std::is_assignable_v<Out&, R>) {
    invoke_hook<End>(learner);  // no result, or the caller does not keep it (gsppm)
  } else {
    out = invoke_hook<End>(learner);
  }
}

/// The level loop of Recursion::update and gsppm (docs/recursion.md): for k = first_level, first_level+1,
/// ...: restore `*s0` (except before the first level run), `stats = update(prev, k)`,
/// `step = ||policies() - prev||`, `stop = on_level(k, stats, step)` (stats is a
/// `std::monostate` for a void update); then, unless stopping or at the last of `num_levels`
/// levels, `prev = policies()`. If a level throws, the learner is restored to `*s0` (when
/// given) and the exception propagates. Returns the number of levels run.
template <class L, class OnLevel>
int run_levels(L& learner, const typename L::State* s0, std::optional<typename L::Policies>& prev, int first_level,
               int num_levels, OnLevel&& on_level) {
  int run = 0;
  try {
    for (int n = 0; n < num_levels; ++n) {
      const int k = first_level + n;
      // Level k is one step from theta: same parameters and optimiser moments as the first level.
      if (n > 0) learner.restore(*s0);
      // theta_i^(k) = theta_i + eta * grad_i J_i(theta_i, theta_-i^(k-1))
      bool stop = false;
      if constexpr (std::is_void_v<LevelUpdateResult<L>>) {
        update_at_level(learner, *prev, k);
        stop = on_level(k, std::monostate{}, policy_distance_of(learner, learner.policies(), *prev));
      } else {
        auto stats = update_at_level(learner, *prev, k);
        stop = on_level(k, std::move(stats), policy_distance_of(learner, learner.policies(), *prev));
      }
      run = n + 1;
      if (stop) break;
      if (n + 1 < num_levels) assign_into(prev, learner.policies());
    }
  } catch (...) {
    if (s0 != nullptr) learner.restore(*s0);
    throw;
  }
  return run;
}

}  // namespace detail

/// What one `Recursion::update()` did, level by level.
/// @tparam Stats       what the learner's `update` returns per level (`std::monostate` if void)
/// @tparam EndStats    what the optional `end_update()` hook returns (`std::monostate` if void / absent)
/// @tparam BeginStats  what the optional `begin_update()` hook returns (`std::monostate` if void / absent)
template <class Stats, class EndStats, class BeginStats = std::monostate>
struct RecursionReport {
  /// Number of levels run (K).
  int levels = 0;
  /// `step_sizes[k-1] = ||theta^(k) - theta^(k-1)||` in double (Theorem 6.2 bounds these);
  /// level 0 is the policies the update responded to first (the pre-update policies).
  std::vector<double> step_sizes;
  /// `stats[k-1]` is level k's return value; empty when the learner's update returns void.
  std::vector<Stats> stats;
  /// The value returned by `begin_update()`, when that hook exists and returns one.
  BeginStats begin_stats{};
  /// The value returned by `end_update()`, when that hook exists and returns one.
  EndStats end_stats{};
};

/// K levels of recursive reasoning around any Learner (paper eq. 1-2 and §6; docs/recursion.md).
///
/// Level 1 is the plain algorithm: every agent steps against the others' pre-update policies.
/// Level k restarts from the SAME parameters and optimiser state as level 1 (one `State`
/// snapshot, restored before each level) and responds to the level-(k-1) policies:
/// `theta_i^(k) = theta_i + eta * grad_i J_i(theta_i, theta_-i^(k-1))`. No new data is
/// collected between levels. `update()` runs
/// @code
/// begin_update();                       // optional hook (result: report.begin_stats)
/// s0 = state(); prev = policies();      // level 0
/// for k in 1..K: restore(s0); stats_k = update(prev, k);    // or update(prev), level-unaware
///                step_k = ||policies() - prev||; prev = policies();
/// end_update();                         // optional hook (result: report.end_stats)
/// @endcode
/// (level 1 skips its restore, which is a no-op, and K == 1 takes no snapshot at all, so
/// `Recursion<1, L>` is `L`'s own update, bit for bit). A Recursion is itself a Learner
/// (same State and Policies), so the paper's names read as aliases:
/// `class Mappo : public Recursion<1, PpoLearner>`, `ReMappo<K> : Recursion<K, PpoLearner>` (re.hpp).
///
/// @tparam K        levels at compile time (>= 1), or `remarl::Dynamic` for a run-time count
///                  given first to the constructor
/// @tparam L        the learner: any type modelling remarl::Learner (concepts/learner.hpp)
template <int K, class L>
  requires(check_learner<L>())  // Learner<L>, with one static_assert naming what is missing
class Recursion {
  static_assert(K >= 1 || K == Dynamic,
                "remarl::Recursion<K, Learner>: K counts reasoning levels and must be >= 1; K == 1 "
                "is the plain (non-recursive) update of Learner, K == 2 the paper's Re- variant. "
                "Use remarl::Dynamic to choose the level count at run time.");
  static_assert(HasPolicyDistance<L>,
                "remarl::Recursion<K, Learner>: cannot measure ||theta^(k) - theta^(k-1)|| for "
                "Learner::Policies. Make Policies an Eigen vector, or give the learner a member "
                "`double distance(const Policies&, const Policies&) const`, or declare a free "
                "`double policy_distance(const Policies&, const Policies&)` found by ADL.");

 public:
  /// The wrapped learner type.
  using Inner = L;
  /// Same snapshot and policy types as the wrapped learner, so a Recursion is a Learner too.
  using State = typename L::State;
  using Policies = typename L::Policies;
  /// What the learner's update returns per level (`std::monostate` when it returns void).
  using LevelStats = detail::StatsSlot<detail::LevelUpdateResult<L>>;
  /// What the optional `end_update()` hook returns (`std::monostate` when void or absent).
  using EndStats = detail::StatsSlot<detail::HookResult<true, L>>;
  /// What the optional `begin_update()` hook returns (`std::monostate` when void or absent).
  using BeginStats = detail::StatsSlot<detail::HookResult<false, L>>;
  using Report = RecursionReport<LevelStats, EndStats, BeginStats>;

  /// True for `Recursion<remarl::Dynamic, Learner>`.
  static constexpr bool kDynamic = (K == Dynamic);
  /// True when the learner's update returns a value (collected in `Report::stats`).
  static constexpr bool kHasLevelStats = !std::is_void_v<detail::LevelUpdateResult<L>>;

  /// Builds the owned learner from `args` (compile-time K).
  // clang-format off
  template <class... Args>
    requires(!kDynamic && std::constructible_from<L, Args...>)
  explicit Recursion(Args&&... args) : learner_(std::forward<Args>(args)...) {
    reserve(K);
  }

  /// Builds the owned learner from `args`; `levels` (>= 1) is the run-time level count.
  /// @throws remarl::Error when `levels < 1`.
  template <class... Args>
    requires(kDynamic && std::constructible_from<L, Args...>)
  explicit Recursion(int levels, Args&&... args) : learner_(std::forward<Args>(args)...) {
    set_levels(levels);
  }
  // clang-format on

  /// The owned learner (to collect data into it, read its parameters, checkpoint it).
  [[nodiscard]] L& learner() noexcept { return learner_; }
  [[nodiscard]] const L& learner() const noexcept { return learner_; }

  /// Levels per update: K, or the run-time count.
  [[nodiscard]] int levels() const noexcept {
    if constexpr (kDynamic) {
      return levels_;
    } else {
      return K;
    }
  }

  /// Changes the run-time level count (Dynamic only). @throws remarl::Error when `k < 1`.
  void set_levels(int k) requires kDynamic {
    REMARL_CHECK(k >= 1, "remarl::Recursion<Dynamic, Learner>: the level count must be >= 1 (", k,
                 " vs >= 1). Level 1 is the plain update; pass 2 for one level of recursive "
                 "reasoning. See docs/recursion.md.");
    levels_ = k;
    reserve(k);
  }

  /// The learner's snapshot (Learner contract).
  [[nodiscard]] decltype(auto) state() const { return learner_.state(); }
  /// The learner's snapshot into `out`'s storage (when the learner has `save_state`).
  void save_state(State& out) const
    requires HasSaveState<L>
  {
    learner_.save_state(out);
  }
  /// Restores the learner's snapshot (Learner contract).
  void restore(const State& s) { learner_.restore(s); }
  /// The learner's current policies (Learner contract).
  [[nodiscard]] decltype(auto) policies() const { return learner_.policies(); }
  /// `||a - b||` as the learner measures it (member, ADL or Eigen default; concepts/learner.hpp).
  [[nodiscard]] double distance(const Policies& a, const Policies& b) const {
    return policy_distance_of(learner_, a, b);
  }

  /// One update with `levels()` levels, level 1 responding to the current policies.
  /// @return the report, owned by this object and valid until the next update.
  /// When K >= 2 and a level throws, the learner is restored to its pre-update snapshot.
  const Report& update() { return run(learner_.policies(), 1); }

  /// As update(), but the first level responds to `respond_to` instead of the current policies
  /// and runs as level `first_level` (>= 1; the levels run are first_level .. first_level + K - 1).
  /// This makes a Recursion a (level-aware) Learner. A level-aware learner's level 1 takes the
  /// others' policies from its data (PPO's factor is 1, off-policy learners use the buffer's
  /// actions), so to make the first level respond to other policies, pass first_level >= 2.
  /// @throws remarl::Error when `first_level < 1`.
  const Report& update(const Policies& respond_to, int first_level = 1) {
    REMARL_CHECK(first_level >= 1, "remarl::Recursion::update: first_level is ", first_level,
                 ", expected >= 1 (level 1 is the plain update)");
    return run(respond_to, first_level);
  }

  /// The report of the last update (empty before the first).
  [[nodiscard]] const Report& last_report() const noexcept { return report_; }

 private:
  void reserve(int k) {
    report_.step_sizes.reserve(static_cast<std::size_t>(k));
    if constexpr (kHasLevelStats) report_.stats.reserve(static_cast<std::size_t>(k));
  }

  const Report& run(const Policies& respond_to, int first_level) {
    const int k_max = levels();
    // Optional: tell the learner which level is this update's last (a learner whose levels
    // below the last differ from it, OffPolicyLearner's `level_step = kGradient`).
    if constexpr (requires { learner_.plan_levels(first_level + k_max - 1); })
      learner_.plan_levels(first_level + k_max - 1);
    detail::call_hook<false>(learner_, report_.begin_stats);
    const bool snapshot = k_max > 1;
    if (snapshot) {
      if constexpr (HasSaveState<L>) {
        if (s0_) {
          learner_.save_state(*s0_);  // one copy, into the storage of the last update's snapshot
        } else {
          s0_.emplace(learner_.state());
        }
      } else {
        detail::assign_into(s0_, learner_.state());
      }
    }
    detail::assign_into(prev_, respond_to);  // copied before any level changes the learner
    report_.levels = k_max;
    report_.step_sizes.clear();
    report_.stats.clear();
    detail::run_levels(learner_, snapshot ? &*s0_ : nullptr, prev_, first_level, k_max,
                       [&](int, auto&& stats, double step) {
                         if constexpr (kHasLevelStats) report_.stats.push_back(std::move(stats));
                         report_.step_sizes.push_back(step);
                         return false;
                       });
    detail::call_hook<true>(learner_, report_.end_stats);
    return report_;
  }

  L learner_;
  [[no_unique_address]] std::conditional_t<kDynamic, int, std::monostate> levels_{};
  std::optional<State> s0_;       // the level-0 snapshot, storage reused across updates
  std::optional<Policies> prev_;  // theta^(k-1), storage reused across levels and updates
  Report report_;
};

}  // namespace remarl

#endif  // REMARL_RECURSION_RECURSION_HPP
