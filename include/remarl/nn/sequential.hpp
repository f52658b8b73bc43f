// remarl/nn/sequential.hpp — networks composed from layers (Dense, ReLU, tanh, GRU, any Network), backward derived.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_SEQUENTIAL_HPP
#define REMARL_NN_SEQUENTIAL_HPP

#include <Eigen/Core>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <limits>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "remarl/concepts/network.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/activation.hpp"
#include "remarl/nn/gru.hpp"
#include "remarl/nn/mlp.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// The layers a `BasicSequential` composes (docs/nn.md#sequential). Sizes are runtime values; the
/// sequence of layer kinds is the type.
namespace layers {
/// A fully connected layer `z = W a + b` with `size` outputs. `gain` is its orthogonal init
/// gain; NaN (the default) takes √2, or the network's `output_gain` for the last layer.
struct Dense {
  Index size = 0;
  double gain = std::numeric_limits<double>::quiet_NaN();
};
/// Element-wise activations; each follows a Dense layer (a Dense without one is linear).
struct Relu {};
struct Tanh {};
/// A GRU (nn::Gru) with `hidden` units; a network holding one is a SequenceNetwork (at most one).
struct Gru {
  Index hidden = 0;
};
}  // namespace layers

namespace detail {

template <class L>
inline constexpr bool kIsDense = std::is_same_v<L, layers::Dense>;
template <class L>
inline constexpr bool kIsActivation = std::is_same_v<L, layers::Relu> || std::is_same_v<L, layers::Tanh>;
template <class L>
inline constexpr bool kIsGruLayer = std::is_same_v<L, layers::Gru>;

/// A module in a sequence: the Network contract (concepts/network.hpp) over scalar T.
template <class M, class T>
concept NetworkOver = std::copy_constructible<M> && HasNetworkSizes<M> &&
    requires(const M& m, Eigen::Ref<Eigen::Matrix<T, Eigen::Dynamic, 1>> theta,
             Eigen::Ref<const Eigen::Matrix<T, Eigen::Dynamic, 1>> ctheta,
             const Eigen::Ref<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>>& x, typename M::Cache& cache,
             Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>* dx, Rng& rng, T gain) {
      requires std::default_initializable<typename M::Cache>;
      m.init(theta, rng, gain);
      { m.forward(ctheta, x, cache) } -> std::convertible_to<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>&>;
      m.backward(ctheta, cache, x, theta, dx);
    };

template <class L, class T>
inline constexpr bool kIsModule = !kIsDense<L> && !kIsActivation<L> && !kIsGruLayer<L> && NetworkOver<L, T>;

template <class L, class T>
struct ModuleCache {
  using type = std::tuple<>;
};
template <class L, class T>
  requires kIsModule<L, T>
struct ModuleCache<L, T> {
  using type = typename L::Cache;
};

/// Checks the sequence of layer kinds at compile time; true when it is well formed (the first
/// failing rule is the one static_assert the compiler reports).
template <class T, class... Ls>
consteval bool check_layer_sequence() {
  constexpr std::size_t n = sizeof...(Ls);
  static_assert(n >= 1, "remarl::nn::Sequential: give at least one layer");
  constexpr bool known[] = {(kIsDense<Ls> || kIsActivation<Ls> || kIsGruLayer<Ls> || kIsModule<Ls, T>)...};
  constexpr bool act[] = {kIsActivation<Ls>...};
  constexpr bool dense[] = {kIsDense<Ls>...};
  constexpr std::size_t grus = (std::size_t{0} + ... + (kIsGruLayer<Ls> ? 1 : 0));
  constexpr bool all_known = [&] {
    for (bool k : known)
      if (!k) return false;
    return true;
  }();
  static_assert(all_known,
                "remarl::nn::Sequential: every layer must be nn::layers::Dense, Relu, Tanh, Gru, or a network "
                "over the same scalar modelling remarl::Network (concepts/network.hpp)");
  constexpr bool acts_follow_dense = [&] {
    for (std::size_t i = 0; i < n; ++i)
      if (act[i] && (i == 0 || !dense[i - 1])) return false;
    return true;
  }();
  static_assert(acts_follow_dense,
                "remarl::nn::Sequential: an activation (layers::Relu, layers::Tanh) must directly follow a "
                "layers::Dense");
  static_assert(grus <= 1, "remarl::nn::Sequential: at most one layers::Gru");
  return all_known && acts_follow_dense && grus <= 1;
}

}  // namespace detail

