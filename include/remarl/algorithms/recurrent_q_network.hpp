// remarl/algorithms/recurrent_q_network.hpp — JaxMARL's recurrent agent Q-network (Dense-ReLU → GRU → Dense) over flat θ.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_RECURRENT_Q_NETWORK_HPP
#define REMARL_ALGORITHMS_RECURRENT_Q_NETWORK_HPP

#include <cmath>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/gru.hpp"
#include "remarl/nn/mlp.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The agent network of JaxMARL's Q-learning baselines (`RNNQNetwork`): for input x_t (the
/// agent's observation with its agent-id one-hot) and state h,
/// @code
///   e_t = ReLU(W_e x_t + b_e)            (input_size → H)
///   h_t = GRU(e_t, h_{t-1})              (nn::Gru, H → H; reset to 0 where an episode starts)
///   Q_t = W_q h_t + b_q                  (H → n_actions)
/// @endcode
/// a pure function of one flat θ = [θ_e ; θ_gru ; θ_q] (the learner owns θ). `forward` runs a
/// window of T steps for B sequences (x: input_size × T·B, step t in columns [t·B, (t+1)·B), as
/// nn::Gru), `backward` back-propagates ∂L/∂Q of every step through time into dθ, and
/// `step` advances one step from a given state for acting.
/// Init (`init`): orthogonal with gain 1 and zero biases on both dense layers (JaxMARL's
/// `orthogonal(init_scale = 1.0)`), nn::Gru's orthogonal init in between.
/// @tparam T float for training, double for gradient checks.
template <class T = Scalar>
class BasicRecurrentQNetwork {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Dense = nn::BasicMlp<T>;
  using Recurrent = nn::BasicGru<T>;

  struct Cache {
    typename Dense::Cache embed, head;
    typename Recurrent::Cache gru;
    Matrix d_h, d_e;  ///< ∂L/∂h_t and ∂L/∂e_t of the last backward
  };

  /// @param input_size rows of x; @param hidden H (JaxMARL: 512 on SMAX); @param n_actions rows of Q.
  BasicRecurrentQNetwork(Index input_size, Index hidden, Index n_actions)
      : embed_({checked(input_size, "input_size"), checked(hidden, "hidden")}, nn::Activation::kRelu,
               nn::Activation::kRelu),
        gru_(hidden, hidden),
        head_({hidden, checked(n_actions, "n_actions")}) {}

  [[nodiscard]] Index num_parameters() const noexcept {
    return embed_.num_parameters() + gru_.num_parameters() + head_.num_parameters();
  }
  [[nodiscard]] Index input_size() const noexcept { return embed_.input_size(); }
  [[nodiscard]] Index hidden_size() const noexcept { return gru_.hidden_size(); }
  [[nodiscard]] Index n_actions() const noexcept { return head_.output_size(); }
  /// Multiply-adds of one step per sample (both dense layers and the GRU), for FLOP counts.
  [[nodiscard]] Index multiply_adds() const noexcept {
    return embed_.multiply_adds() + gru_.multiply_adds() + head_.multiply_adds();
  }
  /// Multiply-adds of one backward step per sample without the input gradient: the head's
  /// weight and input gradients, the GRU's backward with ∂L/∂e, the embedding's weight gradient.
  [[nodiscard]] Index backward_multiply_adds() const noexcept {
    return 2 * head_.multiply_adds() + gru_.backward_multiply_adds(true) + embed_.multiply_adds();
  }

  void init(Eigen::Ref<Vector> theta, Rng& rng) const {
    check_theta(theta, "init");
    embed_.init_orthogonal(theta.segment(0, embed_.num_parameters()), rng, T(1), T(1));
    gru_.init(theta.segment(embed_.num_parameters(), gru_.num_parameters()), rng);
    head_.init_orthogonal(theta.segment(embed_.num_parameters() + gru_.num_parameters(), head_.num_parameters()), rng,
                          T(1), T(1));
  }

  /// Q of every step of the window: n_actions × T·B (held in `cache`), from state h0 (H × B),
  /// zeroing sequence b's state before step t where `resets(b, t)`.
  const Matrix& forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& x,
                        const Eigen::Ref<const Matrix>& h0, const Eigen::Ref<const FlagMatrix>& resets,
                        Cache& cache) const {
    check_theta(theta, "forward");
    const Matrix& e = embed_.forward(part_e(theta), x, cache.embed);
    const Matrix& h = gru_.forward(part_g(theta), e, h0, resets, cache.gru);
    return head_.forward(part_q(theta), h, cache.head);
  }
  /// The same with no resets inside the window (every sequence starts at h0).
  const Matrix& forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& x,
                        const Eigen::Ref<const Matrix>& h0, Cache& cache) const {
    check_theta(theta, "forward");
    const Matrix& e = embed_.forward(part_e(theta), x, cache.embed);
    const Matrix& h = gru_.forward(part_g(theta), e, h0, cache.gru);
    return head_.forward(part_q(theta), h, cache.head);
  }

  /// h_T of the last forward (H × B), a view into `cache`.
  [[nodiscard]] auto final_state(const Cache& cache) const { return gru_.final_state(cache.gru); }

  /// Adds ∂L/∂θ to `dtheta` for dq = ∂L/∂Q (n_actions × T·B) of the last forward window.
  void backward(const Eigen::Ref<const Vector>& theta, Cache& cache, const Eigen::Ref<const Matrix>& dq,
                Eigen::Ref<Vector> dtheta) const {
    check_theta(theta, "backward");
    check_shape(dtheta, num_parameters(), 1, "remarl::RecurrentQNetwork::backward", "dtheta", "num_parameters() x 1");
    head_.backward(part_q(theta), cache.head, dq, part_q(dtheta), &cache.d_h);
    gru_.backward(part_g(theta), cache.gru, cache.d_h, part_g(dtheta), &cache.d_e, nullptr);
    embed_.backward(part_e(theta), cache.embed, cache.d_e, part_e(dtheta), nullptr);
  }

  /// One step for acting: Q (n_actions × B) for inputs x (input_size × B) from state `h`
  /// (H × B), which is replaced by the new state.
  const Matrix& step(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& x, Matrix& h,
                     Cache& cache) const {
    const Matrix& q = forward(theta, x, h, cache);
    h = final_state(cache);
    return q;
  }

 private:
  static Index checked(Index v, const char* name) {
    REMARL_CHECK(v >= 1, "remarl::RecurrentQNetwork: ", name, " is ", v, ", expected >= 1");
    return v;
  }
  void check_theta(const Eigen::Ref<const Vector>& theta, const char* where) const {
    REMARL_CHECK(theta.size() == num_parameters(), "remarl::RecurrentQNetwork::", where, ": theta has ",
                 theta.size(), " entries, expected num_parameters() = ", num_parameters());
  }
  template <class V>
  auto part_e(V&& t) const {
    return t.segment(0, embed_.num_parameters());
  }
  template <class V>
  auto part_g(V&& t) const {
    return t.segment(embed_.num_parameters(), gru_.num_parameters());
  }
  template <class V>
  auto part_q(V&& t) const {
    return t.segment(embed_.num_parameters() + gru_.num_parameters(), head_.num_parameters());
  }

  Dense embed_;
  Recurrent gru_;
  Dense head_;
};

using RecurrentQNetwork = BasicRecurrentQNetwork<Scalar>;

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_RECURRENT_Q_NETWORK_HPP
