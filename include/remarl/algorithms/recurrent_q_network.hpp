// remarl/algorithms/recurrent_q_network.hpp — JaxMARL's recurrent agent Q-network (Dense-ReLU → GRU → Dense) over flat θ.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_RECURRENT_Q_NETWORK_HPP
#define REMARL_ALGORITHMS_RECURRENT_Q_NETWORK_HPP

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/dense_gru_dense.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The agent network of JaxMARL's Q-learning baselines (`RNNQNetwork`): for input x_t (the
/// agent's observation with its agent-id one-hot) and state h,
/// @code
///   e_t = ReLU(W_e x_t + b_e)            (input_size → H)
///   h_t = GRU(e_t, h_{t-1})              (nn::Gru, H → H; reset to 0 where an episode starts)
///   Q_t = W_q h_t + b_q                  (H → n_actions)
/// @endcode
/// nn::BasicDenseGruDense (nn/dense_gru_dense.hpp) with no head hidden layer, a pure function of
/// one flat θ = [θ_e ; θ_gru ; θ_q] (the learner owns θ). `forward` runs a window of T steps for
/// B sequences (x: input_size × T·B, step t in columns [t·B, (t+1)·B), as nn::Gru), `backward`
/// back-propagates ∂L/∂Q of every step through time into dθ, and `step` advances one step from a
/// given state for acting.
/// Init (`init`): orthogonal with gain 1 and zero biases on both dense layers (JaxMARL's
/// `orthogonal(init_scale = 1.0)`), nn::Gru's orthogonal init in between.
/// @tparam T float for training, double for gradient checks.
template <class T = Scalar>
class BasicRecurrentQNetwork : public nn::BasicDenseGruDense<T> {
  using Base = nn::BasicDenseGruDense<T>;

 public:
  /// @param input_size rows of x; @param hidden H (JaxMARL: 512 on SMAX); @param n_actions rows of Q.
  BasicRecurrentQNetwork(Index input_size, Index hidden, Index n_actions)
      : Base(input_size, hidden, {}, n_actions, {.embed = 1.0, .head_hidden = 1.0, .output = 1.0}) {}

  [[nodiscard]] Index n_actions() const noexcept { return this->output_size(); }
};

using RecurrentQNetwork = BasicRecurrentQNetwork<Scalar>;

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_RECURRENT_Q_NETWORK_HPP
