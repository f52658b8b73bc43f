// remarl/algorithms/off_policy_levels.hpp — the level step rule and level diagnostics shared by the off-policy learners.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_OFF_POLICY_LEVELS_HPP
#define REMARL_ALGORITHMS_OFF_POLICY_LEVELS_HPP

#include <cmath>
#include <limits>
#include <type_traits>

#include "remarl/core/abi.hpp"
#include "remarl/core/norm.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/clip_grad_norm.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// How an off-policy level k below the last forms θ^(k), the actors the next level's others play
/// (docs/algorithms/refacmac.md#level-step).
enum class LevelStep {
  /// Every level takes the training optimiser's step (clipped Adam from the same θ and moments):
  /// today's rule, the default.
  kOptimizer,
  /// The paper's eq. 2: a level below the last is a plain gradient step θ^(k) = θ − η_look ∇L(θ;
  /// θ^(k−1)) (`level_inner_steps` of them, each at the new θ against the same others; no clip,
  /// no Adam); the last level takes the optimiser's step against the level-(K−1) actors.
  kGradient,
};

/// The level bookkeeping of an off-policy learner (OffPolicyLearner, RecurrentOffPolicyLearner):
/// which level of the coming update is the last (Recursion's `plan_levels` hook), whether a level
/// takes eq. 2's plain steps, and level 1's pre-clip gradient g_1, against which levels k >= 2
/// report ‖g_k − g_1‖ / ‖g_1‖ (summed in double) and, at a level that takes the optimiser's step,
/// its effect ‖θ^(k) − θ^plain‖ / ‖θ^plain − θ‖: θ^plain is the optimiser's step from the same θ
/// and moments with g_1 (clipped as the real step is), the step the plain learner takes on this
/// batch (docs/algorithms/refacmac.md#level-effect).
class OffPolicyLevels {
 public:
  /// `last`: the coming update's last level (0, the default: unknown, every level is the last).
  void plan(int last) noexcept { last_ = last; }
  /// Level `level` takes plain gradient steps: a level below the last under LevelStep::kGradient.
  [[nodiscard]] bool look(LevelStep rule, int level) const noexcept {
    return rule == LevelStep::kGradient && level < last_;
  }
  /// Level 1 of an update with more levels keeps its gradient (and the learner its others' actions).
  [[nodiscard]] bool keep(int level) const noexcept { return level == 1 && last_ != 1; }
  /// Call at the start of every level: level 1 invalidates the last iteration's records.
  void begin(int level) noexcept {
    if (level == 1) valid_ = false;
    effect_ = std::numeric_limits<double>::quiet_NaN();
  }
  /// Level 1's records are this iteration's (set by `end` of a kept level 1).
  [[nodiscard]] bool valid() const noexcept { return valid_; }
  /// Level 1 (`keep`): g_1 = g. Level k >= 2 after a kept level 1: the gradient change.
  void record(const Vector& g, int level, bool keep) {
    if (keep) {
      g1_ = g;
      return;
    }
    if (level < 2 || !valid_) return;
    double diff = 0.0, base = 0.0;
    for (Index j = 0; j < g.size(); ++j) {
      const double a = static_cast<double>(g(j)), b = static_cast<double>(g1_(j));
      diff += (a - b) * (a - b);
      base += b * b;
    }
    grad_change_ = base > 0.0 ? std::sqrt(diff / base) : std::numeric_limits<double>::quiet_NaN();
  }
  /// Call at the end of every level.
  void end(bool keep) noexcept {
    if (keep) valid_ = true;
  }
  /// Level `level`'s (grad_change, others_change) given the summed squared change of the others'
  /// actions over `entries` action entries; NaN for level 1 or without this iteration's level 1.
  template <class Stats>
  void report(Stats& s, int level, double others_sq, double entries) const {
    if (level < 2 || !valid_) return;
    s.grad_change = grad_change_;
    s.others_change = std::sqrt(others_sq / entries);
    if constexpr (requires { s.effect; }) s.effect = effect_;
  }

  /// The optimiser's level: ChunkedGradient::step's sum, global-norm clip and Adam step (the same
  /// operations, so bit-identical to it), with the pre-clip sum recorded first (`record`; the
  /// clip scales the gradient in place, and the diagnostics compare pre-clip gradients).
  /// @return the pre-clip gradient norm.
  template <class Step, class ChunkFn, class Optimizer>
  double optimizer_step(Step& step, ThreadPool* pool, ChunkFn&& fn, Vector& theta, Optimizer& optimizer, Scalar lr,
                        double max_grad_norm, int level, bool keep) {
    Vector& g = step.sum(pool, fn);
    record(g, level, keep);
    constexpr bool kAdam = std::is_same_v<Optimizer, nn::Adam>;
    const bool effect = kAdam && level >= 2 && valid_;
    double plain_sq = 0.0;  // ‖θ^plain − θ‖²
    if constexpr (kAdam) {
      if (effect) plain_sq = plain_step(theta, optimizer, lr, max_grad_norm);
    }
    double factor = 1.0;
    const double norm = nn::clip_grad_norm_factor({g}, max_grad_norm, factor);
    optimizer.step_scaled(theta, g, lr, static_cast<Scalar>(factor));
    if (effect) {
      const double gap_sq = squared_distance(theta.data(), plain_.data(), theta.size());
      effect_ = plain_sq > 0.0 ? std::sqrt(gap_sq / plain_sq) : std::numeric_limits<double>::quiet_NaN();
    }
    return norm;
  }

  /// Eq. 2's level: θ ← θ − η ∇L(θ), `inner` times, each gradient summed by `step.sum(pool, fn)`
  /// at the current θ (no clip, no optimiser). `first(g)` runs after the first sum (the
  /// statistics of the step at θ), `moved()` after every change of θ.
  /// @return the norm of the first gradient.
  template <class Step, class ChunkFn, class First, class Moved>
  static double plain_steps(Step& step, ThreadPool* pool, ChunkFn&& fn, Vector& theta, double eta, int inner,
                            First&& first, Moved&& moved) {
    double norm = 0.0;
    const auto rate = static_cast<Scalar>(eta);
    for (int k = 0; k < inner; ++k) {
      Vector& g = step.sum(pool, fn);
      if (k == 0) {
        norm = g.norm();
        first(g);
      }
      theta.noalias() -= rate * g;
      moved();
    }
    return norm;
  }

 private:
  /// θ^plain (into plain_): the optimiser's step from θ with g_1 (its own clip factor), taken on
  /// copies; the optimiser's state is put back bit for bit, so the real step that follows is
  /// unchanged. The workspaces keep their size across iterations (same-size assignments do not
  /// allocate). @return ‖θ^plain − θ‖² in double.
  double plain_step(const Vector& theta, nn::Adam& optimizer, Scalar lr, double max_grad_norm) {
    plain_ = theta;
    g1_scaled_ = g1_;
    snapshot_ = optimizer.state();
    double factor = 1.0;
    nn::clip_grad_norm_factor({g1_scaled_}, max_grad_norm, factor);
    optimizer.step_scaled(plain_, g1_scaled_, lr, static_cast<Scalar>(factor));
    optimizer.restore(snapshot_);
    return squared_distance(plain_.data(), theta.data(), theta.size());
  }

  int last_ = 0;
  Vector g1_, g1_scaled_, plain_;
  nn::Adam::State snapshot_;
  double effect_ = std::numeric_limits<double>::quiet_NaN();
  bool valid_ = false;
  double grad_change_ = std::numeric_limits<double>::quiet_NaN();
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_OFF_POLICY_LEVELS_HPP
