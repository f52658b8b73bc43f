// remarl/concepts/sequence_network.hpp — the SequenceNetwork contract: a recurrent network over flat θ.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CONCEPTS_SEQUENCE_NETWORK_HPP
#define REMARL_CONCEPTS_SEQUENCE_NETWORK_HPP

#include <Eigen/Core>
#include <concepts>

#include "remarl/core/abi.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A *sequence network* is a recurrent network as a pure function of flat parameters θ, an
/// initial state h0 and a window of T steps of inputs, with per-step reset flags
/// (`nn::Gru`, nn/gru.hpp). It is its own concept, not a `Network`, because its call has more
/// arguments than (θ, x) and its backward more results than (dθ, dx) (docs/nn.md#gru):
///
/// - the batch size B is not the input's column count: x holds T steps of B columns
///   (`input_size × (T·B)`, step t in columns [t·B, (t+1)·B)), and B comes from h0;
/// - the initial state h0 (`hidden_size × B`) is an input, and backward returns ∂L/∂h0, which
///   truncated backpropagation through time and the hidden states stored by a rollout need;
/// - `resets(b, t) = 1` zeroes sample b's state before step t (an episode starts there): a
///   `Network`'s columns are independent samples, a sequence network's are not.
///
/// Folding these into `Network`'s signature (a state kept in the object, or T stored in the
/// cache) would hide the time axis in mutable state and break "forward is a pure function of its
/// arguments". A learner that needs a `Network` for one step wraps the sequence network itself.
/// Skeleton (one comment per member):
/// @code
/// struct MyRnn {
///   struct Cache { ... };                 // activations of the last forward window (default-constructible)
///   Index num_parameters() const;         // length of θ
///   Index input_size() const;             // rows of x
///   Index output_size() const;            // rows of y (the state, for a plain GRU: = hidden_size())
///   Index hidden_size() const;            // rows of h0
///   void init(Eigen::Ref<Vector> theta, Rng& rng) const;   // θ from rng alone
///   // y = f(θ, x, h0, resets): output_size × (T·B), held in `cache` until its next forward
///   const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x,
///                         const Eigen::Ref<const Matrix>& h0, const Eigen::Ref<const FlagMatrix>& resets,
///                         Cache& cache) const;
///   // dθ += ∂L/∂θ for dy = ∂L/∂y of the last forward window; *dx = ∂L/∂x and *dh0 = ∂L/∂h0 unless null
///   void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
///                 Eigen::Ref<Vector> dtheta, Matrix* dx, Matrix* dh0) const;
/// };
/// @endcode
/// Each requirement is its own named concept, so a compiler names the one that is missing.

/// `hidden_size()`: rows of the initial state h0 (and of every step's state).
template <class N>
concept HasHiddenSize = requires(const N& n) {
  { n.hidden_size() } -> std::convertible_to<Index>;
};

/// `init(theta, rng)` fills θ from `rng` alone (deterministic per stream).
template <class N>
concept HasSequenceInit = requires(const N& n, Eigen::Ref<Vector> theta, Rng& rng) {
  n.init(theta, rng);
};

/// `N::Cache` (default-constructible) and `forward(theta, x, h0, resets, cache)` returning y by reference.
template <class N>
concept HasSequenceForward = requires(const N& n, Eigen::Ref<const Vector> theta,
                                      const Eigen::Ref<const Matrix>& x, const Eigen::Ref<const Matrix>& h0,
                                      const Eigen::Ref<const FlagMatrix>& resets, typename N::Cache& cache) {
  requires std::default_initializable<typename N::Cache>;
  { n.forward(theta, x, h0, resets, cache) } -> std::convertible_to<const Matrix&>;
};

/// `backward(theta, cache, dy, dtheta, dx, dh0)`: adds ∂L/∂θ into dtheta, writes ∂L/∂x to `*dx`
/// and ∂L/∂h0 to `*dh0` unless they are null.
template <class N>
concept HasSequenceBackward = requires(const N& n, Eigen::Ref<const Vector> theta, typename N::Cache& cache,
                                       const Eigen::Ref<const Matrix>& dy, Eigen::Ref<Vector> dtheta,
                                       Matrix* dx, Matrix* dh0) {
  n.backward(theta, cache, dy, dtheta, dx, dh0);
};

/// A float recurrent network over flat parameters (copyable, like `Network`).
template <class N>
concept SequenceNetwork = std::copy_constructible<N> && HasNetworkSizes<N> && HasHiddenSize<N> &&
    HasSequenceInit<N> && HasSequenceForward<N> && HasSequenceBackward<N>;

