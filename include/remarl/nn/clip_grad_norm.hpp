// remarl/nn/clip_grad_norm.hpp — global gradient-norm clipping over several flat gradients.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_CLIP_GRAD_NORM_HPP
#define REMARL_NN_CLIP_GRAD_NORM_HPP

#include <Eigen/Core>
#include <cmath>
#include <initializer_list>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/norm.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

namespace detail {
/// ‖g‖ over all of `grads` (in double) and the factor clipping applies: max_norm / (‖g‖ + 1e-6)
/// when that is < 1 and ‖g‖ is finite, else 1.
template <class V>
double grad_norm_and_factor(std::initializer_list<Eigen::Ref<V>> grads, double max_norm, double& factor) {
  REMARL_CHECK(std::isfinite(max_norm) && max_norm > 0, "remarl::clip_grad_norm: max_norm = ",
               max_norm, ", expected a finite value > 0");
  double sq = 0.0;
  for (const auto& g : grads) sq += sum_of_squares(g.data(), g.size());  // Ref: contiguous
  const double norm = std::sqrt(sq);
  // torch.nn.utils.clip_grad_norm_: coef = max_norm / (norm + 1e-6), applied when < 1.
  const double coef = max_norm / (norm + 1e-6);
  factor = std::isfinite(norm) && coef < 1.0 ? coef : 1.0;
  return norm;
}

template <class V>
double clip_grad_norm_impl(std::initializer_list<Eigen::Ref<V>> grads, double max_norm) {
  double coef = 1.0;
  const double norm = grad_norm_and_factor<V>(grads, max_norm, coef);
  if (coef != 1.0) {
    for (const auto& g : grads) {
      // A const Ref still views writable memory; re-map it to scale in place.
      Eigen::Map<V> w(const_cast<typename V::Scalar*>(g.data()), g.size());
      w *= static_cast<typename V::Scalar>(coef);
    }
  }
  return norm;
}
}  // namespace detail

/// Scales every gradient in `grads` by `max_norm / (‖g‖ + 1e-6)` when that factor is < 1,
/// where ‖g‖ is the L2 norm of all of them concatenated (computed in double), as
/// torch.nn.utils.clip_grad_norm_ does. Returns the pre-clip norm. A non-finite norm leaves the
/// gradients unchanged and is returned as is, so the caller can report divergence.
/// @code
/// double n = nn::clip_grad_norm({actor_grad, critic_grad}, 0.5);
/// @endcode
inline double clip_grad_norm(std::initializer_list<Eigen::Ref<Vector>> grads, double max_norm) {
  return detail::clip_grad_norm_impl<Vector>(grads, max_norm);
}
/// Double-precision overload.
inline double clip_grad_norm(std::initializer_list<Eigen::Ref<VectorD>> grads, double max_norm) {
  return detail::clip_grad_norm_impl<VectorD>(grads, max_norm);
}

/// clip_grad_norm's norm and factor without scaling anything: returns ‖g‖ and sets `factor`
/// to the number clip_grad_norm would multiply every gradient by (1 when it would not clip).
/// For an optimiser that folds the factor into its own pass (nn::Adam::step_scaled).
inline double clip_grad_norm_factor(std::initializer_list<Eigen::Ref<Vector>> grads, double max_norm,
                                    double& factor) {
  return detail::grad_norm_and_factor<Vector>(grads, max_norm, factor);
}
/// Double-precision overload.
inline double clip_grad_norm_factor(std::initializer_list<Eigen::Ref<VectorD>> grads, double max_norm,
                                    double& factor) {
  return detail::grad_norm_and_factor<VectorD>(grads, max_norm, factor);
}

}  // namespace remarl::nn

#endif  // REMARL_NN_CLIP_GRAD_NORM_HPP
