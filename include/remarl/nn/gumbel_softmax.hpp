// remarl/nn/gumbel_softmax.hpp — Gumbel-softmax with the straight-through estimator.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_GUMBEL_SOFTMAX_HPP
#define REMARL_NN_GUMBEL_SOFTMAX_HPP

#include <Eigen/Core>
#include <cmath>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/softmax.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// Straight-through Gumbel-softmax (Jang et al. 2017), the discrete-action relaxation the paper
/// uses for ReMADDPG / ReFACMAC on SMAC:
///   forward:  y = onehot(argmax_j (logits_j + g_j)),  g ~ Gumbel(0, 1)  (the hard sample),
///   backward: ∂y/∂logits taken as that of the soft sample s = softmax((logits + g) / τ):
///             dlogits = (1/τ) s ⊙ (dy − ⟨dy, s⟩).
/// Masked-out actions (mask = 0) are never chosen, have s = 0 and get zero gradient.
/// Buffers are reused across calls; no allocation once the batch shape is fixed.
/// @tparam T scalar: float for training, double for gradient checks.
template <class T>
class BasicGumbelSoftmax {
 public:
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  /// @param tau temperature τ (finite, > 0); small τ makes s close to the hard one-hot.
  explicit BasicGumbelSoftmax(T tau = T(1)) : tau_(tau) {
    REMARL_CHECK(std::isfinite(static_cast<double>(tau)) && tau > T(0), "remarl::GumbelSoftmax: tau = ", tau,
                 ", expected a finite temperature > 0");
  }
  [[nodiscard]] T tau() const noexcept { return tau_; }

  /// Draws g ~ Gumbel(0, 1) per entry and evaluates the sample; returns the hard one-hot
  /// (n_actions × batch). The optional mask is n_actions × batch, 1 = available.
  const Matrix& sample(const Eigen::Ref<const Matrix>& logits, Rng& rng) {
    draw(logits.rows(), logits.cols(), rng);
    return evaluate(logits, noise_, nullptr);
  }
  const Matrix& sample(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const FlagMatrix>& mask, Rng& rng) {
    draw(logits.rows(), logits.cols(), rng);
    return evaluate(logits, noise_, &mask);
  }
  /// Same with caller-supplied noise (e.g. zeros for the deterministic relaxation, or fixed
  /// noise in tests).
  const Matrix& sample_with_noise(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const Matrix>& noise) {
    return evaluate(logits, noise, nullptr);
  }
  const Matrix& sample_with_noise(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const Matrix>& noise,
                                  const Eigen::Ref<const FlagMatrix>& mask) {
    return evaluate(logits, noise, &mask);
  }

  /// The hard one-hot sample of the last call (n_actions × batch).
  [[nodiscard]] const Matrix& hard() const noexcept { return hard_; }
  /// The soft sample s = softmax((logits + g)/τ) of the last call.
  [[nodiscard]] const Matrix& soft() const noexcept { return ws_.probs; }
  /// Index of the hard sample per column.
  [[nodiscard]] const VectorI& actions() const noexcept { return actions_; }

  /// dlogits += (1/τ) s ⊙ (dy − 1 ⟨dy, s⟩) column by column: the straight-through gradient,
  /// where dy = ∂L/∂y (n_actions × batch) for the hard sample y.
  void backward(const Eigen::Ref<const Matrix>& dy, Eigen::Ref<Matrix> dlogits) const {
    REMARL_CHECK(computed_, "remarl::GumbelSoftmax::backward: no sample yet. Call sample(...) first");
    const Index n = hard_.rows(), batch = hard_.cols();
    check_shape(dy, n, batch, "remarl::GumbelSoftmax::backward", "dy", "the logits' shape of the last sample");
    check_shape(dlogits, n, batch, "remarl::GumbelSoftmax::backward", "dlogits", "the logits' shape of the last sample");
    const T inv_tau = T(1) / tau_;
    for (Index b = 0; b < batch; ++b) {
      const auto s = ws_.probs.col(b).array();
      const T inner = (dy.col(b).array() * s).sum();
      dlogits.col(b).array() += inv_tau * s * (dy.col(b).array() - inner);
    }
  }

 private:
  void draw(Index n, Index batch, Rng& rng) {
    if (noise_.rows() != n || noise_.cols() != batch) noise_.resize(n, batch);
    for (Index i = 0; i < noise_.size(); ++i) noise_.data()[i] = static_cast<T>(rng.gumbel());
  }

  const Matrix& evaluate(const Eigen::Ref<const Matrix>& logits, const Eigen::Ref<const Matrix>& noise,
                         const Eigen::Ref<const FlagMatrix>* mask) {
    computed_ = false;
    const Index n = logits.rows(), batch = logits.cols();
    check_shape(noise, n, batch, "remarl::GumbelSoftmax", "noise", "the logits' shape");
    detail::check_finite_logits(logits, "remarl::GumbelSoftmax", "logits");
    if (z_.rows() != n || z_.cols() != batch) {
      z_.resize(n, batch);
      hard_.resize(n, batch);
      actions_.resize(batch);
    }
    z_ = (logits + noise) / tau_;
    detail::masked_log_softmax<T>(z_, mask, ws_, "remarl::GumbelSoftmax");
    hard_.setZero();
    for (Index b = 0; b < batch; ++b) {
      Index j = 0;
      ws_.log_probs.col(b).maxCoeff(&j);  // masked entries are −inf: never chosen
      hard_(j, b) = T(1);
      actions_(b) = static_cast<int>(j);
    }
    computed_ = true;
    return hard_;
  }

  T tau_;
  Matrix noise_, z_, hard_;
  VectorI actions_;
  detail::SoftmaxWorkspace<T> ws_;
  bool computed_ = false;
};

/// Float Gumbel-softmax used by deterministic-gradient learners with discrete actions.
using GumbelSoftmax = BasicGumbelSoftmax<Scalar>;

}  // namespace remarl::nn

#endif  // REMARL_NN_GUMBEL_SOFTMAX_HPP
