// remarl/nn/clip_grad_norm.hpp — global gradient-norm clipping over several flat gradients.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_CLIP_GRAD_NORM_HPP
#define REMARL_NN_CLIP_GRAD_NORM_HPP

#include <Eigen/Core>
#include <cmath>
#include <initializer_list>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

namespace detail {
template <class V>
double clip_grad_norm_impl(std::initializer_list<Eigen::Ref<V>> grads, double max_norm) {
  REMARL_CHECK(std::isfinite(max_norm) && max_norm > 0, "remarl::clip_grad_norm: max_norm = ",
               max_norm, ", expected a finite value > 0");
  double sq = 0.0;
  for (const auto& g : grads) sq += g.template cast<double>().squaredNorm();
  const double norm = std::sqrt(sq);
  // torch.nn.utils.clip_grad_norm_: coef = max_norm / (norm + 1e-6), applied when < 1.
  const double coef = max_norm / (norm + 1e-6);
  if (std::isfinite(norm) && coef < 1.0) {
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

}  // namespace remarl::nn

#endif  // REMARL_NN_CLIP_GRAD_NORM_HPP
