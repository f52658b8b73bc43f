// remarl/nn/dense_gru_dense.hpp — JaxMARL's recurrent agent layout (Dense-ReLU → GRU → Dense head) over flat θ.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_DENSE_GRU_DENSE_HPP
#define REMARL_NN_DENSE_GRU_DENSE_HPP

#include <cmath>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/gru.hpp"
#include "remarl/nn/mlp.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// Initial gains of a BasicDenseGruDense (orthogonal init, zero biases).
struct DenseGruDenseGains {
  double embed = 1.0;        ///< the input layer (Dense-ReLU before the GRU)
  double head_hidden = 1.0;  ///< the head's hidden layers (Dense-ReLU after the GRU), if any
  double output = 1.0;       ///< the head's output layer
};

/// The recurrent agent network of JaxMARL's baselines, for input x_t and state h:
/// @code
///   e_t = ReLU(W_e x_t + b_e)                   (input_size → H)
///   h_t = GRU(e_t, h_{t-1})                     (nn::Gru, H → H; reset to 0 where an episode starts)
///   y_t = head(h_t)                             (Mlp {H, head_hidden..., output_size}, ReLU between)
/// @endcode
/// a pure function of one flat θ = [θ_e ; θ_gru ; θ_head] (the caller owns θ). The Q-learning
/// agent (`RNNQNetwork`, algorithms/recurrent_q_network.hpp) has no head hidden layer and gains
/// 1; the recurrent PPO actor (`ActorRNN`) has one head hidden layer of H and gains √2, 2, 0.01
/// (`ppo_actor`). Models SequenceNetwork (concepts/sequence_network.hpp): `forward` runs a window
/// of T steps for B sequences (x: input_size × T·B, step t in columns [t·B, (t+1)·B), as
/// nn::Gru), `backward` back-propagates ∂L/∂y of every step through time into dθ (and ∂L/∂x,
/// ∂L/∂h0 on request), `step` advances one step from a given state for acting.
/// **Cost** per sample and step (multiply-adds): forward `multiply_adds()` (both dense parts and
/// the GRU), backward `backward_multiply_adds()` (weight gradients of all three parts, input
/// gradients of the head and the GRU; not the first layer's input gradient).
/// @tparam T float for training, double for gradient checks.
template <class T = Scalar>
class BasicDenseGruDense {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Dense = BasicMlp<T>;
  using Recurrent = BasicGru<T>;

  struct Cache {
    typename Dense::Cache embed, head;
    typename Recurrent::Cache gru;
    Matrix d_h, d_e;  ///< ∂L/∂h_t and ∂L/∂e_t of the last backward
  };

  /// @param input_size rows of x; @param hidden H (the embedding and the GRU state);
  /// @param head_hidden the head's hidden layer sizes (empty: one linear layer H → output);
  /// @param output_size rows of y; @param gains the orthogonal init's gains.
  BasicDenseGruDense(Index input_size, Index hidden, std::vector<Index> head_hidden, Index output_size,
                     DenseGruDenseGains gains = {})
      : embed_({checked(input_size, "input_size"), checked(hidden, "hidden")}, Activation::kRelu, Activation::kRelu),
        gru_(hidden, hidden),
        head_(head_sizes(hidden, std::move(head_hidden), checked(output_size, "output_size"))),
        gains_(gains) {}

  /// JaxMARL's recurrent PPO actor (ActorRNN): Dense(H)-ReLU → GRU(H) → Dense(H)-ReLU → Dense(out),
  /// orthogonal gains √2, 2, 0.01 (specs: "orthogonal √2 on the input layer, 2 after the GRU,
  /// 0.01 on the policy output").
  static BasicDenseGruDense ppo_actor(Index input_size, Index hidden, Index output_size) {
    return BasicDenseGruDense(input_size, hidden, {hidden}, output_size,
                              {.embed = std::sqrt(2.0), .head_hidden = 2.0, .output = 0.01});
  }

