// remarl/algorithms/ppo_surrogate.hpp — the PPO family's surrogate terms as parts, and their statistics.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_SURROGATE_HPP
#define REMARL_ALGORITHMS_PPO_SURROGATE_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "remarl/algorithms/ppo_config.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"
#include "remarl/objectives/importance_ratio.hpp"
#include "remarl/objectives/ppo_loss.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {
/// (r − 1) − log r for r = e^x, i.e. expm1(x) − x: the per-sample term of approx_kl. For
/// |x| <= 1/4 (nearly every sample) its Taylor series to x^9, whose remainder is below
/// |x|^10 / 10! <= 3e-13 (a relative 1e-11 of the result), in a few FMAs; std::expm1 beyond.
/// The libm call per sample was 1 % of a PPO update.
[[nodiscard]] inline double expm1_minus_x(double x) noexcept {
  if (!(std::abs(x) <= 0.25)) return std::expm1(x) - x;  // also NaN
  double p = 1.0 / 362880.0;
  p = p * x + 1.0 / 40320.0;
  p = p * x + 1.0 / 5040.0;
  p = p * x + 1.0 / 720.0;
  p = p * x + 1.0 / 120.0;
  p = p * x + 1.0 / 24.0;
  p = p * x + 1.0 / 6.0;
  p = p * x + 0.5;
  return x * x * p;
}
}  // namespace detail

/// A *surrogate* is the per-column term of a PPO-family actor loss, a template parameter of
/// PpoPipeline::actor_chunk (the update rules choose it). Each has `ratio(logp, logp_old,
/// log_factor)`, the ratio its clip acts on, and `term(ratio, log_factor, advantage)`, the loss
/// and ∂L/∂log π' (objectives/ppo_loss.hpp); `eps` is the clip ε (also the clip_fraction threshold).

/// Eq. 8 (eq. 5 at level 1, where the log factor is 0): the clip acts on the joint ratio
/// r'_i = π'_i/π_i · Π_{j≠i} π^(k−1)_j/π_j (RatioClip::kJoint).
struct JointRatioSurrogate {
  float eps;
  [[nodiscard]] static float ratio(float logp, float logp_old, float log_factor) noexcept {
    return ImportanceRatio::ratio(logp, logp_old, log_factor);
  }
  [[nodiscard]] SurrogateTerm<float> term(float r, float /*log_factor*/, float advantage) const noexcept {
    return clipped_surrogate(r, advantage, eps);
  }
};

/// The self-clip variant (RatioClip::kSelfWeighted): the clip acts on the self ratio π'_i/π_i
/// and the non-self factor, truncated to [1 − factor_clip, 1 + factor_clip], weighs the term.
/// With factor_clip = ∞ it is HAPPO's sequential weight M (`sequential_weight_surrogate`).
struct SelfClipSurrogate {
  float eps;
  float factor_clip;
  [[nodiscard]] static float ratio(float logp, float logp_old, float /*log_factor*/) noexcept {
    return ImportanceRatio::ratio(logp, logp_old, 0.0f);
  }
  [[nodiscard]] SurrogateTerm<float> term(float r, float log_factor, float advantage) const noexcept {
    return self_clipped_weighted_surrogate(r, log_factor, advantage, eps, factor_clip);
  }
};

/// HAPPO's surrogate (Kuba et al.'s M): the clip on the self ratio, the predecessors' ratio
/// product exp(log factor) as an untruncated weight.
[[nodiscard]] inline SelfClipSurrogate sequential_weight_surrogate(double clip_eps) noexcept {
  return {.eps = static_cast<float>(clip_eps), .factor_clip = std::numeric_limits<float>::infinity()};
}

/// Calls `fn` with the surrogate PpoConfig::ratio_clip names (a compile-time type per choice).
template <class Fn>
decltype(auto) with_configured_surrogate(const PpoConfig& cfg, Fn&& fn) {
  const auto eps = static_cast<float>(cfg.clip_eps);
  if (cfg.ratio_clip == RatioClip::kSelfWeighted)
    return fn(SelfClipSurrogate{.eps = eps, .factor_clip = static_cast<float>(cfg.factor_clip)});
  return fn(JointRatioSurrogate{.eps = eps});
}

/// One gradient chunk's sums of the surrogate's statistics (chunks run in parallel, each its own).
struct PpoChunkStats {
  double loss = 0, entropy = 0, kl = 0, clipped = 0, no_grad = 0;
  std::int64_t nonfinite = 0, clamped = 0;

  /// Adds one live column: its term, the ratio r the clip acted on, log π', log π, the log
  /// factor and the entropy.
  void add(const SurrogateTerm<float>& term, float r, float logp, float lo, float lf, float h, float eps) {
    loss += term.loss;
    entropy += h;
    const double log_self = static_cast<double>(logp) - lo;
    kl += detail::expm1_minus_x(log_self);
    clipped += std::abs(r - 1.0f) > eps ? 1.0 : 0.0;
    // The joint ratio's health (remarl-train's clip_frac_k / no_grad_frac_k / nonfinite columns).
    no_grad += term.clipped ? 1.0 : 0.0;
    const float log_r = logp - lo + lf;  // what ImportanceRatio::ratio clamps before its exp
    if (!std::isfinite(log_r)) {
      ++nonfinite;
    } else if (std::abs(log_r) > static_cast<float>(ImportanceRatio::kMaxLogRatio)) {
      ++clamped;
    }
  }
};

/// PpoStats summed over optimiser steps, then averaged (`finish`).
struct PpoStatsSum {
  double grad_norm_sum = 0.0;

  /// One step: its pre-clip gradient norm and every chunk's sums.
  void add_step(PpoStats& stats, double norm, const std::vector<PpoChunkStats>& chunks) {
    stats.finite &= std::isfinite(norm);
    grad_norm_sum += norm;
    for (const PpoChunkStats& cs : chunks) {
      stats.policy_loss += cs.loss;
      stats.entropy += cs.entropy;
      stats.approx_kl += cs.kl;
      stats.clip_fraction += cs.clipped;
      stats.no_grad_fraction += cs.no_grad;
      stats.nonfinite += cs.nonfinite;
      stats.clamped_log_ratios += cs.clamped;
    }
  }
  /// Means over `live` columns per epoch and over the steps.
  void finish(PpoStats& stats, Index live, int num_epochs, int num_minibatches) const {
    const double steps = static_cast<double>(num_epochs) * num_minibatches;
    const double total = std::max<double>(1.0, static_cast<double>(live) * num_epochs);
    stats.policy_loss /= total;
    stats.entropy /= total;
    stats.approx_kl /= total;
    stats.clip_fraction /= total;
    stats.no_grad_fraction /= total;
    stats.grad_norm = grad_norm_sum / steps;
    stats.finite &= std::isfinite(stats.policy_loss);
  }
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_SURROGATE_HPP
