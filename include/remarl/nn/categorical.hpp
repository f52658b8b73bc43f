// remarl/nn/categorical.hpp — masked categorical distribution over a batch of logit columns.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_CATEGORICAL_HPP
#define REMARL_NN_CATEGORICAL_HPP

#include <Eigen/Core>
#include <limits>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/softmax.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// Categorical distributions π(·|o_b) = softmax(logits(:, b)) over the available actions, one
/// column per sample (the discrete policy head of MAPPO; the mask is SMAX's avail_actions).
///
/// `compute(logits[, mask])` evaluates the log-softmax once into reusable buffers; the other
/// members read them. Masked-out actions (mask = 0) have probability exactly 0 and
/// log-probability −inf, are never sampled nor chosen by `greedy`, and get zero gradient.
/// Errors (remarl::Error, one vectorised check per call): a non-finite logit, a mask of another
/// shape, an all-zero mask column (naming the column and both shapes), out-of-range actions.
/// No allocation once the batch shape is fixed.
/// @code
/// nn::Categorical pi;
/// pi.compute(logits, env.action_masks());   // n_actions × batch
/// pi.sample(rng, actions);                  // VectorI of batch entries
/// pi.log_prob(actions, logp);               // Vector of batch entries
/// @endcode
/// @tparam T scalar: float for training, double for gradient checks.
template <class T>
class BasicCategorical {
 public:
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  /// Evaluates the distributions of `logits` (n_actions × batch), every action available.
  void compute(const Eigen::Ref<const Matrix>& logits) {
    detail::masked_log_softmax<T>(logits, nullptr, ws_, "remarl::Categorical");
    finish();
  }
  /// Same with `mask` (n_actions × batch, 1 = available, 0 = masked out).
  void compute(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const FlagMatrix>& mask) {
    detail::masked_log_softmax<T>(logits, &mask, ws_, "remarl::Categorical");
    finish();
  }

  [[nodiscard]] Index num_actions() const noexcept { return ws_.log_probs.rows(); }
  [[nodiscard]] Index batch() const noexcept { return ws_.log_probs.cols(); }
  /// log π(j | b), n_actions × batch; −inf where masked.
  [[nodiscard]] const Matrix& log_probs() const noexcept { return ws_.log_probs; }
  /// π(j | b), n_actions × batch; exactly 0 where masked; columns sum to 1.
  [[nodiscard]] const Matrix& probs() const noexcept { return ws_.probs; }

  /// out(b) = log π(actions(b) | b); −inf for a masked action.
  void log_prob(const Eigen::Ref<const VectorI>& actions, Eigen::Ref<Vector> out) const {
    check_actions(actions, "log_prob");
    check_shape(out, batch(), 1, "remarl::Categorical::log_prob", "out", "batch x 1");
    for (Index b = 0; b < batch(); ++b) out(b) = ws_.log_probs(actions(b), b);
  }

  /// out(b) = H(π(·|b)) = −Σ_j π_j log π_j over the available actions.
  void entropy(Eigen::Ref<Vector> out) const {
    check_computed("entropy");
    check_shape(out, batch(), 1, "remarl::Categorical::entropy", "out", "batch x 1");
    out = entropy_.transpose();
  }

  /// actions(b) ~ π(·|b) by inverting the CDF with one uniform draw per column (in double).
  void sample(Rng& rng, Eigen::Ref<VectorI> actions) const {
    check_computed("sample");
    check_shape(actions, batch(), 1, "remarl::Categorical::sample", "actions", "batch x 1");
    const Index n = num_actions();
    for (Index b = 0; b < batch(); ++b) {
      const T* p = ws_.probs.col(b).data();
      double total = 0.0;
      for (Index j = 0; j < n; ++j) total += static_cast<double>(p[j]);
      const double target = rng.uniform() * total;
      double cum = 0.0;
      Index pick = -1, last_available = 0;
      for (Index j = 0; j < n; ++j) {
        if (p[j] <= T(0)) continue;  // masked (exactly 0): never picked
        last_available = j;
        cum += static_cast<double>(p[j]);
        if (cum > target) {
          pick = j;
          break;
        }
      }
      // Rounding can leave target >= cum at the end: take the last available action.
      actions(b) = static_cast<int>(pick >= 0 ? pick : last_available);
    }
  }