/// A network composed from layers, a pure function of one flat θ (the caller owns θ) whose
/// backward is derived from its layers' (docs/nn.md#sequential):
/// @code
///   nn::Sequential<layers::Dense, layers::Relu, layers::Dense, layers::Tanh, layers::Dense>
///       net(obs_dim, {64}, {}, {64}, {}, {n_actions});          // or nn::sequential(obs_dim, ...)
/// @endcode
/// Without a Gru layer it models `Network` (forward(θ, x, cache), backward(θ, cache, dy, dθ, dx),
/// init(θ, rng, output_gain)); with one it models `SequenceNetwork` (forward(θ, x, h0, resets,
/// cache): the layers before the GRU map every column of the window, the GRU runs through time,
/// the layers after it map its states).
///
/// **Execution.** Runs of Dense layers (with their activations) run as `nn::BasicMlp` segments —
/// one Mlp for a run whose hidden activations agree (the last layer's may differ), so a
/// composition of nn::Mlp's shape runs nn::Mlp's kernels (column blocks through all layers,
/// fused bias and ReLU) and costs what it costs. A GRU runs as nn::BasicGru, a Network module as
/// itself. Between stages the forward hands over the previous stage's output by reference, and
/// the backward keeps one ∂L/∂output buffer per stage boundary in the Cache.
///
/// **Layout of θ:** stage by stage in layer order; a Dense layer is W (out × in, column-major)
/// then b, as nn::Mlp (so a Dense-only composition has Mlp's layout); a GRU has nn::Gru's
/// layout; a module its own.
///
/// **Init** (init(θ, rng, output_gain)): in layer order, orthogonal with each Dense's gain
/// (default √2; the last layer, if Dense, `output_gain`; the same draws as nn::Mlp::init, so an
/// Mlp-shaped composition starts at Mlp's θ), the GRU nn::Gru::init, a module its
/// `init(θ, rng, g)` with g = output_gain if it is the last layer, else √2. init(θ, rng) uses
/// output_gain 1.
/// @tparam T float (training) or double (gradient checks; modules must then be double too).
template <class T, class... Layers>
class BasicSequential {
  static_assert(detail::check_layer_sequence<T, Layers...>());

 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using DenseSegment = BasicMlp<T>;
  using Recurrent = BasicGru<T>;
  /// Whether a Gru layer makes this a SequenceNetwork.
  static constexpr bool kRecurrent = (detail::kIsGruLayer<Layers> || ...);

  /// Activations of the last forward and the backward's buffers (reused; allocation only on a
  /// change of batch shape).
  struct Cache {
    std::vector<typename DenseSegment::Cache> dense;  ///< one per Dense segment
    typename Recurrent::Cache gru;             ///< the GRU's (unused without one)
    std::tuple<typename detail::ModuleCache<Layers, T>::type...> modules;
    std::vector<Matrix> grad;  ///< grad[s] = ∂L/∂(output of stage s), s < last stage
    const Matrix* out = nullptr;  ///< output of the last forward
  };

  /// @param input_size rows of x; @param layers the layers in order.
  explicit BasicSequential(Index input_size, Layers... layers) : layers_(std::move(layers)...) {
    REMARL_CHECK(input_size >= 1, "remarl::nn::Sequential: input_size = ", input_size, ", expected >= 1");
    input_ = input_size;
    build();
  }

