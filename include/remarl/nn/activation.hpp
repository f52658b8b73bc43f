// remarl/nn/activation.hpp — element-wise activations of the flat-parameter MLP and their derivatives.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_ACTIVATION_HPP
#define REMARL_NN_ACTIVATION_HPP

#include <Eigen/Core>
#include <string_view>

#include "remarl/core/abi.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// Activation applied after a Linear layer.
enum class Activation {
  kIdentity,  ///< f(z) = z
  kRelu,      ///< f(z) = max(z, 0); f'(0) is taken as 0
  kTanh,      ///< f(z) = tanh(z)
};

/// Human-readable name ("identity", "relu", "tanh"), for messages and benchmarks.
[[nodiscard]] constexpr std::string_view to_string(Activation a) noexcept {
  switch (a) {
    case Activation::kIdentity: return "identity";
    case Activation::kRelu: return "relu";
    case Activation::kTanh: return "tanh";
  }
  return "unknown";
}

namespace detail {

/// a = f(a) in place, one pass over `a` (the bias is already in `a`: Mlp's GEMM accumulates onto it).
template <class Dst>
void activate(Eigen::MatrixBase<Dst>& a, Activation f) {
  using T = typename Dst::Scalar;
  switch (f) {
    case Activation::kIdentity: break;
    case Activation::kRelu: a = a.cwiseMax(T(0)); break;
    case Activation::kTanh: a = a.array().tanh().matrix(); break;
  }
}

/// g ⊙= f'(z), written in terms of the activation's output a = f(z) (ReLU: a > 0; tanh: 1 - a²),
/// so the forward pass stores only its outputs.
template <class Grad, class Out>
void activation_backward(Eigen::MatrixBase<Grad>& g, const Eigen::MatrixBase<Out>& a, Activation f) {
  using T = typename Grad::Scalar;
  switch (f) {
    case Activation::kIdentity: break;
    case Activation::kRelu: g = (a.array() > T(0)).select(g, T(0)); break;
    case Activation::kTanh: g.array() *= T(1) - a.array().square(); break;
  }
}

}  // namespace detail
}  // namespace remarl::nn

#endif  // REMARL_NN_ACTIVATION_HPP