  [[nodiscard]] Index num_parameters() const noexcept {
    return embed_.num_parameters() + gru_.num_parameters() + head_.num_parameters();
  }
  [[nodiscard]] Index input_size() const noexcept { return embed_.input_size(); }
  [[nodiscard]] Index hidden_size() const noexcept { return gru_.hidden_size(); }
  [[nodiscard]] Index output_size() const noexcept { return head_.output_size(); }
  [[nodiscard]] const DenseGruDenseGains& gains() const noexcept { return gains_; }
  [[nodiscard]] const Dense& embedding() const noexcept { return embed_; }
  [[nodiscard]] const Recurrent& gru() const noexcept { return gru_; }
  [[nodiscard]] const Dense& head() const noexcept { return head_; }
  /// Multiply-adds of one step per sample (both dense parts and the GRU), for FLOP counts.
  [[nodiscard]] Index multiply_adds() const noexcept {
    return embed_.multiply_adds() + gru_.multiply_adds() + head_.multiply_adds();
  }
  /// Multiply-adds of one backward step per sample without the input gradient: the head's
  /// weight and input gradients (its first layer's input gradient is ∂L/∂h), the GRU's backward
  /// with ∂L/∂e, the embedding's weight gradient.
  [[nodiscard]] Index backward_multiply_adds() const noexcept {
    return 2 * head_.multiply_adds() + gru_.backward_multiply_adds(true) + embed_.multiply_adds();
  }

  /// Orthogonal init with `gains()`, zero biases; draws: embedding, GRU (nn::Gru::init), head.
  void init(Eigen::Ref<Vector> theta, Rng& rng) const {
    check_theta(theta, "init");
    embed_.init_orthogonal(part_e(theta), rng, T(gains_.embed), T(gains_.embed));
    gru_.init(part_g(theta), rng);
    head_.init_orthogonal(part_q(theta), rng, T(gains_.head_hidden), T(gains_.output));
  }

  /// y of every step of the window: output_size × T·B (held in `cache`), from state h0 (H × B),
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
  /// Every step's GRU state h_1..h_T of the last forward (H × T·B), a view into `cache`.
  [[nodiscard]] const Matrix& states(const Cache& cache) const { return cache.gru.h; }

  /// Adds ∂L/∂θ to `dtheta` for dy = ∂L/∂y (output_size × T·B) of the last forward window;
  /// writes ∂L/∂x to `*dx` and ∂L/∂h0 to `*dh0` unless null.
  void backward(const Eigen::Ref<const Vector>& theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, Matrix* dx = nullptr, Matrix* dh0 = nullptr) const {
    check_theta(theta, "backward");
    check_shape(dtheta, num_parameters(), 1, "remarl::nn::DenseGruDense::backward", "dtheta",
                "num_parameters() x 1");
    head_.backward(part_q(theta), cache.head, dy, part_q(dtheta), &cache.d_h);
    gru_.backward(part_g(theta), cache.gru, cache.d_h, part_g(dtheta), &cache.d_e, dh0);
    embed_.backward(part_e(theta), cache.embed, cache.d_e, part_e(dtheta), dx);
  }

  /// One step for acting: y (output_size × B) for inputs x (input_size × B) from state `h`
  /// (H × B), which is replaced by the new state.
  const Matrix& step(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& x, Matrix& h,
                     Cache& cache) const {
    const Matrix& y = forward(theta, x, h, cache);
    h = final_state(cache);
    return y;
  }

 protected:
  static Index checked(Index v, const char* name) {
    REMARL_CHECK(v >= 1, "remarl::nn::DenseGruDense: ", name, " is ", v, ", expected >= 1");
    return v;
  }
  static std::vector<Index> head_sizes(Index hidden, std::vector<Index> head_hidden, Index out) {
    std::vector<Index> sizes{hidden};
    for (const Index h : head_hidden) sizes.push_back(checked(h, "a head hidden layer size"));
    sizes.push_back(out);
    return sizes;
  }
  void check_theta(const Eigen::Ref<const Vector>& theta, const char* where) const {
    REMARL_CHECK(theta.size() == num_parameters(), "remarl::nn::DenseGruDense::", where, ": theta has ",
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
  DenseGruDenseGains gains_;
};

/// The float network used for training.
using DenseGruDense = BasicDenseGruDense<Scalar>;

static_assert(SequenceNetwork<DenseGruDense>,
              "remarl::nn::DenseGruDense must model remarl::SequenceNetwork (concepts/sequence_network.hpp)");

}  // namespace remarl::nn

#endif  // REMARL_NN_DENSE_GRU_DENSE_HPP