  [[nodiscard]] Index num_parameters() const noexcept { return stages_.empty() ? 0 : stages_.back().end(); }
  [[nodiscard]] Index input_size() const noexcept { return input_; }
  [[nodiscard]] Index output_size() const noexcept { return stages_.back().out; }
  /// Rows of h0 (the GRU's hidden size); SequenceNetwork only.
  [[nodiscard]] Index hidden_size() const noexcept
    requires kRecurrent
  {
    return gru_.front().hidden_size();
  }
  /// The layers as given.
  [[nodiscard]] const std::tuple<Layers...>& layers() const noexcept { return layers_; }
  /// The Dense segments in order (each an nn::BasicMlp over its block of θ).
  [[nodiscard]] const std::vector<DenseSegment>& dense_segments() const noexcept { return dense_; }
  /// Number of stages (Dense segments, the GRU, modules) and the offset of stage s's block in θ.
  [[nodiscard]] Index num_stages() const noexcept { return static_cast<Index>(stages_.size()); }
  [[nodiscard]] Index stage_offset(Index s) const { return stages_.at(static_cast<std::size_t>(s)).offset; }

  /// Columns per fused block of the Dense segments (nn::Mlp's batch_block; the PPO learner reads it).
  [[nodiscard]] Index batch_block() const noexcept { return block_; }
  void set_batch_block(Index block) {
    REMARL_CHECK(block >= 0, "remarl::nn::Sequential::set_batch_block: block = ", block, ", expected >= 0");
    block_ = block;
    for (auto& d : dense_) d.set_batch_block(block);
  }

  /// Multiply-adds of one forward per sample (and step), for FLOP counts (nn/flops.hpp).
  [[nodiscard]] Index multiply_adds() const noexcept
    requires((!detail::kIsModule<Layers, T> || requires(const Layers& l) { l.multiply_adds(); }) && ...)
  {
    Index n = 0;
    for (const Stage& s : stages_) n += stage_macs(s, false);
    return n;
  }
  /// Multiply-adds of one backward per sample: weight and input gradients of every stage, without
  /// the first stage's input gradient (as nn::Mlp's and nn::DenseGruDense's counts).
  [[nodiscard]] Index backward_multiply_adds() const noexcept
    requires((!detail::kIsModule<Layers, T> || requires(const Layers& l) { l.multiply_adds(); }) && ...)
  {
    Index n = 0;
    for (const Stage& s : stages_) n += stage_macs(s, true);
    return n;
  }

  void init(Eigen::Ref<Vector> theta, Rng& rng, Scalar output_gain) const {
    check_theta(theta, "init");
    for (std::size_t si = 0; si < stages_.size(); ++si) {
      const Stage& s = stages_[si];
      const bool last = si + 1 == stages_.size();
      auto part = theta.segment(s.offset, s.params);
      switch (s.kind) {
        case Kind::kDense: {
          const DenseSegment& d = dense_[s.index];
          for (Index l = 0; l < d.num_layers(); ++l) {
            double g = gains_[s.index][static_cast<std::size_t>(l)];
            if (std::isnan(g)) {
              g = last && l + 1 == d.num_layers() ? static_cast<double>(output_gain)
                                                  : static_cast<double>(std::sqrt(Scalar(2)));
            }
            // Through T, as nn::Mlp's init_orthogonal takes its gains (the same θ for the same gains).
            detail::fill_orthogonal(d.weight(l, Eigen::Ref<Vector>(part)), rng, static_cast<double>(static_cast<T>(g)));
            d.bias(l, Eigen::Ref<Vector>(part)).setZero();
          }
          break;
        }
        case Kind::kGru: gru_.front().init(part, rng); break;
        case Kind::kModule:
          with_module(s.index, [&](const auto& m) { m.init(part, rng, last ? output_gain : std::sqrt(Scalar(2))); });
          break;
      }
    }
  }
  void init(Eigen::Ref<Vector> theta, Rng& rng) const { init(theta, rng, Scalar(1)); }

