// remarl/nn/gaussian.hpp — diagonal Gaussian with a state-independent log-std vector.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_GAUSSIAN_HPP
#define REMARL_NN_GAUSSIAN_HPP

#include <Eigen/Core>
#include <cmath>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// N(μ_b, diag(σ²)) per sample b, with the mean μ (action_dim × batch, a network output) and one
/// log-std vector log σ (action_dim) shared by all samples, as in PPO/MAPPO for continuous control:
///   log π(a|b) = Σ_i −(a_i − μ_ib)² / (2σ_i²) − log σ_i − ½ log 2π,
///   H = Σ_i ½ + ½ log 2π + log σ_i  (the same for every sample).
/// Stateless: every member is static, writes into caller-owned outputs and allocates nothing.
/// Shapes are checked once per call (remarl::Error naming both shapes); log σ must be finite.
/// @tparam T scalar: float for training, double for gradient checks.
template <class T>
class BasicGaussian {
 public:
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  /// out(b) = log π(actions(:, b) | b).
  static void log_prob(const Eigen::Ref<const Matrix>& mean, const Eigen::Ref<const Vector>& log_std,
                       const Eigen::Ref<const Matrix>& actions, Eigen::Ref<Vector> out) {
    check(mean, log_std, "log_prob");
    check_shape(actions, mean.rows(), mean.cols(), "remarl::Gaussian::log_prob", "actions", "the mean's shape");
    check_shape(out, mean.cols(), 1, "remarl::Gaussian::log_prob", "out", "batch x 1");
    const T constant = -(log_std.sum() + T(0.5) * static_cast<T>(mean.rows()) * log_two_pi());
    // Σ_i ((a − μ) / σ)²  with 1/σ = exp(−log σ)
    out = (((actions - mean).array().colwise() * (-log_std.array()).exp()).square().colwise().sum() * T(-0.5))
              .transpose()
              .matrix();
    out.array() += constant;
  }

  /// Entropy of each sample's distribution (state-independent): Σ_i ½ + ½ log 2π + log σ_i.
  [[nodiscard]] static T entropy(const Eigen::Ref<const Vector>& log_std) {
    check_log_std(log_std, "entropy");
    return static_cast<T>(log_std.size()) * (T(0.5) + T(0.5) * log_two_pi()) + log_std.sum();
  }

  /// actions(:, b) = μ_b + σ ⊙ ε, ε ~ N(0, I) (drawn column by column, row by row).
  static void sample(const Eigen::Ref<const Matrix>& mean, const Eigen::Ref<const Vector>& log_std, Rng& rng,
                     Eigen::Ref<Matrix> actions) {
    check(mean, log_std, "sample");
    check_shape(actions, mean.rows(), mean.cols(), "remarl::Gaussian::sample", "actions", "the mean's shape");
    for (Index b = 0; b < mean.cols(); ++b)
      for (Index i = 0; i < mean.rows(); ++i)
        actions(i, b) = mean(i, b) + std::exp(log_std(i)) * static_cast<T>(rng.normal());
  }

  /// Adds weights(b) · ∂ log π(a_b|b)/∂μ_b to dmean(:, b), i.e. w_b (a − μ)/σ², and
  /// Σ_b weights(b) · ∂ log π/∂log σ = Σ_b w_b ((a − μ)²/σ² − 1) to dlog_std.
  static void log_prob_grad(const Eigen::Ref<const Matrix>& mean, const Eigen::Ref<const Vector>& log_std,
                            const Eigen::Ref<const Matrix>& actions, const Eigen::Ref<const Vector>& weights,
                            Eigen::Ref<Matrix> dmean, Eigen::Ref<Vector> dlog_std) {
    check(mean, log_std, "log_prob_grad");
    const char* who = "remarl::Gaussian::log_prob_grad";
    check_shape(actions, mean.rows(), mean.cols(), who, "actions", "the mean's shape");
    check_shape(weights, mean.cols(), 1, who, "weights", "batch x 1");
    check_shape(dmean, mean.rows(), mean.cols(), who, "dmean", "the mean's shape");
    check_shape(dlog_std, log_std.size(), 1, who, "dlog_std", "the log-std's shape");
    for (Index b = 0; b < mean.cols(); ++b) {
      const T w = weights(b);
      for (Index i = 0; i < mean.rows(); ++i) {
        const T inv_var = std::exp(T(-2) * log_std(i));
        const T d = actions(i, b) - mean(i, b);
        dmean(i, b) += w * d * inv_var;
        dlog_std(i) += w * (d * d * inv_var - T(1));
      }
    }
  }

  /// Adds weight · ∂H/∂log σ = weight (for every entry) to dlog_std; H does not depend on μ.
  /// Pass weight = Σ_b of the per-sample entropy weights.
  static void entropy_grad(const Eigen::Ref<const Vector>& log_std, T weight, Eigen::Ref<Vector> dlog_std) {
    check_log_std(log_std, "entropy_grad");
    check_shape(dlog_std, log_std.size(), 1, "remarl::Gaussian::entropy_grad", "dlog_std", "the log-std's shape");
    dlog_std.array() += weight;
  }

 private:
  static constexpr T log_two_pi() { return static_cast<T>(1.8378770664093454835606594728112); }

  static void check_log_std(const Eigen::Ref<const Vector>& log_std, const char* where) {
    REMARL_CHECK(log_std.allFinite(), "remarl::Gaussian::", where, ": log_std holds a non-finite value (",
                 log_std.size(), " entries), expected all finite");
  }
  static void check(const Eigen::Ref<const Matrix>& mean, const Eigen::Ref<const Vector>& log_std,
                    const char* where) {
    REMARL_CHECK(log_std.size() == mean.rows(), "remarl::Gaussian::", where, ": log_std has shape ",
                 log_std.size(), " x 1, expected ", mean.rows(), " x 1 (the mean has shape ", mean.rows(), " x ",
                 mean.cols(), ", action_dim x batch)");
    check_log_std(log_std, where);
  }
};

/// Float Gaussian used by policies.
using Gaussian = BasicGaussian<Scalar>;

}  // namespace remarl::nn

#endif  // REMARL_NN_GAUSSIAN_HPP
