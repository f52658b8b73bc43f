// remarl/nn/flops.hpp — dense-layer FLOP counts of a network's forward and backward passes (compute-fair axes).
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_FLOPS_HPP
#define REMARL_NN_FLOPS_HPP

#include "remarl/core/abi.hpp"
#include <limits>

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// The counting rule of every `*_flops` figure in remarl (metrics.csv's update_flops, the
/// benchmarks' FLOPs per iteration): 2 FLOPs per multiply-add of the dense layers; a backward
/// pass computes weight gradients (2·MACs) and input gradients (2·MACs) of every layer but the
/// first, unless the caller also needs the input gradient (then add the first layer's 2·MACs).
/// Activations, biases, losses and optimiser steps are not counted (they are O(width), not
/// O(width²)).

namespace detail {

/// Dense-layer FLOPs of one forward pass per sample (2·multiply-adds) of a network that reports
/// `multiply_adds()`; NaN for networks that do not (update_flops is then NaN).
template <class Net>
[[nodiscard]] double forward_flops(const Net& net) {
  if constexpr (requires { net.multiply_adds(); }) {
    return 2.0 * static_cast<double>(net.multiply_adds());
  } else {
    return std::numeric_limits<double>::quiet_NaN();
  }
}

/// Forward + backward FLOPs per sample: forward 2·MACs, weight gradients 2·MACs, input gradients
/// 2·MACs of every layer but the first (`layer_sizes()` gives the first layer's size).
/// A network that reports `backward_multiply_adds()` (a recurrent one, nn/dense_gru_dense.hpp:
/// per sample and step, weight and input gradients but not the first layer's input gradient)
/// counts 2·(forward + backward multiply-adds).
template <class Net>
[[nodiscard]] double forward_backward_flops(const Net& net) {
  if constexpr (requires { net.multiply_adds(); net.backward_multiply_adds(); }) {
    return 2.0 * static_cast<double>(net.multiply_adds() + net.backward_multiply_adds());
  } else if constexpr (requires { net.multiply_adds(); net.layer_sizes(); }) {
    const auto& s = net.layer_sizes();
    return 6.0 * static_cast<double>(net.multiply_adds()) - 2.0 * static_cast<double>(s[0] * s[1]);
  } else {
    return std::numeric_limits<double>::quiet_NaN();
  }
}

/// Backward FLOPs per sample of a pass that needs only the input gradient ∂L/∂x (no weight
/// gradients): 2·MACs of every layer (the critic's action gradient in a DDPG-style actor step).
template <class Net>
[[nodiscard]] double input_gradient_flops(const Net& net) {
  return forward_flops(net);
}

}  // namespace detail

}  // namespace remarl

#endif  // REMARL_NN_FLOPS_HPP