/// A SequenceNetwork that also acts one step at a time: `step(theta, x, h, cache)` returns y
/// (output_size × B) for inputs x (input_size × B) from state h (hidden_size × B), which it
/// replaces by the new state (nn::DenseGruDense::step; the value-based learners act through it).
template <class N>
concept StepSequenceNetwork = SequenceNetwork<N> && requires(const N& n, Eigen::Ref<const Vector> theta,
                                                             const Eigen::Ref<const Matrix>& x, Matrix& h,
                                                             typename N::Cache& cache) {
  { n.step(theta, x, h, cache) } -> std::convertible_to<const Matrix&>;
};

/// The first requirement of `SequenceNetwork` that N misses, as ONE static_assert stating the
/// expected signature (as check_network does for Network); true when N models SequenceNetwork.
template <class N>
consteval bool check_sequence_network() {
  using V = Vector;
  using M = Matrix;
  if constexpr (!HasNetworkSizes<N>) {
    static_assert(HasNetworkSizes<N>,
                  "remarl::SequenceNetwork: the network needs `Index num_parameters() const`, `Index input_size() "
                  "const` and `Index output_size() const`");
  } else if constexpr (!HasHiddenSize<N>) {
    static_assert(HasHiddenSize<N>, "remarl::SequenceNetwork: the network needs `Index hidden_size() const` (rows "
                                    "of its hidden state)");
  } else if constexpr (!requires { typename N::Cache; }) {
    static_assert(HasSequenceForward<N>, "remarl::SequenceNetwork: the network needs a nested type `Cache` "
                                         "(default-constructible) that holds the activations of the last forward");
  } else if constexpr (!HasSequenceInit<N>) {
    static_assert(HasSequenceInit<N>, "remarl::SequenceNetwork: init must be callable as `void "
                                      "init(Eigen::Ref<Vector> theta, Rng& rng) const`");
  } else if constexpr (!HasSequenceForward<N>) {
    static_assert(HasSequenceForward<N>,
                  "remarl::SequenceNetwork: forward must be callable as `const Matrix& forward(Eigen::Ref<const "
                  "Vector> theta, const Eigen::Ref<const Matrix>& x, const Eigen::Ref<const Matrix>& h0, const "
                  "Eigen::Ref<const FlagMatrix>& resets, Cache& cache) const` (Cache default-constructible)");
  } else if constexpr (!HasSequenceBackward<N>) {
    if constexpr (requires(const N& n, Eigen::Ref<const V> t, typename N::Cache& c, const Eigen::Ref<const M>& dy,
                           V& dt, M* dx, M* dh0) { n.backward(t, c, dy, dt, dx, dh0); }) {
      static_assert(HasSequenceBackward<N>,
                    "remarl::SequenceNetwork: backward must take `Eigen::Ref<Vector> dtheta`, not `Vector& dtheta` "
                    "(the learners pass a segment of a larger gradient vector, which does not bind to Vector&)");
    } else {
      static_assert(HasSequenceBackward<N>,
                    "remarl::SequenceNetwork: backward must be callable as `void backward(Eigen::Ref<const Vector> "
                    "theta, Cache& cache, const Eigen::Ref<const Matrix>& dy, Eigen::Ref<Vector> dtheta, Matrix* "
                    "dx, Matrix* dh0) const`");
    }
  } else if constexpr (!std::copy_constructible<N>) {
    static_assert(std::copy_constructible<N>, "remarl::SequenceNetwork: the network must be copy-constructible (a "
                                              "learner keeps its own copy of the architecture)");
  }
  return SequenceNetwork<N>;
}

/// What the PPO family's actors accept: a Network, or a SequenceNetwork (a recurrent actor). A
/// type that models neither fails with the first requirement it misses: as a SequenceNetwork when
/// it has `hidden_size()` (it means to be recurrent), as a Network otherwise. BasicMultiAgentActor
/// and BasicPpoLearner check their actor network with it.
template <class N>
consteval bool check_actor_network() {
  if constexpr (Network<N> || SequenceNetwork<N>) {
    return true;
  } else if constexpr (HasHiddenSize<N>) {
    return check_sequence_network<N>();
  } else {
    return check_network<N>();
  }
}

}  // namespace remarl

#endif  // REMARL_CONCEPTS_SEQUENCE_NETWORK_HPP
