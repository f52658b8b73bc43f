// remarl/nn/mlp.hpp — multi-layer perceptron as a pure function of (flat parameters θ, input x).
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_MLP_HPP
#define REMARL_NN_MLP_HPP

#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <type_traits>
#include <utility>
#include <vector>

#include "remarl/concepts/network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/activation.hpp"
#include "remarl/nn/gemm.hpp"
#include "remarl/nn/grow_matrix.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// A fully connected network `x → f_out(W_L … f_h(W_1 x + b_1) … + b_L)` whose parameters are
/// ONE flat vector θ owned by the caller (Flax's `apply(params, x)` in C++).
///
/// The object holds only the architecture; `forward` is `const` and keeps the activations in an
/// explicit `Cache`, so one network can be evaluated at several θ (recursion levels, target
/// networks) without copies. Layers are `Eigen::Map` views into θ.
///
/// **Layout of θ** (docs/nn.md#layout): layer by layer, `W_l` (out_l × in_l, column-major) then
/// `b_l` (out_l), so `num_parameters() = Σ_l out_l·(in_l + 1)`; `weight(l, θ)` / `bias(l, θ)`
/// map them. **Batches** are `features × batch`, one column a sample.
///
/// **Errors**: a wrong θ size, input row count or `dy` shape raises `remarl::Error` naming both
/// shapes (in every build type, one check per call). A non-finite input raises too (one
/// vectorised pass per forward): it is bad data, not divergence. θ is not checked:
/// diverged parameters give non-finite outputs, which the learner reports (`stats.finite`).
///
/// **Allocation**: none in `forward`/`backward` once a `Cache` has seen the batch size; the cache
/// resizes its buffers when the batch size changes (use one cache per batch size in hot loops).
///
/// @tparam T scalar type: `float` for training (`Mlp`), `double` for gradient checks.
template <class T>
class BasicMlp {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

  /// Per-layer activations of the last `forward` and the workspaces of `backward`.
  /// Reused across calls; the input copy and hidden activations keep the largest batch's
  /// storage (nn::GrowMatrix), the output is reallocated when the batch size changes.
  /// Treat the members as read-only; they are public for inspection in tests.
  struct Cache {
    /// act[0] = copy of the input, act[l+1] = output of layer l for every layer but the last
    std::vector<GrowMatrix<T>> act;
    Matrix out;                ///< output of the last layer (what forward returns)
    std::vector<GrowMatrix<T>> grad;  ///< grad[l] = ∂L/∂(pre-activation of layer l) of one column block
    Matrix dw_t;               ///< scratch for a transposed weight gradient (layers with out < in)
    Matrix out_t;              ///< scratch for a thin layer's transposed forward (block × out; rows only grow)
    Vector pack_a, pack_b;     ///< GEMM packing workspaces (see nn/gemm.hpp; only grow)
    Index batch = -1;          ///< batch size of the last forward (-1: none yet)
    Index sized_for = -1;      ///< batch size the buffers are sized for
    Index sized_block = -1;    ///< column block the GEMM workspaces are sized for
  };

