// remarl/objectives/ppo_loss.hpp — PPO's clipped surrogate, MAPPO's clipped value loss, advantage normalisation.
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_PPO_LOSS_HPP
#define REMARL_OBJECTIVES_PPO_LOSS_HPP

#include <algorithm>
#include <cmath>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// One sample's term of the clipped surrogate and its derivative.
template <class T>
struct SurrogateTerm {
  T loss;          ///< −min(r·A, clip(r, 1−ε, 1+ε)·A) (a loss: minimised)
  T dloss_dlogp;   ///< ∂loss/∂log π'(a|o): −r·A where the unclipped branch is selected, else 0
  bool clipped;    ///< true where the clipped branch was selected (no gradient)
};

/// PPO's clipped surrogate for one sample, as a loss (paper eq. 5 for MAPPO, eq. 8 for ReMAPPO,
/// where `ratio` is the joint ratio r'_i of ImportanceRatio). The ratio depends on the policy
/// through `ratio = exp(log π' − log π + const)`, so ∂ratio/∂log π' = ratio, and
/// ∂loss/∂log π' = −A·ratio on the branch the min selects when it is the unclipped one.
/// The unclipped branch is selected iff `A ≥ 0 ? ratio ≤ 1+ε : ratio ≥ 1−ε`.
template <class T>
[[nodiscard]] inline SurrogateTerm<T> clipped_surrogate(T ratio, T advantage, T clip_eps) noexcept {
  const T clipped_ratio = std::clamp(ratio, T(1) - clip_eps, T(1) + clip_eps);
  const T unclipped = ratio * advantage, clipped = clipped_ratio * advantage;
  const bool take_unclipped = unclipped <= clipped;
  return {-(take_unclipped ? unclipped : clipped), take_unclipped ? -unclipped : T(0),
          !take_unclipped};
}

/// Our variant of ReMAPPO's surrogate (not the paper's; docs/algorithms/remappo.md#self-clip):
/// the PPO clip acts on the self ratio ρ_i = π'_i/π_i alone, and the non-self factor
/// w_i = Π_{j≠i} π^(k−1)_j/π_j multiplies the clipped surrogate as a constant weight, truncated to
/// [1 − δ, 1 + δ]:
///
///   loss = −clip(w_i, 1−δ, 1+δ) · min(ρ_i·A, clip(ρ_i, 1−ε, 1+ε)·A).
///
/// `log_factor` is log w_i (clamped to ±ImportanceRatio::kMaxLogRatio before the exp); at level 1
/// it is exactly 0, the weight exactly 1 and the term eq. 5's, bit for bit. δ = 0 is MAPPO at
/// every level; δ → ∞ is the untruncated importance weight. `clipped` refers to the self clip.
template <class T>
[[nodiscard]] inline SurrogateTerm<T> self_clipped_weighted_surrogate(T self_ratio, T log_factor, T advantage,
                                                                      T clip_eps, T factor_clip) noexcept {
  SurrogateTerm<T> term = clipped_surrogate(self_ratio, advantage, clip_eps);
  if (log_factor == T(0)) return term;  // level 1 (or others unchanged): weight exactly 1
  const T lf = std::clamp<T>(log_factor, T(-30), T(30));
  const T weight = std::clamp<T>(std::exp(lf), std::max<T>(T(0), T(1) - factor_clip), T(1) + factor_clip);
  term.loss *= weight;
  term.dloss_dlogp *= weight;
  return term;
}

/// One sample's value-loss term and its derivative.
template <class T>
struct ValueTerm {
  T loss;      ///< 0.5·max((V − R)², (V_clip − R)²), or 0.5·(V − R)² without clipping
  T dloss_dv;  ///< ∂loss/∂V
};

/// MAPPO's clipped value loss (Yu et al. 2022): V_clip = V_old + clip(V − V_old, −ε, ε),
/// loss = 0.5·max((V − R)², (V_clip − R)²). `clip_eps <= 0` gives the plain 0.5·(V − R)².
/// @param value current prediction V; @param value_old prediction at collection; @param target R
template <class T>
[[nodiscard]] inline ValueTerm<T> clipped_value_loss(T value, T value_old, T target, T clip_eps) noexcept {
  const T err = value - target;
  if (clip_eps <= T(0)) return {T(0.5) * err * err, err};
  const T delta = value - value_old;
  const T delta_clipped = std::clamp(delta, -clip_eps, clip_eps);
  const T err_clipped = value_old + delta_clipped - target;
  if (err * err >= err_clipped * err_clipped) return {T(0.5) * err * err, err};
  // The clipped branch is larger: its gradient flows only while the clip is inactive.
  return {T(0.5) * err_clipped * err_clipped, delta_clipped == delta ? err_clipped : T(0)};
}

/// Mean and standard deviation used by `normalize_advantages`.
struct AdvantageMoments {
  double mean = 0.0;
  double std = 0.0;
  Index count = 0;
};

/// Per-minibatch advantage normalisation: A ← (A − mean) / (std + 1e-8) over the entries with
/// `active` set (nullptr: all), population std, accumulated in double. Inactive entries are left
/// unchanged (they carry no loss). Returns the moments used.
inline AdvantageMoments normalize_advantages(Eigen::Ref<Vector> advantages, const Flags* active = nullptr) {
  if (active != nullptr)
    check_shape(*active, advantages.size(), 1, "remarl::normalize_advantages", "active",
                "one flag per advantage");
  AdvantageMoments m;
  double sum = 0.0;
  for (Index c = 0; c < advantages.size(); ++c)
    if (active == nullptr || (*active)(c)) {
      sum += advantages(c);
      ++m.count;
    }
  if (m.count == 0) return m;
  m.mean = sum / static_cast<double>(m.count);
  double sq = 0.0;
  for (Index c = 0; c < advantages.size(); ++c)
    if (active == nullptr || (*active)(c)) {
      const double d = advantages(c) - m.mean;
      sq += d * d;
    }
  m.std = std::sqrt(sq / static_cast<double>(m.count));
  const double inv = 1.0 / (m.std + 1e-8);
  for (Index c = 0; c < advantages.size(); ++c)
    if (active == nullptr || (*active)(c))
      advantages(c) = static_cast<Scalar>((advantages(c) - m.mean) * inv);
  return m;
}

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_PPO_LOSS_HPP
