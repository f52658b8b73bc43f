// remarl/concepts/network.hpp — the Network contract: a pure function of flat parameters (θ, x).
// SPDX-License-Identifier: MIT
#ifndef REMARL_CONCEPTS_NETWORK_HPP
#define REMARL_CONCEPTS_NETWORK_HPP

#include <Eigen/Core>
#include <concepts>

#include "remarl/core/abi.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A *network* is a pure function of a flat parameter vector θ and a batch x (one column a
/// sample), Flax's `apply` in C++ (docs/architecture.md, "Core decisions"): the object holds only the
/// architecture, activations live in an explicit `Cache`, `forward` is `const`, and the learner
/// owns θ. The PPO pieces (MultiAgentActor, ValueCritic, PpoLearner) are templates over it, with
/// `nn::Mlp` (nn/mlp.hpp) as the default. Skeleton (one comment per member):
/// @code
/// struct MyNet {
///   struct Cache { ... };                 // activations of the last forward (default-constructible)
///   Index num_parameters() const;         // length of θ
///   Index input_size() const;             // rows of x
///   Index output_size() const;            // rows of y
///   // θ from rng; output_gain scales the last layer (PPO: 0.01 policy head, 1 value head)
///   void init(Eigen::Ref<Vector> theta, Rng& rng, Scalar output_gain) const;
///   // y = f(θ, x), output_size × batch, held in `cache` until its next forward
///   const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x, Cache& cache) const;
///   // dθ += ∂L/∂θ for dy = ∂L/∂y of the last forward on `cache`; and, if dx is not null, *dx = ∂L/∂x
///   void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
///                 Eigen::Ref<Vector> dtheta, Matrix* dx) const;
/// };
/// @endcode
/// Optional members the PPO learner uses when present: `batch_block()` (columns per fused
/// forward → loss → backward step, 0 = the whole batch) and `layer_sizes()` + `multiply_adds()`
/// (dense-layer FLOP counts for `update_flops`, NaN without them).
/// Each requirement is its own named concept, so a compiler names the one that is missing.

/// `num_parameters()`, `input_size()` and `output_size()` give the sizes of θ, x and y.
template <class N>
concept HasNetworkSizes = requires(const N& n) {
  { n.num_parameters() } -> std::convertible_to<Index>;
  { n.input_size() } -> std::convertible_to<Index>;
  { n.output_size() } -> std::convertible_to<Index>;
};

/// `init(theta, rng, output_gain)` fills θ from `rng` alone (deterministic per stream).
template <class N>
concept HasNetworkInit = requires(const N& n, Eigen::Ref<Vector> theta, Rng& rng, Scalar gain) {
  n.init(theta, rng, gain);
};

/// `N::Cache` (default-constructible) and `forward(theta, x, cache)` returning y by reference.
template <class N>
concept HasNetworkForward = requires(const N& n, Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x,
                                     typename N::Cache& cache) {
  requires std::default_initializable<typename N::Cache>;
  { n.forward(theta, x, cache) } -> std::convertible_to<const Matrix&>;
};

/// `backward(theta, cache, dy, dtheta, dx)`: adds ∂L/∂θ into dtheta and writes ∂L/∂x to `*dx`
/// unless dx is null.
template <class N>
concept HasNetworkBackward = requires(const N& n, Eigen::Ref<const Vector> theta, typename N::Cache& cache,
                                      const Eigen::Ref<const Matrix>& dy, Eigen::Ref<Vector> dtheta, Matrix* dx) {
  n.backward(theta, cache, dy, dtheta, dx);
};

/// A float network over flat parameters that the PPO pieces can train (copyable: a learner
/// keeps its own copy of the architecture).
template <class N>
concept Network = std::copy_constructible<N> && HasNetworkSizes<N> && HasNetworkInit<N> && HasNetworkForward<N> &&
                  HasNetworkBackward<N>;

/// The first requirement of `Network` that N misses, as ONE static_assert stating the expected
/// signature (the concept alone reports only "the required expression ... is invalid"); true when
/// N models Network. Write `static_assert(remarl::check_network<MyNet>());` next to a network;
/// BasicValueCritic and BasicMultiAgentActor check their networks with it.
template <class N>
consteval bool check_network() {
  using V = Vector;
  using M = Matrix;
  if constexpr (!HasNetworkSizes<N>) {
    static_assert(HasNetworkSizes<N>,
                  "remarl::Network: the network needs `Index num_parameters() const`, `Index input_size() const` "
                  "and `Index output_size() const`");
  } else if constexpr (!requires { typename N::Cache; }) {
    static_assert(HasNetworkForward<N>,
                  "remarl::Network: the network needs a nested type `Cache` (default-constructible) that holds "
                  "the activations of the last forward");
  } else if constexpr (!std::default_initializable<typename N::Cache>) {
    static_assert(HasNetworkForward<N>, "remarl::Network: `N::Cache` must be default-constructible");
  } else if constexpr (!HasNetworkInit<N>) {
    static_assert(HasNetworkInit<N>,
                  "remarl::Network: init must be callable as `void init(Eigen::Ref<Vector> theta, Rng& rng, "
                  "Scalar output_gain) const`");
  } else if constexpr (!HasNetworkForward<N>) {
    if constexpr (requires(N& n, Eigen::Ref<const V> t, const Eigen::Ref<const M>& x, typename N::Cache& c) {
                    n.forward(t, x, c);
                  }) {
      static_assert(HasNetworkForward<N>, "remarl::Network: forward must be a const member function");
    } else {
      static_assert(HasNetworkForward<N>,
                    "remarl::Network: forward must be callable as `const Matrix& forward(Eigen::Ref<const Vector> "
                    "theta, const Eigen::Ref<const Matrix>& x, Cache& cache) const`");
    }
  } else if constexpr (!HasNetworkBackward<N>) {
    if constexpr (requires(const N& n, Eigen::Ref<const V> t, typename N::Cache& c, const Eigen::Ref<const M>& dy,
                           V& dt, M* dx) { n.backward(t, c, dy, dt, dx); }) {
      static_assert(HasNetworkBackward<N>,
                    "remarl::Network: backward must take `Eigen::Ref<Vector> dtheta`, not `Vector& dtheta` (the "
                    "learners pass a segment of a larger gradient vector, which does not bind to Vector&)");
    } else if constexpr (requires(N& n, Eigen::Ref<const V> t, typename N::Cache& c, const Eigen::Ref<const M>& dy,
                                  Eigen::Ref<V> dt, M* dx) { n.backward(t, c, dy, dt, dx); }) {
      static_assert(HasNetworkBackward<N>, "remarl::Network: backward must be a const member function");
    } else {
      static_assert(HasNetworkBackward<N>,
                    "remarl::Network: backward must be callable as `void backward(Eigen::Ref<const Vector> theta, "
                    "Cache& cache, const Eigen::Ref<const Matrix>& dy, Eigen::Ref<Vector> dtheta, Matrix* dx) const`");
    }
  } else if constexpr (!std::copy_constructible<N>) {
    static_assert(std::copy_constructible<N>,
                  "remarl::Network: the network must be copy-constructible (a learner keeps its own copy of the "
                  "architecture)");
  }
  return Network<N>;
}

}  // namespace remarl

#endif  // REMARL_CONCEPTS_NETWORK_HPP