  /// @param layer_sizes {input, hidden..., output}, at least two entries, all >= 1.
  /// @param hidden activation after every layer but the last; @param output after the last.
  explicit BasicMlp(std::vector<Index> layer_sizes, Activation hidden = Activation::kRelu,
                    Activation output = Activation::kIdentity)
      : sizes_(std::move(layer_sizes)), hidden_(hidden), output_(output) {
    REMARL_CHECK(sizes_.size() >= 2, "remarl::Mlp: layer_sizes has ", sizes_.size(),
                 " entries, expected at least 2 ({input, ..., output})");
    for (std::size_t i = 0; i < sizes_.size(); ++i)
      REMARL_CHECK(sizes_[i] >= 1, "remarl::Mlp: layer_sizes[", i, "] = ", sizes_[i],
                   ", expected >= 1");
    offsets_.reserve(sizes_.size());
    Index off = 0;
    for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) {
      offsets_.push_back(off);
      off += sizes_[l + 1] * (sizes_[l] + 1);
    }
    offsets_.push_back(off);
  }

  /// Length of the flat parameter vector θ.
  [[nodiscard]] Index num_parameters() const noexcept { return offsets_.back(); }
  [[nodiscard]] Index input_size() const noexcept { return sizes_.front(); }
  [[nodiscard]] Index output_size() const noexcept { return sizes_.back(); }
  /// Number of Linear layers (= layer_sizes.size() - 1).
  [[nodiscard]] Index num_layers() const noexcept { return static_cast<Index>(sizes_.size()) - 1; }
  [[nodiscard]] const std::vector<Index>& layer_sizes() const noexcept { return sizes_; }
  [[nodiscard]] Activation hidden_activation() const noexcept { return hidden_; }
  [[nodiscard]] Activation output_activation() const noexcept { return output_; }
  /// Multiply-adds of one forward pass per sample (Σ_l in_l·out_l), for FLOP counts.
  [[nodiscard]] Index multiply_adds() const noexcept {
    Index n = 0;
    for (Index l = 0; l < num_layers(); ++l) n += in(l) * out(l);
    return n;
  }

  /// y = net(θ, x). @param x input_size × batch (any column block binds without a copy).
  /// @return output_size × batch, held in `cache` until its next forward.
  const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x,
                        Cache& cache) const {
    check_theta(theta, "forward");
    check_shape(x, input_size(), -1, "remarl::Mlp::forward", "input x",
                "rows = the network's input size");
    const Index batch = x.cols();
    prepare(cache, batch);
    cache.batch = -1;  // invalid until this forward completes
    // Column blocks of `block` samples go through all layers in turn, so a block's activations
    // are still in cache for the next layer (docs/nn.md#gemm-layout).
    const Index block = block_for(batch);
    for (Index c0 = 0; c0 < batch; c0 += block) {
      const Index nc = std::min(block, batch - c0);
      auto x0 = act_cols(cache, 0, c0, nc);
      x0 = x.middleCols(c0, nc);  // kept for layer 0's dW
      // Finite check on the freshly copied (cache-hot) block: Σ 0·x is 0 iff every x is finite
      // (inf·0 and NaN·0 are NaN), a vectorised sum instead of Eigen's scalar allFinite loop.
      if (!((x0.array() * Scalar(0)).sum() == Scalar(0))) [[unlikely]]
        check_finite(x, "remarl::Mlp::forward", "input x");
      for (Index l = 0; l < num_layers(); ++l) {
        auto a = act_cols(cache, l + 1, c0, nc);
        const Scalar* a_prev = act_data(cache, l) + c0 * in(l);
#if REMARL_NN_OWN_SGEMM
        if constexpr (std::is_same_v<Scalar, float>) {
          if (thin_forward(l, nc)) {
            // An 8-16-row layer (a policy head) fills only 8-16 of a tile's 32 rows and takes one
            // B broadcast per FMA; its transpose a_lᵀ = a_{l-1}ᵀ W_lᵀ puts the block's samples
            // on the kernel's rows (A = a_{l-1} read as row-major) and the outputs on its
            // columns, then the bias and activation go on the way back (docs/nn.md#gemm-kernel).
            detail::gemm_fused<Eigen::RowMajor, Eigen::RowMajor>(
                nc, out(l), in(l), a_prev, in(l), theta.data() + offsets_[l], out(l), cache.out_t.data(),
                cache.out_t.rows(), {.accumulate = false}, cache.pack_a.data(), cache.pack_a.size());
            a.noalias() = cache.out_t.topRows(nc).transpose();
            a.colwise() += bias(l, theta);
            detail::activate(a, activation(l));
            continue;
          }
          if (detail::uses_own_sgemm<float>(out(l)) && activation(l) != Activation::kTanh) {
            // a_l = f(W_l a_{l-1} + b_l) in one pass: bias and ReLU fused into the kernel's store.
            detail::gemm_fused<Eigen::ColMajor, Eigen::ColMajor>(
                out(l), nc, in(l), theta.data() + offsets_[l], out(l), a_prev, in(l), a.data(), out(l),
                {.accumulate = false, .bias = theta.data() + offsets_[l] + out(l) * in(l),
                 .relu = activation(l) == Activation::kRelu},
                cache.pack_a.data(), cache.pack_a.size());
            continue;
          }
        }
#endif
        if (out(l) == 1) {
          // A one-row layer (a value or Q head): a_l = f(w_lᵀ a_{l-1} + b_l) as one matrix-vector
          // product, which reads a_{l-1} once; a GEMM would first copy it into packed panels.
          using RowVector = Eigen::Matrix<Scalar, 1, Eigen::Dynamic>;
          const Eigen::Map<const RowVector> w(theta.data() + offsets_[l], in(l));
          Eigen::Map<RowVector> row(a.data(), nc);  // a 1-row block: contiguous
          row.noalias() = w * Eigen::Map<const Matrix>(a_prev, in(l), nc);
          row.array() += theta(offsets_[l] + in(l));
          detail::activate(a, activation(l));
          continue;
        }
        // a_l = f(W_l a_{l-1} + b_l): fill with the bias, accumulate the GEMM, activate in place.
        a.colwise() = bias(l, theta);
        gemm<Eigen::ColMajor, Eigen::ColMajor>(out(l), nc, in(l), theta.data() + offsets_[l], out(l), a_prev,
                                               in(l), a.data(), out(l), cache);
        detail::activate(a, activation(l));
      }
    }
    cache.batch = batch;
    return cache.out;
  }

  /// Back-propagates `dy` = ∂L/∂y through the last forward on `cache`.
  /// Adds ∂L/∂θ to `dtheta` (which the caller zeroes when it wants a fresh gradient) and, if
  /// `dx` is not null, writes ∂L/∂x (input_size × batch) to `*dx` (resized on shape change).
  /// The cache is left intact, so backward may be called again for another `dy`.
  void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, Matrix* dx = nullptr) const {
    check_shape(dtheta, num_parameters(), 1, "remarl::Mlp::backward", "dtheta",
                "num_parameters() x 1");
    backward_impl(theta, cache, dy, &dtheta, dx);
  }
  void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, std::nullptr_t) const {
    backward(theta, cache, dy, dtheta, static_cast<Matrix*>(nullptr));
  }
  /// The same with ∂L/∂x into a grow-only workspace (nn::GrowMatrix: no allocation for a batch
  /// no larger than an earlier one).
  void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, GrowMatrix<T>* dx) const {
    check_shape(dtheta, num_parameters(), 1, "remarl::Mlp::backward", "dtheta",
                "num_parameters() x 1");
    backward_impl(theta, cache, dy, &dtheta, dx);
  }

  /// Back-propagates `dy` through the last forward on `cache` for the input gradient alone:
  /// writes ∂L/∂x (input_size × batch) to `dx` and computes no parameter gradient (a critic's
  /// action gradient in a DDPG-style actor step costs one forward's FLOPs instead of two).
  void backward_input(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                      Matrix& dx) const {
    backward_impl(theta, cache, dy, nullptr, &dx);
  }
  void backward_input(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                      GrowMatrix<T>& dx) const {
    backward_impl(theta, cache, dy, nullptr, &dx);
  }

  /// Samples per column block in forward/backward (0 = the whole batch at once). The default,
  /// kDefaultBatchBlock, was measured best for 128-wide layers (docs/nn.md). Changing it changes
  /// the summation order of dθ (not its value beyond rounding).
  void set_batch_block(Index block) {
    REMARL_CHECK(block >= 0, "remarl::Mlp::set_batch_block: block = ", block, ", expected >= 0");
    block_ = block;
  }

 private:
  /// backward and backward_input: parameter gradients into `*dtheta` unless it is null.
  template <class Dx>
  void backward_impl(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                     Eigen::Ref<Vector>* dtheta, Dx* dx) const {
    check_theta(theta, "backward");
    REMARL_CHECK(holds_forward(cache),
                 "remarl::Mlp::backward: the cache holds no forward pass of this network. Call "
                 "forward(theta, x, cache) first");
    check_shape(dy, output_size(), cache.batch, "remarl::Mlp::backward", "dy",
                "output_size x batch of the last forward");
    const Index last = num_layers() - 1;
    const Index batch = cache.batch;
    if (dx != nullptr) dx->resize(input_size(), batch);
    const Index block = block_for(batch);
    for (Index c0 = 0; c0 < batch; c0 += block) {
      const Index nc = std::min(block, batch - c0);
      bool gated = false;  // grad[l] already holds ∂L/∂z_l (the ReLU mask was fused into the GEMM)
      for (Index l = last; l >= 0; --l) {
        // g_l = ∂L/∂z_l = (∂L/∂a_l) ⊙ f'(z_l), with ∂L/∂a_last = dy. An identity output layer
        // uses dy in place (no copy).
        const Scalar* g = nullptr;
        Index ldg = out(l);
        if (l == last && output_ == Activation::kIdentity) {
          g = dy.data() + c0 * dy.outerStride();
          ldg = dy.outerStride();
        } else {
          auto gl = cache.grad[l].view().leftCols(nc);  // block-sized workspace: stays in cache
          if (l == last) gl = dy.middleCols(c0, nc);
          const auto al = act_cols(cache, l + 1, c0, nc);
          if (!gated) detail::activation_backward(gl, al, activation(l));
          g = gl.data();
          gated = false;
        }
        const StridedMap gmap(g, out(l), nc, Eigen::OuterStride<>(ldg));
        if (dtheta != nullptr) accumulate(l, gmap, act_data(cache, l) + c0 * in(l), cache, *dtheta);
        // ∂L/∂a_{l-1} = W_lᵀ g_l (into the next layer's workspace, or dx for layer 0).
        if (l == 0 && dx == nullptr) continue;
        Eigen::Map<Matrix> t(l > 0 ? cache.grad[l - 1].data() : dx->data() + c0 * in(l), in(l), nc);
#if REMARL_NN_OWN_SGEMM
        if constexpr (std::is_same_v<Scalar, float>) {
          if (detail::uses_own_sgemm<float>(in(l))) {
            // Overwrites t (no zeroing); for a ReLU hidden layer also applies its mask, so the
            // next iteration's g_{l-1} = (W_lᵀ g_l) ⊙ [a_{l-1} > 0] needs no separate pass.
            const bool gate = l > 0 && hidden_ == Activation::kRelu;
            detail::gemm_fused<Eigen::RowMajor, Eigen::ColMajor>(
                in(l), nc, out(l), theta.data() + offsets_[l], out(l), g, ldg, t.data(), in(l),
                {.accumulate = false, .gate = gate ? act_data(cache, l) + c0 * in(l) : nullptr, .ldgate = in(l)},
                cache.pack_a.data(), cache.pack_a.size());
            gated = gate;
            continue;
          }
        }
#endif
        t.setZero();
        gemm<Eigen::RowMajor, Eigen::ColMajor>(in(l), nc, out(l), theta.data() + offsets_[l], out(l), g,
                                               ldg, t.data(), in(l), cache);
      }
    }
  }

 public:
  [[nodiscard]] Index batch_block() const noexcept { return block_; }
  static constexpr Index kDefaultBatchBlock = 512;

  /// The Network contract's init (concepts/network.hpp): orthogonal with hidden gain √2 and
  /// `output_gain` for the last layer, as PPO implementations initialise (init_orthogonal).
  void init(Eigen::Ref<Vector> theta, Rng& rng, Scalar output_gain) const {
    init_orthogonal(theta, rng, std::sqrt(Scalar(2)), output_gain);
  }

  /// Orthogonal init (Saxe et al. 2014), as PPO implementations use: each W_l is `gain` times a
  /// matrix with orthonormal rows or columns (W Wᵀ = gain² I if out <= in, else Wᵀ W = gain² I),
  /// `hidden_gain` for all but the last layer, `output_gain` for the last; biases are 0.
  void init_orthogonal(Eigen::Ref<Vector> theta, Rng& rng, Scalar hidden_gain = std::sqrt(Scalar(2)),
                       Scalar output_gain = Scalar(1)) const {
    check_shape(theta, num_parameters(), 1, "remarl::Mlp::init_orthogonal", "theta",
                "num_parameters() x 1");
    for (Index l = 0; l < num_layers(); ++l) {
      const Index rows = out(l), cols = in(l);
      const Index big = std::max(rows, cols), small = std::min(rows, cols);
      Eigen::MatrixXd a(big, small);
      for (Index j = 0; j < small; ++j)
        for (Index i = 0; i < big; ++i) a(i, j) = rng.normal();
      Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
      Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(big, small);
      // Sign fix (as torch.nn.init.orthogonal_): makes Q uniformly distributed (Haar).
      const auto r = qr.matrixQR().diagonal();
      for (Index j = 0; j < small; ++j)
        if (r(j) < 0) q.col(j) = -q.col(j);
      const double gain = static_cast<double>(l + 1 == num_layers() ? output_gain : hidden_gain);
      auto w = weight(l, theta);
      if (rows >= cols) w = (gain * q).template cast<Scalar>();
      else w = (gain * q.transpose()).template cast<Scalar>();
      bias(l, theta).setZero();
    }
  }

  /// PyTorch's default Linear init: W and b ~ U(-gain/√fan_in, gain/√fan_in).
  void init_uniform(Eigen::Ref<Vector> theta, Rng& rng, Scalar gain = Scalar(1)) const {
    check_shape(theta, num_parameters(), 1, "remarl::Mlp::init_uniform", "theta",
                "num_parameters() x 1");
    for (Index l = 0; l < num_layers(); ++l) {
      const double bound = static_cast<double>(gain) / std::sqrt(static_cast<double>(in(l)));
      auto seg = theta.segment(offsets_[l], out(l) * (in(l) + 1));
      for (Index i = 0; i < seg.size(); ++i) seg(i) = static_cast<Scalar>(rng.uniform(-bound, bound));
    }
  }

  /// W_l (out_l × in_l) as a view into θ.
  [[nodiscard]] Eigen::Map<const Matrix> weight(Index layer, const Eigen::Ref<const Vector>& theta) const {
    check_layer(layer);
    return Eigen::Map<const Matrix>(theta.data() + offsets_[layer], out(layer), in(layer));
  }
  [[nodiscard]] Eigen::Map<Matrix> weight(Index layer, Eigen::Ref<Vector> theta) const {
    check_layer(layer);
    return Eigen::Map<Matrix>(theta.data() + offsets_[layer], out(layer), in(layer));
  }
  /// Exact-match overload so `weight(l, vec)` on a non-const Vector is not ambiguous.
  [[nodiscard]] Eigen::Map<Matrix> weight(Index layer, Vector& theta) const {
    return weight(layer, Eigen::Ref<Vector>(theta));
  }
  [[nodiscard]] Eigen::Map<const Matrix> weight(Index layer, const Vector& theta) const {
    return weight(layer, Eigen::Ref<const Vector>(theta));
  }
  /// b_l (out_l) as a view into θ.
  [[nodiscard]] Eigen::Map<const Vector> bias(Index layer, const Eigen::Ref<const Vector>& theta) const {
    check_layer(layer);
    return Eigen::Map<const Vector>(theta.data() + offsets_[layer] + out(layer) * in(layer), out(layer));
  }
  [[nodiscard]] Eigen::Map<Vector> bias(Index layer, Eigen::Ref<Vector> theta) const {
    check_layer(layer);
    return Eigen::Map<Vector>(theta.data() + offsets_[layer] + out(layer) * in(layer), out(layer));
  }
  [[nodiscard]] Eigen::Map<Vector> bias(Index layer, Vector& theta) const {
    return bias(layer, Eigen::Ref<Vector>(theta));
  }
  [[nodiscard]] Eigen::Map<const Vector> bias(Index layer, const Vector& theta) const {
    return bias(layer, Eigen::Ref<const Vector>(theta));
  }
  /// Offset of layer l's block (W_l then b_l) in θ; `offset(num_layers())` = num_parameters().
  [[nodiscard]] Index offset(Index layer) const { return offsets_.at(static_cast<std::size_t>(layer)); }

 private:
  using StridedMap = Eigen::Map<const Matrix, 0, Eigen::OuterStride<>>;

  [[nodiscard]] Index in(Index l) const { return sizes_[static_cast<std::size_t>(l)]; }
  [[nodiscard]] Index out(Index l) const { return sizes_[static_cast<std::size_t>(l) + 1]; }
  [[nodiscard]] Activation activation(Index l) const { return l + 1 == num_layers() ? output_ : hidden_; }

  void check_theta(const Eigen::Ref<const Vector>& theta, const char* where) const {
    REMARL_CHECK(theta.size() == num_parameters(), "remarl::Mlp::", where, ": theta has shape ",
                 theta.size(), " x 1, expected ", num_parameters(),
                 " x 1 (num_parameters() of this network)");
  }
  void check_layer(Index layer) const {
    REMARL_CHECK(layer >= 0 && layer < num_layers(), "remarl::Mlp: layer ", layer,
                 " out of range, expected 0 <= layer < ", num_layers());
  }

  [[nodiscard]] bool holds_forward(const Cache& cache) const {
    return cache.batch >= 0 && holds_shapes(cache, cache.batch);
  }

  /// Sizes the cache's buffers for `batch` columns (no-op when they already fit this network).
  void prepare(Cache& cache, Index batch) const {
    if (cache.sized_for == batch && cache.sized_block == block_ && holds_shapes(cache, batch)) return;
    cache.act.resize(sizes_.size() - 1);
    cache.grad.resize(sizes_.size() - 1);
    for (std::size_t i = 0; i + 1 < sizes_.size(); ++i) cache.act[i].resize(sizes_[i], batch);
    cache.out.resize(sizes_.back(), batch);
    const Index nc = std::min(block_for(batch), batch);
    for (std::size_t l = 0; l + 1 < sizes_.size(); ++l) cache.grad[l].resize(sizes_[l + 1], nc);
    Index need_a = 0, need_b = 0, dw_t = 0, out_t = 0;
    auto need = [&](Index m, Index n, Index k) {
      const auto [a, b] = detail::gemm_workspace<Scalar>(m, n, k);
      need_a = std::max(need_a, a);
      need_b = std::max(need_b, b);
    };
    // Column blocks have `nc` columns except a shorter last one: size for both widths.
    const Index tail = nc > 0 ? batch % nc : 0;
    for (const Index w : {nc, tail}) {
      if (w == 0) continue;
      for (Index l = 0; l < num_layers(); ++l) {
        need(out(l), w, in(l));  // forward
        if (thin_forward(l, w)) {
          need(w, out(l), in(l));  // its transposed form
          out_t = std::max(out_t, out(l));
        }
        need(in(l), w, out(l));  // input gradient
        if (transposed_weight_gradient(l)) {
          need(in(l), out(l), w);
          dw_t = std::max(dw_t, in(l) * out(l));
        } else {
          need(out(l), in(l), w);
        }
      }
    }
    // Grow-only: a smaller batch keeps the larger buffers (the kernels take any size >= need).
    if (cache.pack_a.size() < need_a) cache.pack_a.resize(need_a);
    if (cache.pack_b.size() < need_b) cache.pack_b.resize(need_b);
    cache.dw_t.resize(dw_t, 1);
    if (out_t > 0 && (cache.out_t.rows() < nc || cache.out_t.cols() != out_t)) cache.out_t.resize(nc, out_t);
    cache.sized_for = batch;
    cache.sized_block = block_;
  }
  [[nodiscard]] bool holds_shapes(const Cache& cache, Index batch) const {
    if (cache.act.size() + 1 != sizes_.size() || cache.grad.size() + 1 != sizes_.size()) return false;
    for (std::size_t i = 0; i + 1 < sizes_.size(); ++i)
      if (cache.act[i].rows() != sizes_[i] || cache.act[i].cols() != batch) return false;
    return cache.out.rows() == sizes_.back() && cache.out.cols() == batch;
  }

  /// Activation i (0: the input copy, num_layers(): the output) of the last forward, and its
  /// columns [c0, c0 + nc) (contiguous: leading dimension = the layer's width).
  [[nodiscard]] Scalar* act_data(Cache& cache, Index i) const {
    return i == num_layers() ? cache.out.data() : cache.act[static_cast<std::size_t>(i)].data();
  }
  [[nodiscard]] Eigen::Map<Matrix> act_cols(Cache& cache, Index i, Index c0, Index nc) const {
    return Eigen::Map<Matrix>(act_data(cache, i) + c0 * sizes_[static_cast<std::size_t>(i)],
                              sizes_[static_cast<std::size_t>(i)], nc);
  }

  /// Whether layer l's forward on an nc-column block runs transposed (see forward): float on
  /// remarl's kernel, 8-16 outputs, at least 64 columns.
  [[nodiscard]] bool thin_forward(Index l, Index nc) const noexcept {
#if REMARL_NN_OWN_SGEMM
    return std::is_same_v<Scalar, float> && out(l) >= 8 && out(l) <= 16 && nc >= 64;
#else
    (void)l, (void)nc;
    return false;
#endif
  }

  /// The weight-gradient GEMM runs with its larger side as the kernel's row dimension: for
  /// out < in (e.g. a 128 → 9 head) dWᵀ = A gᵀ is ~1.8x faster than dW = g Aᵀ (docs/nn.md).
  [[nodiscard]] bool transposed_weight_gradient(Index l) const { return out(l) < in(l); }

  template <int LhsOrder, int RhsOrder>
  static void gemm(Index m, Index n, Index k, const Scalar* a, Index lda, const Scalar* b, Index ldb,
                   Scalar* c, Index ldc, Cache& cache) {
    detail::gemm<Scalar, LhsOrder, RhsOrder>(m, n, k, a, lda, b, ldb, c, ldc, Scalar(1), cache.pack_a.data(),
                                             cache.pack_a.size(), cache.pack_b.data(), cache.pack_b.size());
  }

  /// dW_l += g a_{l-1}ᵀ, db_l += g 1 over one column block (see docs/nn.md#gemm-layout).
  void accumulate(Index l, const StridedMap& g, const Scalar* a_prev, Cache& cache,
                  Eigen::Ref<Vector>& dtheta) const {
    Scalar* dw = dtheta.data() + offsets_[l];
    const Index nc = g.cols();
    if (out(l) == 1) {
      // dw_l += a_{l-1} gᵀ as one matrix-vector product (see forward's one-row layer).
      Eigen::Map<Vector>(dw, in(l)).noalias() +=
          Eigen::Map<const Matrix>(a_prev, in(l), nc) *
          Eigen::Map<const Vector, 0, Eigen::InnerStride<>>(g.data(), nc, Eigen::InnerStride<>(g.outerStride()));
    } else if (transposed_weight_gradient(l)) {
      Eigen::Map<Matrix> dwt(cache.dw_t.data(), in(l), out(l));
      dwt.setZero();
      gemm<Eigen::ColMajor, Eigen::RowMajor>(in(l), out(l), nc, a_prev, in(l), g.data(), g.outerStride(),
                                             dwt.data(), in(l), cache);
      Eigen::Map<Matrix>(dw, out(l), in(l)) += dwt.transpose();
    } else {
      gemm<Eigen::ColMajor, Eigen::RowMajor>(out(l), in(l), nc, g.data(), g.outerStride(), a_prev, in(l), dw,
                                             out(l), cache);
    }
    Eigen::Map<Vector>(dw + out(l) * in(l), out(l)).noalias() += g.rowwise().sum();
  }

  [[nodiscard]] Index block_for(Index batch) const {
    return block_ == 0 || block_ >= batch ? std::max<Index>(batch, 1) : block_;
  }

  Index block_ = kDefaultBatchBlock;
  std::vector<Index> sizes_;
  std::vector<Index> offsets_;
  Activation hidden_;
  Activation output_;
};

/// The float network used for training.
using Mlp = BasicMlp<Scalar>;
/// Double instantiation, for finite-difference gradient checks.
using MlpD = BasicMlp<double>;

static_assert(Network<Mlp>, "remarl::nn::Mlp must model remarl::Network (concepts/network.hpp)");

/// The layer sizes `{in, hidden..., out}` of an Mlp with the given hidden layers.
[[nodiscard]] inline std::vector<Index> layer_sizes(Index in, const std::vector<Index>& hidden, Index out) {
  std::vector<Index> s;
  s.reserve(hidden.size() + 2);
  s.push_back(in);
  for (Index h : hidden) s.push_back(h);
  s.push_back(out);
  return s;
}

}  // namespace remarl::nn

#endif  // REMARL_NN_MLP_HPP