  /// actions(b) = argmax_j π(j|b) over the available actions (lowest index on ties).
  void greedy(Eigen::Ref<VectorI> actions) const {
    check_computed("greedy");
    check_shape(actions, batch(), 1, "remarl::Categorical::greedy", "actions", "batch x 1");
    for (Index b = 0; b < batch(); ++b) {
      Index j = 0;
      ws_.log_probs.col(b).maxCoeff(&j);
      actions(b) = static_cast<int>(j);
    }
  }

  /// dlogits(:, b) += weights(b) · ∂ log π(actions(b)|b) / ∂logits(:, b)
  ///               = weights(b) · (onehot(actions(b)) − π(·|b)); zero on masked entries.
  /// `weights` is ∂L/∂log π per sample (e.g. the PPO surrogate's chain-rule factor).
  void log_prob_grad(const Eigen::Ref<const VectorI>& actions, const Eigen::Ref<const Vector>& weights,
                     Eigen::Ref<Matrix> dlogits) const {
    check_actions(actions, "log_prob_grad");
    check_grad_args(weights, dlogits, "log_prob_grad");
    dlogits.noalias() -= ws_.probs * weights.asDiagonal();
    for (Index b = 0; b < batch(); ++b) dlogits(actions(b), b) += weights(b);
  }

  /// dlogits(:, b) += weights(b) · ∂H_b/∂logits(:, b) = −weights(b) · π_j (log π_j + H_b);
  /// zero on masked entries.
  void entropy_grad(const Eigen::Ref<const Vector>& weights, Eigen::Ref<Matrix> dlogits) const {
    check_grad_args(weights, dlogits, "entropy_grad");
    for (Index b = 0; b < batch(); ++b) {
      const auto p = ws_.probs.col(b).array();
      const auto safe_logp = (p > T(0)).select(ws_.log_probs.col(b).array(), T(0));
      dlogits.col(b).array() -= weights(b) * p * (safe_logp + entropy_(b));
    }
  }

 private:
  using RowVector = Eigen::Matrix<T, 1, Eigen::Dynamic>;

  void finish() {
    if (entropy_.size() != batch()) entropy_.resize(batch());
    const auto p = ws_.probs.array();
    entropy_ = -(p * (p > T(0)).select(ws_.log_probs.array(), T(0))).colwise().sum().matrix();
    computed_ = true;
  }
  void check_computed(const char* where) const {
    REMARL_CHECK(computed_, "remarl::Categorical::", where, ": no distribution yet. Call compute(logits[, mask]) first");
  }
  void check_actions(const Eigen::Ref<const VectorI>& actions, const char* where) const {
    check_computed(where);
    REMARL_CHECK(actions.size() == batch(), "remarl::Categorical::", where, ": actions has shape ",
                 actions.size(), " x 1, expected ", batch(), " x 1 (one action per logits column)");
    if (batch() == 0) return;
    const int lo = actions.minCoeff(), hi = actions.maxCoeff();
    REMARL_CHECK(lo >= 0 && hi < num_actions(), "remarl::Categorical::", where, ": actions range over [",
                 lo, ", ", hi, "], expected [0, ", num_actions() - 1, "] (n_actions = ", num_actions(), ")");
  }
  void check_grad_args(const Eigen::Ref<const Vector>& weights, const Eigen::Ref<Matrix>& dlogits,
                       const char* where) const {
    check_computed(where);
    REMARL_CHECK(weights.size() == batch(), "remarl::Categorical::", where, ": weights has shape ",
                 weights.size(), " x 1, expected ", batch(), " x 1");
    REMARL_CHECK(dlogits.rows() == num_actions() && dlogits.cols() == batch(), "remarl::Categorical::", where,
                 ": dlogits has shape ", dlogits.rows(), " x ", dlogits.cols(), ", expected ", num_actions(),
                 " x ", batch(), " (the logits' shape)");
  }

  detail::SoftmaxWorkspace<T> ws_;
  RowVector entropy_;
  bool computed_ = false;
};

/// Float categorical used by policies.
using Categorical = BasicCategorical<Scalar>;

}  // namespace remarl::nn

#endif  // REMARL_NN_CATEGORICAL_HPP
