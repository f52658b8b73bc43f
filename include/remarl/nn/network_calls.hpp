// remarl/nn/network_calls.hpp — calls a learner makes on any Network, with nn::Mlp's faster members when it has them.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_NETWORK_CALLS_HPP
#define REMARL_NN_NETWORK_CALLS_HPP

#include <Eigen/Core>
#include <type_traits>

#include "remarl/core/abi.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/grow_matrix.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {
namespace detail {

/// The DDPG family's initialisation of a network: PyTorch's default Linear init
/// (`init_uniform`, nn::Mlp) when the network has it, else its own `init(θ, rng, 1)`
/// (concepts/network.hpp: output gain 1).
template <class Net, class Theta>
void init_default(const Net& net, Theta&& theta, Rng& rng) {
  if constexpr (requires { net.init_uniform(theta, rng); }) {
    net.init_uniform(theta, rng);
  } else {
    net.init(theta, rng, 1);
  }
}

/// *dx = ∂L/∂x for dy = ∂L/∂y of the last forward on `cache`, without the parameter gradient when
/// the network can skip it (`backward_input`, nn::Mlp); otherwise a full backward whose parameter
/// gradient goes to `scratch` (resized and zeroed here) and is discarded.
template <class Net, class Theta, class Cache, class Dy, class Mat, class Vec>
void input_gradient(const Net& net, const Theta& theta, Cache& cache, const Dy& dy, Mat& dx, Vec& scratch) {
  if constexpr (requires { net.backward_input(theta, cache, dy, dx); }) {
    net.backward_input(theta, cache, dy, dx);
  } else {
    scratch.setZero(net.num_parameters());
    net.backward(theta, cache, dy, scratch, &dx);
  }
}

/// Whether Net writes ∂L/∂x into an nn::GrowMatrix (nn::Mlp's backward and backward_input).
template <class Net, class T>
concept WritesGrowingInputGradient =
    requires(const Net& net, const Eigen::Matrix<T, Eigen::Dynamic, 1>& theta, Eigen::Matrix<T, Eigen::Dynamic, 1>& g,
             typename Net::Cache& cache, const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>& dy,
             nn::GrowMatrix<T>& dx) {
      net.backward_input(theta, cache, dy, dx);
      net.backward(theta, cache, dy, g, &dx);
    };
/// The ∂L/∂x workspace a critic keeps for Net: a grow-only nn::GrowMatrix where Net writes one
/// (its storage then keeps the largest batch's size), else a Matrix. Read it through nn::view.
template <class Net, class T>
using InputGradientBuffer = std::conditional_t<WritesGrowingInputGradient<Net, T>, nn::GrowMatrix<T>,
                                               Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>>;

}  // namespace detail
}  // namespace remarl

#endif  // REMARL_NN_NETWORK_CALLS_HPP