  /// Network: y = f(θ, x) (output_size × batch), held in `cache` until its next forward.
  const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x, Cache& cache) const
    requires(!kRecurrent)
  {
    return run_forward(theta, x, nullptr, nullptr, cache);
  }
  /// SequenceNetwork: y of every step of the window (output_size × T·B) from state h0 (H × B),
  /// zeroing sequence b's GRU state before step t where resets(b, t).
  const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x,
                        const Eigen::Ref<const Matrix>& h0, const Eigen::Ref<const FlagMatrix>& resets,
                        Cache& cache) const
    requires kRecurrent
  {
    return run_forward(theta, x, &h0, &resets, cache);
  }
  /// The same with no resets inside the window.
  const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x,
                        const Eigen::Ref<const Matrix>& h0, Cache& cache) const
    requires kRecurrent
  {
    return run_forward(theta, x, &h0, nullptr, cache);
  }
  /// The GRU's h_T of the last forward (H × B), a view into `cache`.
  [[nodiscard]] auto final_state(const Cache& cache) const
    requires kRecurrent
  {
    return gru_.front().final_state(cache.gru);
  }

  /// Network: adds ∂L/∂θ to dθ for dy = ∂L/∂y of the last forward; writes ∂L/∂x to *dx unless null.
  void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, Matrix* dx = nullptr) const
    requires(!kRecurrent)
  {
    run_backward(theta, cache, dy, dtheta, dx, nullptr);
  }
  /// SequenceNetwork: the same through time; also writes ∂L/∂h0 to *dh0 unless null.
  void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, Matrix* dx = nullptr, Matrix* dh0 = nullptr) const
    requires kRecurrent
  {
    run_backward(theta, cache, dy, dtheta, dx, dh0);
  }

 private:
  enum class Kind { kDense, kGru, kModule };
  struct Stage {
    Kind kind;
    std::size_t index;  ///< into dense_ (kDense) or the layer tuple (kModule)
    Index offset, params, in, out;
    [[nodiscard]] Index end() const noexcept { return offset + params; }
  };
  struct PendingDense {
    Index size;
    Activation act;
    double gain;
  };

  void build() {
    std::vector<PendingDense> run;
    Index width = input_;
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (add_layer<I>(std::get<I>(layers_), run, width), ...);
    }(std::index_sequence_for<Layers...>{});
    flush(run, width);
    block_ = dense_.empty() ? 0 : dense_.front().batch_block();
  }

  template <std::size_t I, class L>
  void add_layer(const L& layer, std::vector<PendingDense>& run, Index& width) {
    if constexpr (detail::kIsDense<L>) {
      REMARL_CHECK(layer.size >= 1, "remarl::nn::Sequential: layer ", I, " (Dense) has size ", layer.size,
                   ", expected >= 1");
      run.push_back({layer.size, Activation::kIdentity, layer.gain});
    } else if constexpr (std::is_same_v<L, layers::Relu>) {
      run.back().act = Activation::kRelu;
    } else if constexpr (std::is_same_v<L, layers::Tanh>) {
      run.back().act = Activation::kTanh;
    } else if constexpr (detail::kIsGruLayer<L>) {
      flush(run, width);
      REMARL_CHECK(layer.hidden >= 1, "remarl::nn::Sequential: layer ", I, " (Gru) has hidden ", layer.hidden,
                   ", expected >= 1");
      gru_.emplace_back(width, layer.hidden);
      push_stage(Kind::kGru, 0, gru_.front().num_parameters(), width, layer.hidden);
      width = layer.hidden;
    } else {
      flush(run, width);
      REMARL_CHECK(layer.input_size() == width, "remarl::nn::Sequential: layer ", I, " (a network) takes ",
                   layer.input_size(), " inputs, but the layers before it give ", width);
      push_stage(Kind::kModule, I, layer.num_parameters(), width, layer.output_size());
      width = layer.output_size();
    }
  }

  /// Turns a run of Dense layers into Mlp segments: a segment grows while the layer before the
  /// new one has the segment's hidden activation.
  void flush(std::vector<PendingDense>& run, Index& width) {
    std::size_t i = 0;
    while (i < run.size()) {
      std::vector<Index> sizes{width, run[i].size};
      std::vector<double> gains{run[i].gain};
      const Activation hidden = run[i].act;
      std::size_t j = i + 1;
      for (; j < run.size() && run[j - 1].act == hidden; ++j) {
        sizes.push_back(run[j].size);
        gains.push_back(run[j].gain);
      }
      dense_.emplace_back(sizes, hidden, run[j - 1].act);
      gains_.push_back(std::move(gains));
      push_stage(Kind::kDense, dense_.size() - 1, dense_.back().num_parameters(), width, sizes.back());
      width = sizes.back();
      i = j;
    }
    run.clear();
  }

  void push_stage(Kind kind, std::size_t index, Index params, Index in, Index out) {
    const Index offset = stages_.empty() ? 0 : stages_.back().end();
    stages_.push_back({kind, index, offset, params, in, out});
  }

  /// Calls f(layer) for the module at tuple index `index`.
  template <class F>
  void with_module(std::size_t index, F&& f) const {
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (
          [&] {
            using L = std::tuple_element_t<I, std::tuple<Layers...>>;
            if constexpr (detail::kIsModule<L, T>) {
              if (I == index) f(std::get<I>(layers_));
            }
          }(),
          ...);
    }(std::index_sequence_for<Layers...>{});
  }
  /// Calls f(layer, its cache) for the module at tuple index `index`.
  template <class F>
  void with_module_cache(std::size_t index, Cache& cache, F&& f) const {
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (
          [&] {
            using L = std::tuple_element_t<I, std::tuple<Layers...>>;
            if constexpr (detail::kIsModule<L, T>) {
              if (I == index) f(std::get<I>(layers_), std::get<I>(cache.modules));
            }
          }(),
          ...);
    }(std::index_sequence_for<Layers...>{});
  }

  [[nodiscard]] Index stage_macs(const Stage& s, bool backward) const {
    const bool first = &s == &stages_.front();
    Index fwd = 0;
    switch (s.kind) {
      case Kind::kDense: {
        fwd = dense_[s.index].multiply_adds();
        if (!backward) return fwd;
        const auto& sz = dense_[s.index].layer_sizes();
        return 2 * fwd - (first ? sz[0] * sz[1] : 0);
      }
      case Kind::kGru:
        return backward ? gru_.front().backward_multiply_adds(!first) : gru_.front().multiply_adds();
      case Kind::kModule:
        with_module(s.index, [&](const auto& m) {
          if constexpr (requires { m.multiply_adds(); }) fwd = static_cast<Index>(m.multiply_adds());
        });
        return backward ? (first ? 1 : 2) * fwd : fwd;
    }
    return 0;
  }

  void check_theta(const Eigen::Ref<const Vector>& theta, const char* where) const {
    REMARL_CHECK(theta.size() == num_parameters(), "remarl::nn::Sequential::", where, ": theta has shape ",
                 theta.size(), " x 1, expected ", num_parameters(), " x 1 (num_parameters() of this network)");
  }

  const Matrix& run_forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& x,
                            const Eigen::Ref<const Matrix>* h0, const Eigen::Ref<const FlagMatrix>* resets,
                            Cache& cache) const {
    check_theta(theta, "forward");
    check_shape(x, input_size(), -1, "remarl::nn::Sequential::forward", "input x", "rows = the network's input size");
    if (cache.dense.size() != dense_.size()) cache.dense.resize(dense_.size());
    if (cache.grad.size() + 1 != stages_.size()) cache.grad.resize(stages_.size() - 1);
    cache.out = nullptr;
    const Matrix* prev = nullptr;
    for (const Stage& s : stages_) {
      const Eigen::Ref<const Matrix> in = prev == nullptr ? x : Eigen::Ref<const Matrix>(*prev);
      const auto part = theta.segment(s.offset, s.params);
      switch (s.kind) {
        case Kind::kDense: prev = &dense_[s.index].forward(part, in, cache.dense[s.index]); break;
        case Kind::kGru:
          prev = resets != nullptr ? &gru_.front().forward(part, in, *h0, *resets, cache.gru)
                                   : &gru_.front().forward(part, in, *h0, cache.gru);
          break;
        case Kind::kModule:
          with_module_cache(s.index, cache, [&](const auto& m, auto& c) { prev = &m.forward(part, in, c); });
          break;
      }
    }
    cache.out = prev;
    return *prev;
  }

  void run_backward(const Eigen::Ref<const Vector>& theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                    Eigen::Ref<Vector> dtheta, Matrix* dx, Matrix* dh0) const {
    check_theta(theta, "backward");
    REMARL_CHECK(cache.out != nullptr && cache.dense.size() == dense_.size() && cache.grad.size() + 1 == stages_.size(),
                 "remarl::nn::Sequential::backward: the cache holds no forward pass of this network. Call forward "
                 "first");
    check_shape(dtheta, num_parameters(), 1, "remarl::nn::Sequential::backward", "dtheta", "num_parameters() x 1");
    check_shape(dy, output_size(), cache.out->cols(), "remarl::nn::Sequential::backward", "dy",
                "output_size x batch of the last forward");
    for (std::size_t si = stages_.size(); si-- > 0;) {
      const Stage& s = stages_[si];
      const Eigen::Ref<const Matrix> g = si + 1 == stages_.size() ? dy : Eigen::Ref<const Matrix>(cache.grad[si]);
      Matrix* d_in = si == 0 ? dx : &cache.grad[si - 1];
      const auto part = theta.segment(s.offset, s.params);
      auto dpart = dtheta.segment(s.offset, s.params);
      switch (s.kind) {
        case Kind::kDense: dense_[s.index].backward(part, cache.dense[s.index], g, dpart, d_in); break;
        case Kind::kGru: gru_.front().backward(part, cache.gru, g, dpart, d_in, dh0); break;
        case Kind::kModule:
          with_module_cache(s.index, cache, [&](const auto& m, auto& c) { m.backward(part, c, g, dpart, d_in); });
          break;
      }
    }
  }

  std::tuple<Layers...> layers_;
  Index input_ = 0;
  Index block_ = 0;
  std::vector<Stage> stages_;
  std::vector<DenseSegment> dense_;
  std::vector<std::vector<double>> gains_;  ///< per Dense segment, per layer (NaN = default)
  std::vector<Recurrent> gru_;              ///< empty or one
};

/// The float composition used for training: `nn::Sequential<layers::Dense, layers::Tanh, ...>`.
template <class... Layers>
using Sequential = BasicSequential<Scalar, Layers...>;

/// `sequential(input_size, layers...)` deduces the layer types:
/// `auto net = nn::sequential(obs_dim, layers::Dense{64}, layers::Tanh{}, layers::Dense{n});`
/// (`sequential<double>(...)` for the double twin of a gradient check).
template <class T = Scalar, class... Layers>
[[nodiscard]] BasicSequential<T, std::decay_t<Layers>...> sequential(Index input_size, Layers&&... layers) {
  return BasicSequential<T, std::decay_t<Layers>...>(input_size, std::forward<Layers>(layers)...);
}

static_assert(Network<Sequential<layers::Dense, layers::Tanh, layers::Dense>>,
              "remarl::nn::Sequential without a Gru must model remarl::Network (concepts/network.hpp)");
static_assert(SequenceNetwork<Sequential<layers::Dense, layers::Relu, layers::Gru, layers::Dense>>,
              "remarl::nn::Sequential with a Gru must model remarl::SequenceNetwork (concepts/sequence_network.hpp)");

}  // namespace remarl::nn

#endif  // REMARL_NN_SEQUENTIAL_HPP
