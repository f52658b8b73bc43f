// remarl/algorithms/actor_pass.hpp — one deterministic pass of a multi-agent feed-forward actor over agent columns (forward, Gumbel-softmax, backward).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_ACTOR_PASS_HPP
#define REMARL_ALGORITHMS_ACTOR_PASS_HPP

#include <cstddef>
#include <optional>
#include <vector>

#include "remarl/algorithms/multi_agent_actor.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/gumbel_softmax.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// One pass of a BasicMultiAgentActor's networks over agent columns `b·N + i` (OffPolicyLearner's
/// actor forward and backward; algorithms/recurrent_actor.hpp's RecurrentActorPass is its
/// recurrent form): the inputs, a cache per network and the outputs, kept for one backward.
/// Continuous actions: y = the network outputs (the network brings its own squashing).
/// Discrete: `forward` with noise gives y = the straight-through Gumbel-softmax one-hot sample
/// of the logits under the masks, without noise the one-hot masked argmax (test-mode target
/// actions); `backward` goes through the straight-through estimator, dlogits = (1/τ) s ⊙ (dy − ⟨dy, s⟩).
template <class Net>
struct ActorPass {
  using Actor = BasicMultiAgentActor<Net>;
  Matrix x;
  std::vector<typename Net::Cache> caches;
  Matrix y;   ///< the actions: network outputs, or (discrete) one-hot samples of the logits below
  Matrix dy;  ///< one network's output gradient (per-agent actors)
  Matrix logits, dlogits;  ///< discrete: the network outputs and their gradient
  nn::GumbelSoftmax gs;    ///< discrete: the straight-through sample of the last forward
  nn::Categorical cat;     ///< discrete: the masked argmax of test-mode (target) actions

  /// Sized for `actor` (one cache per network); discrete actions sample at temperature `gumbel_tau`.
  void prepare(const Actor& actor, double gumbel_tau) {
    if (actor.discrete()) gs = nn::GumbelSoftmax(static_cast<Scalar>(gumbel_tau));
    caches.resize(static_cast<std::size_t>(actor.num_networks()));
  }

  /// y = μ_θ(o) for agent columns `obs` (obs_dim × n·N). Discrete: `noise` given, the Gumbel
  /// sample under `masks`; null, the one-hot masked argmax.
  template <class Obs>
  void forward(const Actor& actor, const Vector& theta, const Obs& obs,
               const std::optional<Eigen::Ref<const FlagMatrix>>& masks = std::nullopt, Rng* noise = nullptr) {
    network_forward(actor, theta, obs);
    if (!actor.discrete()) return;
    logits.swap(y);
    if (noise != nullptr) {
      y = gs.sample(logits, *masks, *noise);
      return;
    }
    cat.compute(logits, *masks);
    y.setZero(logits.rows(), logits.cols());
    for (Index c = 0; c < logits.cols(); ++c) {
      Index j = 0;
      cat.log_probs().col(c).maxCoeff(&j);  // masked entries are −inf: never chosen
      y(j, c) = Scalar(1);
    }
  }

  /// g += ∂/∂θ of Σ dy ⊙ μ_θ(o) through the last forward.
  void backward(const Actor& actor, const Vector& theta, const Matrix& d, Vector& g) {
    if (actor.discrete()) {
      dlogits.setZero(d.rows(), d.cols());
      gs.backward(d, dlogits);
      network_backward(actor, theta, dlogits, g);
      return;
    }
    network_backward(actor, theta, d, g);
  }

 private:
  template <class Obs>
  void network_forward(const Actor& actor, const Vector& theta, const Obs& obs) {
    const Net& net = actor.network();
    const Index N = actor.num_agents(), cols = obs.cols();
    if (actor.shared()) {
      if (!actor.one_hot()) {
        y = net.forward(actor.parameters(theta, 0), obs, caches[0]);
        return;
      }
      x.resize(actor.input_dim(), cols);
      for (Index c = 0; c < cols; ++c) actor.write_input(x.col(c), obs.col(c), c % N);
      y = net.forward(actor.parameters(theta, 0), x, caches[0]);
      return;
    }
    const Index n = cols / N;
    x.resize(actor.input_dim(), n);
    y.resize(actor.output_dim(), cols);
    for (Index k = 0; k < N; ++k) {
      for (Index t = 0; t < n; ++t) x.col(t) = obs.col(t * N + k);
      const Matrix& out = net.forward(actor.parameters(theta, k), x, caches[static_cast<std::size_t>(k)]);
      for (Index t = 0; t < n; ++t) y.col(t * N + k) = out.col(t);
    }
  }

  void network_backward(const Actor& actor, const Vector& theta, const Matrix& d, Vector& g) {
    const Net& net = actor.network();
    if (actor.shared()) {
      net.backward(actor.parameters(theta, 0), caches[0], d, actor.parameters(g, 0), nullptr);
      return;
    }
    const Index N = actor.num_agents(), n = d.cols() / N;
    dy.resize(actor.output_dim(), n);
    for (Index k = 0; k < N; ++k) {
      for (Index t = 0; t < n; ++t) dy.col(t) = d.col(t * N + k);
      net.backward(actor.parameters(theta, k), caches[static_cast<std::size_t>(k)], dy, actor.parameters(g, k),
                   nullptr);
    }
  }
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_ACTOR_PASS_HPP
