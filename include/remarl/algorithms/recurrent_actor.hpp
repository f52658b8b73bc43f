// remarl/algorithms/recurrent_actor.hpp — a shared recurrent actor unrolled over whole padded episodes (inputs, Gumbel-softmax, backward).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_RECURRENT_ACTOR_HPP
#define REMARL_ALGORITHMS_RECURRENT_ACTOR_HPP

#include <cstdint>

#include "remarl/algorithms/epsilon_greedy.hpp"
#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/grow_matrix.hpp"
#include "remarl/nn/gumbel_softmax.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What a shared recurrent actor sees at step t (FACMAC's `qmixrnn` agent on SMAC, paper §5.2):
/// x_{i,t} = [o_{i,t} ; onehot(a_{i,t−1}) ; onehot(i)], the last action zero at t = 0 (and at
/// padded steps), the agent one-hot when `agent_id`.
struct RecurrentActorInput {
  Index num_agents = 1;
  Index obs_dim = 1;
  Index n_actions = 2;
  bool last_action = true;
  bool agent_id = true;

  [[nodiscard]] Index size() const noexcept {
    return obs_dim + (last_action ? n_actions : 0) + (agent_id ? num_agents : 0);
  }

  /// Writes the inputs of steps 0 … S−1 of episodes b0 … b0+n−1 of `batch` into `x`
  /// (size() × S·n·N, chunk-local time-major: column (t·n + e)·N + i) and their action masks
  /// into `masks` (n_actions × S·n·N). Step t's last action is the buffer's a_{t−1} where step
  /// t−1 is filled, else zero. `x` and `masks` are Eigen matrices or grow-only nn::GrowMatrix
  /// workspaces (which keep the largest chunk's storage).
  template <class X, class Masks>
  void write(const EpisodeBatch& batch, Index b0, Index n, Index S, X& xs, Masks& ms) const {
    const Index B = batch.batch_size(), N = num_agents, nN = n * N, BN = B * N, D = obs_dim, A = n_actions;
    REMARL_CHECK(S >= 1 && S <= batch.spec().max_steps + 1 && b0 >= 0 && n >= 1 && b0 + n <= B,
                 "remarl::RecurrentActorInput::write: steps ", S, ", episodes [", b0, ", ", b0 + n,
                 ") do not fit the batch's ", batch.spec().max_steps + 1, " steps and ", B, " episodes");
    xs.resize(size(), S * nN);
    ms.resize(A, S * nN);
    auto&& x = nn::view(xs);
    auto&& masks = nn::view(ms);
    x.setZero();
    for (Index t = 0; t < S; ++t) {
      x.topRows(D).middleCols(t * nN, nN) = batch.observations.middleCols(t * BN + b0 * N, nN);
      masks.middleCols(t * nN, nN) = batch.action_masks.middleCols(t * BN + b0 * N, nN);
      if (last_action && t >= 1)
        for (Index e = 0; e < n; ++e) {
          if (batch.filled((t - 1) * B + b0 + e) == 0) continue;
          for (Index i = 0; i < N; ++i) {
            const Index a = batch.actions(((t - 1) * B + b0 + e) * N + i);
            REMARL_CHECK(a >= 0 && a < A, "remarl::RecurrentActorInput::write: a stored action is ", a,
                         ", expected 0 <= a < n_actions = ", A);
            x(D + a, (t * n + e) * N + i) = Scalar(1);
          }
        }
    }
    if (agent_id)
      for (Index c = 0; c < S * nN; ++c) x(D + (last_action ? A : 0) + c % N, c) = Scalar(1);
  }

  /// The input of one acting step: obs (obs_dim × E·N), the previous actions as one-hot rows
  /// (n_actions × E·N, zero at an episode start), the agent one-hot (column c is agent c mod N).
  template <class Last>
  void write_step(const Matrix& obs, const Last& last, Matrix& x) const {
    const Index cols = obs.cols(), D = obs_dim;
    REMARL_CHECK(obs.rows() == D && cols % num_agents == 0, "remarl::RecurrentActorInput::write_step: obs is ",
                 obs.rows(), " x ", cols, ", expected obs_dim = ", D, " rows and whole agent groups");
    x.setZero(size(), cols);
    x.topRows(D) = obs;
    if (last_action) x.middleRows(D, n_actions) = last;
    if (agent_id)
      for (Index c = 0; c < cols; ++c) x(D + (last_action ? n_actions : 0) + c % num_agents, c) = Scalar(1);
  }
};

/// One unrolled pass of a shared SequenceNetwork actor over the first `steps` steps of a
/// chunk's inputs (every sequence starts from h = 0 at its episode's step 0: a column block of
/// n·N sequences, no resets inside, padded steps after an episode's end run on zero inputs and
/// are masked out by the caller's zero output gradient). The outputs are logits; `sample`
/// turns them into straight-through Gumbel-softmax one-hot actions under the masks, `greedy`
/// into the one-hot masked argmax (test-mode target actions). `backward` takes ∂L/∂(one-hot)
/// through the straight-through estimator and the network through time.
template <SequenceNetwork Net>
struct RecurrentActorPass {
  typename Net::Cache cache;
  Matrix h0;
  Matrix logits;   ///< n_actions × steps·sequences
  Matrix y;        ///< the one-hot actions of the last sample / greedy
  Matrix dlogits;
  FlagMatrix resets;  ///< sequences × steps zeros (no episode starts inside the window)
  nn::GumbelSoftmax gs;
  nn::Categorical cat;

  /// logits of steps 0 … steps−1 (x: input × at least steps·sequences columns).
  void forward(const Net& net, const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& x, Index steps,
               Index sequences) {
    if (h0.rows() != net.hidden_size() || h0.cols() != sequences) h0.setZero(net.hidden_size(), sequences);
    if (resets.rows() != sequences || resets.cols() != steps) resets.setZero(sequences, steps);
    logits = net.forward(theta, x.leftCols(steps * sequences), h0, resets, cache);
  }
  /// y = the straight-through Gumbel-softmax sample of the logits (masks: the same columns).
  void sample(const Eigen::Ref<const FlagMatrix>& masks, Rng& noise) { y = gs.sample(logits, masks, noise); }
  /// y = onehot(masked argmax) of logits columns [first, end) (the others' rows are left zero).
  void greedy(const Eigen::Ref<const FlagMatrix>& masks, Index first) {
    const Index cols = logits.cols() - first;
    cat.compute(logits.rightCols(cols), masks);
    y.setZero(logits.rows(), cols);
    for (Index c = 0; c < cols; ++c) {
      Index j = 0;
      cat.log_probs().col(c).maxCoeff(&j);  // masked entries are −inf: never chosen
      y(j, c) = Scalar(1);
    }
  }
  /// g += ∂/∂θ of Σ dy ⊙ y through the last sample and forward.
  void backward(const Net& net, const Eigen::Ref<const Vector>& theta, const Matrix& dy, Eigen::Ref<Vector> g) {
    dlogits.setZero(dy.rows(), dy.cols());
    gs.backward(dy, dlogits);
    net.backward(theta, cache, dlogits, g, nullptr, nullptr);
  }
};

/// The behaviour policy of one acting step: with probability ε a uniform available action, else
/// a sample of the masked softmax of the logits (FACMAC's ε-mixed softmax sampling on SMAC).
/// Draws: per column, the categorical sample's, then one uniform() and (exploring) one below().
inline void epsilon_softmax(nn::Categorical& cat, const Matrix& logits, const FlagMatrix& masks, double epsilon,
                            Rng& rng, VectorI& actions) {
  cat.compute(logits, masks);
  actions.resize(logits.cols());
  cat.sample(rng, actions);
  for (Index c = 0; c < actions.size(); ++c)
    if (rng.uniform() < epsilon) actions(c) = static_cast<int>(uniform_available(masks, c, rng));
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_RECURRENT_ACTOR_HPP
