// remarl/nn/gru.hpp — gated recurrent unit over a window of steps, a pure function of (θ, x, h0, resets).
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_GRU_HPP
#define REMARL_NN_GRU_HPP

#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <type_traits>

#include "remarl/core/abi.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/gemm.hpp"
#include "remarl/nn/grow_matrix.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

namespace detail {

/// w = gain · Q for a Haar-random Q with orthonormal columns (rows ≥ cols) or rows (rows < cols):
/// QR of a Gaussian matrix in double with torch's sign fix, the same draws as
/// BasicMlp::init_orthogonal for one layer. `w` is any writable dense block.
template <class Dst>
void fill_orthogonal(Dst&& w, Rng& rng, double gain) {
  using T = typename std::decay_t<Dst>::Scalar;
  const Index rows = w.rows(), cols = w.cols();
  const Index big = std::max(rows, cols), small = std::min(rows, cols);
  Eigen::MatrixXd a(big, small);
  for (Index j = 0; j < small; ++j)
    for (Index i = 0; i < big; ++i) a(i, j) = rng.normal();
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(big, small);
  const auto r = qr.matrixQR().diagonal();
  for (Index j = 0; j < small; ++j)
    if (r(j) < 0) q.col(j) = -q.col(j);
  if (rows >= cols)
    w = (gain * q).template cast<T>();
  else
    w = (gain * q.transpose()).template cast<T>();
}

}  // namespace detail

/// A gated recurrent unit (Cho et al. 2014) in PyTorch's `GRUCell` convention, run over a window
/// of T steps for a batch of B sequences, with θ ONE flat vector owned by the caller (as
/// BasicMlp). Per step, with h' the previous state after the reset:
/// @code
///   h'  = resets(b, t) ? 0 : h_{t-1}            (h_{-1} = h0; a reset marks an episode start)
///   r   = σ(W_ir x_t + b_ir + W_hr h' + b_hr)
///   z   = σ(W_iz x_t + b_iz + W_hz h' + b_hz)
///   n   = tanh(W_in x_t + b_in + r ⊙ (W_hn h' + b_hn))     (the reset gate multiplies W_hn h' + b_hn)
///   h_t = (1 − z) ⊙ n + z ⊙ h'
/// @endcode
/// **Layout of θ** (docs/nn.md#gru-layout): `W_ih` (3H × I, column-major, gate rows r, z, n),
/// `b_ih` (3H), `W_hh` (3H × H, column-major, rows r, z, n), `b_hh` (3H):
/// `num_parameters() = 3H (I + H + 2)`. PyTorch's `weight_ih`/`weight_hh` hold the same blocks
/// row-major (import by transposing each); Flax's GRUCell is the same cell without b_hr, b_hz.
///
/// **Sequences**: x is `input_size × (T·B)`, step t in columns [t·B, (t+1)·B) (JaxMARL's
/// time-major layout); B is h0's column count; `resets` is `B × T`. forward returns every step's
/// state h_1..h_T (`hidden_size × (T·B)`, same layout), held in the cache; `final_state(cache)`
/// views h_T, the h0 of the next window.
///
/// **Backward through time** over the window of the last forward: given dy = ∂L/∂h_t for every
/// step, adds ∂L/∂θ to dθ and writes ∂L/∂x (every step) and ∂L/∂h0. Truncated BPTT is the
/// caller's windowing: the next window starts from a copy of `final_state` and no gradient flows
/// back across windows (add a later window's ∂L/∂h0 to this window's last dy block to join them).
///
/// **Cost** (multiply-adds per sample and step): forward 3H(I + H) — one input-projection GEMM
/// for all T steps, then one 3H × B × H recurrent GEMM per step; backward 3H(I + 2H), plus 3HI
/// for dx — one recurrent 3H-deep GEMM per step, and GEMMs for dW_ih, dW_hh and dx over chunks of
/// whole steps (~512 columns, `set_backward_chunk`).
///
/// **Errors** as BasicMlp: wrong shapes of θ, x, h0, resets, dy, dθ raise `remarl::Error` naming
/// both shapes; non-finite x or h0 raise. **Allocation**: none in forward/backward once a Cache
/// has seen the (B, T) shape (backward's buffers are sized on its first call).
///
/// @tparam T scalar type: `float` for training (`Gru`), `double` for gradient checks.
template <class T>
class BasicGru {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;

  /// Activations of the last forward window and the workspaces of backward. Reused across calls;
  /// the internal buffers keep the largest window's storage (nn::GrowMatrix), so only the
  /// outputs h are reallocated when (B, T) changes. Read-only for users (public for tests).
  struct Cache {
    GrowMatrix<T> x;            ///< copy of the inputs, I × (T·B)
    GrowMatrix<T> gates;        ///< r, z, n of every step (rows [0, H), [H, 2H), [2H, 3H)), 3H × (T·B)
    GrowMatrix<T> hn;           ///< W_hn h' + b_hn of every step, H × (T·B)
    GrowMatrix<T> hprev;        ///< h' (the previous state after the reset) of every step, H × (T·B)
    Matrix h;                   ///< the outputs h_t, H × (T·B)
    GrowMatrix<std::uint8_t> resets;  ///< copy of the reset flags, B × T (zeros when none were given)
    Matrix gh;                  ///< forward step scratch: W_hh h' + b_hh, 3H × B
    /// backward, one chunk of c steps: ∂L/∂(W_ih x + b_ih) and ∂L/∂(W_hh h' + b_hh), 3H × (c·B)
    GrowMatrix<T> dgi, dgh;
    Matrix dh, carry;       ///< backward step scratch: ∂L/∂h_t and ∂L/∂h_{t-1}, H × B
    Vector pack_a, pack_b;  ///< GEMM packing workspaces (nn/gemm.hpp)
    Vector packed_w_hh;     ///< W_hh (forward) or W_hhᵀ (backward) packed once for all steps
    Index batch = -1;       ///< B of the last forward (-1: none yet)
    Index steps = -1;       ///< T of the last forward
    Index sized_batch = -1, sized_steps = -1;  ///< shape the forward buffers are sized for
    Index sized_chunk = -1;                    ///< backward chunk (steps) the workspaces are sized for
  };

  /// @param input_size I >= 1 (rows of x); @param hidden_size H >= 1 (rows of the state).
  BasicGru(Index input_size, Index hidden_size) : in_(input_size), hid_(hidden_size) {
    REMARL_CHECK(input_size >= 1, "remarl::Gru: input_size = ", input_size, ", expected >= 1");
    REMARL_CHECK(hidden_size >= 1, "remarl::Gru: hidden_size = ", hidden_size, ", expected >= 1");
  }

  /// Length of θ: 3H (I + H + 2).
  [[nodiscard]] Index num_parameters() const noexcept { return 3 * hid_ * (in_ + hid_ + 2); }
  [[nodiscard]] Index input_size() const noexcept { return in_; }
  [[nodiscard]] Index hidden_size() const noexcept { return hid_; }
  /// Rows of forward's output (the state): = hidden_size().
  [[nodiscard]] Index output_size() const noexcept { return hid_; }
  /// Multiply-adds of one forward step per sample, 3H (I + H), for FLOP counts.
  [[nodiscard]] Index multiply_adds() const noexcept { return 3 * hid_ * (in_ + hid_); }
  /// Multiply-adds of one backward step per sample: 3H (I + 2H), plus 3HI with dx.
  [[nodiscard]] Index backward_multiply_adds(bool with_dx) const noexcept {
    return 3 * hid_ * (in_ + 2 * hid_) + (with_dx ? 3 * hid_ * in_ : 0);
  }

  /// Offsets of the four blocks in θ.
  [[nodiscard]] Index offset_w_ih() const noexcept { return 0; }
  [[nodiscard]] Index offset_b_ih() const noexcept { return 3 * hid_ * in_; }
  [[nodiscard]] Index offset_w_hh() const noexcept { return 3 * hid_ * (in_ + 1); }
  [[nodiscard]] Index offset_b_hh() const noexcept { return 3 * hid_ * (in_ + 1 + hid_); }

  /// W_ih (3H × I: rows r, z, n) as a view into θ; `.middleRows(g·H, H)` is gate g's block.
  [[nodiscard]] Eigen::Map<const Matrix> w_ih(const Eigen::Ref<const Vector>& theta) const {
    check_theta(theta, "w_ih");
    return Eigen::Map<const Matrix>(theta.data() + offset_w_ih(), 3 * hid_, in_);
  }
  [[nodiscard]] Eigen::Map<Matrix> w_ih(Eigen::Ref<Vector> theta) const {
    check_theta(theta, "w_ih");
    return Eigen::Map<Matrix>(theta.data() + offset_w_ih(), 3 * hid_, in_);
  }
  [[nodiscard]] Eigen::Map<Matrix> w_ih(Vector& theta) const { return w_ih(Eigen::Ref<Vector>(theta)); }
  [[nodiscard]] Eigen::Map<const Matrix> w_ih(const Vector& theta) const {
    return w_ih(Eigen::Ref<const Vector>(theta));
  }
  /// W_hh (3H × H: rows r, z, n) as a view into θ.
  [[nodiscard]] Eigen::Map<const Matrix> w_hh(const Eigen::Ref<const Vector>& theta) const {
    check_theta(theta, "w_hh");
    return Eigen::Map<const Matrix>(theta.data() + offset_w_hh(), 3 * hid_, hid_);
  }
  [[nodiscard]] Eigen::Map<Matrix> w_hh(Eigen::Ref<Vector> theta) const {
    check_theta(theta, "w_hh");
    return Eigen::Map<Matrix>(theta.data() + offset_w_hh(), 3 * hid_, hid_);
  }
  [[nodiscard]] Eigen::Map<Matrix> w_hh(Vector& theta) const { return w_hh(Eigen::Ref<Vector>(theta)); }
  [[nodiscard]] Eigen::Map<const Matrix> w_hh(const Vector& theta) const {
    return w_hh(Eigen::Ref<const Vector>(theta));
  }
  /// b_ih (3H: r, z, n) as a view into θ.
  [[nodiscard]] Eigen::Map<const Vector> b_ih(const Eigen::Ref<const Vector>& theta) const {
    check_theta(theta, "b_ih");
    return Eigen::Map<const Vector>(theta.data() + offset_b_ih(), 3 * hid_);
  }
  [[nodiscard]] Eigen::Map<Vector> b_ih(Eigen::Ref<Vector> theta) const {
    check_theta(theta, "b_ih");
    return Eigen::Map<Vector>(theta.data() + offset_b_ih(), 3 * hid_);
  }
  [[nodiscard]] Eigen::Map<Vector> b_ih(Vector& theta) const { return b_ih(Eigen::Ref<Vector>(theta)); }
  [[nodiscard]] Eigen::Map<const Vector> b_ih(const Vector& theta) const {
    return b_ih(Eigen::Ref<const Vector>(theta));
  }
  /// b_hh (3H: r, z, n) as a view into θ.
  [[nodiscard]] Eigen::Map<const Vector> b_hh(const Eigen::Ref<const Vector>& theta) const {
    check_theta(theta, "b_hh");
    return Eigen::Map<const Vector>(theta.data() + offset_b_hh(), 3 * hid_);
  }
  [[nodiscard]] Eigen::Map<Vector> b_hh(Eigen::Ref<Vector> theta) const {
    check_theta(theta, "b_hh");
    return Eigen::Map<Vector>(theta.data() + offset_b_hh(), 3 * hid_);
  }
  [[nodiscard]] Eigen::Map<Vector> b_hh(Vector& theta) const { return b_hh(Eigen::Ref<Vector>(theta)); }
  [[nodiscard]] Eigen::Map<const Vector> b_hh(const Vector& theta) const {
    return b_hh(Eigen::Ref<const Vector>(theta));
  }

  /// Runs the window: h_1..h_T from h0 over the T steps of x, zeroing sample b's state before
  /// step t where resets(b, t) != 0.
  /// @param x input_size × (T·B), step t in columns [t·B, (t+1)·B) (any column block binds).
  /// @param h0 hidden_size × B, the state before step 0 (not a view into `cache`).
  /// @param resets B × T flags (FlagMatrix; 1 = an episode starts at this step).
  /// @return hidden_size × (T·B), every step's state, held in `cache` until its next forward.
  const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x,
                        const Eigen::Ref<const Matrix>& h0, const Eigen::Ref<const FlagMatrix>& resets,
                        Cache& cache) const {
    return run_forward(theta, x, h0, &resets, cache);
  }
  /// The same with no resets inside the window.
  const Matrix& forward(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x,
                        const Eigen::Ref<const Matrix>& h0, Cache& cache) const {
    return run_forward(theta, x, h0, nullptr, cache);
  }

  /// h_T of the last forward (hidden_size × B), a view into `cache`: copy it to start the next window.
  [[nodiscard]] auto final_state(const Cache& cache) const {
    REMARL_CHECK(holds_forward(cache),
                 "remarl::Gru::final_state: the cache holds no forward pass of this "
                 "network. Call forward(theta, x, h0, resets, cache) first");
    return cache.h.middleCols((cache.steps - 1) * cache.batch, cache.batch);
  }

  /// Backpropagation through time over the last forward window on `cache`.
  /// @param dy ∂L/∂h_t for every step, hidden_size × (T·B) (zeros for steps without a loss).
  /// Adds ∂L/∂θ to `dtheta` (the caller zeroes it for a fresh gradient); writes ∂L/∂x
  /// (input_size × (T·B)) to `*dx` and ∂L/∂h0 (hidden_size × B; zero in columns reset at step 0)
  /// to `*dh0` unless null (each resized on shape change). The forward activations are left
  /// intact, so backward may be called again for another dy.
  void backward(Eigen::Ref<const Vector> theta, Cache& cache, const Eigen::Ref<const Matrix>& dy,
                Eigen::Ref<Vector> dtheta, Matrix* dx = nullptr, Matrix* dh0 = nullptr) const {
    check_theta(theta, "backward");
    REMARL_CHECK(holds_forward(cache),
                 "remarl::Gru::backward: the cache holds no forward pass of this "
                 "network. Call forward(theta, x, h0, resets, cache) first");
    const Index batch = cache.batch, steps = cache.steps, cols = batch * steps, h3 = 3 * hid_;
    check_shape(dy, hid_, cols, "remarl::Gru::backward", "dy",
                "hidden_size x (steps * batch) of the last forward");
    check_shape(dtheta, num_parameters(), 1, "remarl::Gru::backward", "dtheta", "num_parameters() x 1");
    prepare_backward(cache);
    if (dx != nullptr && (dx->rows() != in_ || dx->cols() != cols)) dx->resize(in_, cols);
    if (dh0 != nullptr && (dh0->rows() != hid_ || dh0->cols() != batch)) dh0->resize(hid_, batch);
    const T* w_hh_p = theta.data() + offset_w_hh();
    T* dw_ih = dtheta.data() + offset_w_ih();
    T* dw_hh = dtheta.data() + offset_w_hh();
    Eigen::Map<Vector> db_ih(dtheta.data() + offset_b_ih(), h3), db_hh(dtheta.data() + offset_b_hh(), h3);
    cache.carry.setZero();
    const bool packed = pack_recurrent<Eigen::RowMajor>(hid_, h3, w_hh_p, cache);  // W_hhᵀ, once
    // Backward runs in chunks of `chunk` steps, latest first: the per-step recurrent part, then
    // the chunk's weight and input gradients as GEMMs over its chunk·B columns, while ∂gi and
    // ∂gh are still in cache (and so they need only chunk·B columns of workspace).
    const Index chunk = cache.sized_chunk;  // = backward_chunk_steps(batch, steps), set by prepare_backward
    for (Index t1 = steps; t1 > 0; t1 -= chunk) {
      const Index t0 = std::max<Index>(t1 - chunk, 0), n0 = t0 * batch, nc = (t1 - t0) * batch;
      for (Index t = t1 - 1; t >= t0; --t) {
        const Index c0 = t * batch, l0 = c0 - n0;  // first column of step t: global, and in the chunk
        // The gate derivatives column by column (one column's 3H gates stay in L1), with the bias
        // gradients summed on the way and ∂L/∂h' started as dh ⊙ z (the direct path through z h').
        for (Index b = 0; b < batch; ++b)
          gate_backward(dy.data() + (c0 + b) * dy.outerStride(), cache, c0 + b, l0 + b, b, db_ih.data(),
                        db_hh.data());
        // ∂L/∂h' = dh ⊙ z + W_hhᵀ dgh (W_hhᵀ read as a row-major view of W_hh).
        recurrent_product<Eigen::RowMajor>(packed, hid_, batch, h3, w_hh_p, cache.dgh.data() + l0 * h3, h3,
                                           cache.carry.data(), hid_, nullptr, true, cache);
        // h' = 0 where the state was reset: nothing flows back into h_{t-1} (or h0).
        zero_reset_columns(cache.carry, cache.resets, t);
      }
      // dW_ih += dgi xᵀ, dW_hh += dgh h'ᵀ over the chunk (the row-major views of x and h' are
      // their transposes), and dx = W_ihᵀ dgi.
      product<Eigen::ColMajor, Eigen::RowMajor>(h3, in_, nc, cache.dgi.data(), h3, cache.x.data() + n0 * in_,
                                                in_, dw_ih, h3, nullptr, true, cache);
      product<Eigen::ColMajor, Eigen::RowMajor>(h3, hid_, nc, cache.dgh.data(), h3,
                                                cache.hprev.data() + n0 * hid_, hid_, dw_hh, h3, nullptr,
                                                true, cache);
      if (dx != nullptr)
        product<Eigen::RowMajor, Eigen::ColMajor>(in_, nc, h3, theta.data() + offset_w_ih(), h3,
                                                  cache.dgi.data(), h3, dx->data() + n0 * in_, in_, nullptr,
                                                  false, cache);
    }
    if (dh0 != nullptr) *dh0 = cache.carry;
  }

  /// Columns per backward chunk (0 = the whole window): backward runs whole steps of the window
  /// in chunks of about this many columns (at least one step), latest first. The default,
  /// kDefaultBackwardChunk, keeps a chunk's ∂gi and ∂gh (3H × chunk floats each) in L2 for
  /// 128-unit layers. Changing it changes the summation order of dθ (not its value beyond rounding).
  void set_backward_chunk(Index columns) {
    REMARL_CHECK(columns >= 0, "remarl::Gru::set_backward_chunk: columns = ", columns, ", expected >= 0");
    chunk_cols_ = columns;
  }
  [[nodiscard]] Index backward_chunk() const noexcept { return chunk_cols_; }
  static constexpr Index kDefaultBackwardChunk = 512;
  /// Steps per backward chunk for a (batch, steps) window.
  [[nodiscard]] Index backward_chunk_steps(Index batch, Index steps) const noexcept {
    if (chunk_cols_ == 0) return std::max<Index>(steps, 1);
    return std::clamp<Index>(chunk_cols_ / std::max<Index>(batch, 1), 1, std::max<Index>(steps, 1));
  }

  /// The SequenceNetwork contract's init: `init_orthogonal` with gains 1.
  void init(Eigen::Ref<Vector> theta, Rng& rng) const { init_orthogonal(theta, rng); }

  /// Orthogonal init, as recurrent PPO implementations use (Flax's GRUCell: orthogonal recurrent
  /// kernel): each gate's block of W_ih (H × I) is `input_gain` times an orthonormal-rows/columns
  /// matrix, each gate's block of W_hh (H × H) `recurrent_gain` times an orthogonal matrix; all
  /// biases 0. Draw order: W_ih r, z, n, then W_hh r, z, n.
  void init_orthogonal(Eigen::Ref<Vector> theta, Rng& rng, Scalar input_gain = Scalar(1),
                       Scalar recurrent_gain = Scalar(1)) const {
    check_shape(theta, num_parameters(), 1, "remarl::Gru::init_orthogonal", "theta", "num_parameters() x 1");
    auto wi = w_ih(theta);
    auto wh = w_hh(theta);
    for (Index g = 0; g < 3; ++g) detail::fill_orthogonal(wi.middleRows(g * hid_, hid_), rng, input_gain);
    for (Index g = 0; g < 3; ++g) detail::fill_orthogonal(wh.middleRows(g * hid_, hid_), rng, recurrent_gain);
    b_ih(theta).setZero();
    b_hh(theta).setZero();
  }

  /// PyTorch's GRUCell default: every weight and bias ~ U(−1/√H, 1/√H), in θ's order.
  void init_uniform(Eigen::Ref<Vector> theta, Rng& rng) const {
    check_shape(theta, num_parameters(), 1, "remarl::Gru::init_uniform", "theta", "num_parameters() x 1");
    const double bound = 1.0 / std::sqrt(static_cast<double>(hid_));
    for (Index i = 0; i < theta.size(); ++i) theta(i) = static_cast<Scalar>(rng.uniform(-bound, bound));
  }

 private:
  using StridedMap = Eigen::Map<Matrix, 0, Eigen::OuterStride<>>;

  const Matrix& run_forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& x,
                            const Eigen::Ref<const Matrix>& h0, const Eigen::Ref<const FlagMatrix>* resets,
                            Cache& cache) const {
    check_theta(theta, "forward");
    check_shape(x, in_, -1, "remarl::Gru::forward", "input x", "rows = the network's input size");
    check_shape(h0, hid_, -1, "remarl::Gru::forward", "initial state h0", "rows = hidden_size()");
    const Index batch = h0.cols();
    REMARL_CHECK(
        batch >= 1 && x.cols() >= batch && x.cols() % batch == 0, "remarl::Gru::forward: input x has ",
        x.cols(), " columns for a batch of ", batch,
        " (h0's columns), expected a positive multiple of the batch: T steps of B columns, step t in "
        "columns [t*B, (t+1)*B). See docs/nn.md#gru");
    const Index steps = x.cols() / batch, cols = x.cols(), h3 = 3 * hid_;
    if (resets != nullptr)
      check_shape(*resets, batch, steps, "remarl::Gru::forward", "resets",
                  "batch x steps: resets(b, t) = 1 zeroes sample b's state before step t");
    prepare(cache, batch, steps);
    cache.batch = -1;  // invalid until this forward completes
    cache.x.view() = x;
    // Σ 0·v is 0 iff every v is finite (vectorised, as in BasicMlp).
    if (!((cache.x.view().array() * Scalar(0)).sum() == Scalar(0))) [[unlikely]]
      check_finite(x, "remarl::Gru::forward", "input x");
    if (!((h0.array() * Scalar(0)).sum() == Scalar(0))) [[unlikely]]
      check_finite(h0, "remarl::Gru::forward", "initial state h0");
    if (resets != nullptr)
      cache.resets.view() = *resets;
    else
      cache.resets.view().setZero();
    // The input projection of every step in one product: gates = W_ih x + b_ih (3H × T·B).
    product<Eigen::ColMajor, Eigen::ColMajor>(h3, cols, in_, theta.data() + offset_w_ih(), h3, cache.x.data(),
                                              in_, cache.gates.data(), h3, theta.data() + offset_b_ih(),
                                              false, cache);
    cache.hprev.view().leftCols(batch) = h0;
    zero_reset_columns(cache.hprev.view().leftCols(batch), cache.resets, 0);
    const T* w_hh_p = theta.data() + offset_w_hh();
    const T* b_hh_p = theta.data() + offset_b_hh();
    const bool packed = pack_recurrent<Eigen::ColMajor>(h3, hid_, w_hh_p, cache);
    for (Index t = 0; t < steps; ++t) {
      const Index c0 = t * batch;
      // gh = W_hh h' + b_hh (3H × B), the one product per step.
      recurrent_product(packed, h3, batch, hid_, w_hh_p, cache.hprev.data() + c0 * hid_, hid_, cache.gh.data(),
                        h3, b_hh_p, false, cache);
      // The gates column by column; the next step's h' is written on the way.
      for (Index b = 0; b < batch; ++b) {
        const int next = t + 1 == steps ? -1 : cache.resets.view()(b, t + 1) != 0 ? 0 : 1;
        gate_forward(cache, c0 + b, b, batch, next);
      }
    }
    cache.batch = batch;
    cache.steps = steps;
    return cache.h;
  }

  using ArrayMap = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;
  using ConstArrayMap = Eigen::Map<const Eigen::Array<T, Eigen::Dynamic, 1>>;

  /// Forward gates of column `col` (step scratch column `b` of cache.gh; `batch` columns a step): gates holds
  /// W_ih x + b_ih and becomes r, z, n; writes hn and h. `next` = 1: copy h to the next step's h'; 0: zero it
  /// (a reset); -1: last step.
  void gate_forward(Cache& cache, Index col, Index b, Index batch, int next) const {
    const Index hd = hid_, h3 = 3 * hid_;
    T* g = cache.gates.data() + col * h3;
    const T* q = cache.gh.data() + b * h3;
    ArrayMap r(g, hd), z(g + hd, hd), n(g + 2 * hd, hd), hn(cache.hn.data() + col * hd, hd),
        h(cache.h.data() + col * hd, hd);
    const ConstArrayMap qr(q, hd), qz(q + hd, hd), qn(q + 2 * hd, hd), hp(cache.hprev.data() + col * hd, hd);
    r = (r + qr).logistic();
    z = (z + qz).logistic();
    hn = qn;
    n = (n + r * qn).tanh();
    h = n + z * (hp - n);  // = (1 − z) n + z h'
    if (next < 0) return;
    ArrayMap hnext(cache.hprev.data() + (col + batch) * hd, hd);
    if (next > 0)
      hnext = h;
    else
      hnext.setZero();
  }

  /// Backward gates of column `col` (column `local` of the chunk's dgi/dgh, column `b` of the step
  /// scratch): dh = dy + carry into cache.dh,
  /// then dgi, dgh, the bias gradients, and carry = dh ⊙ z.
  void gate_backward(const T* dy, Cache& cache, Index col, Index local, Index b, T* db_ih, T* db_hh) const {
    const Index hd = hid_, h3 = 3 * hid_;
    const T* g = cache.gates.data() + col * h3;
    const ConstArrayMap r(g, hd), z(g + hd, hd), n(g + 2 * hd, hd), hn(cache.hn.data() + col * hd, hd),
        hp(cache.hprev.data() + col * hd, hd);
    ArrayMap dh(cache.dh.data() + b * hd, hd), carry(cache.carry.data() + b * hd, hd);
    T* gi = cache.dgi.data() + local * h3;
    T* gh = cache.dgh.data() + local * h3;
    ArrayMap gi_r(gi, hd), gi_z(gi + hd, hd), gi_n(gi + 2 * hd, hd), gh_r(gh, hd), gh_z(gh + hd, hd),
        gh_n(gh + 2 * hd, hd);
    // ∂L/∂h_t: this step's own loss plus what flows back from step t + 1.
    dh = ConstArrayMap(dy, hd) + carry;
    // h = (1 − z) n + z h':  ∂/∂(pre-tanh n) = dh (1 − z)(1 − n²); ∂/∂(pre-σ z) = dh (h' − n) z (1 − z).
    gi_n = dh * (T(1) - z) * (T(1) - n.square());
    gi_z = dh * (hp - n) * z * (T(1) - z);
    // n's pre-activation holds r ⊙ hn: ∂/∂hn = ∂n · r, ∂/∂(pre-σ r) = ∂n · hn · r (1 − r).
    gh_n = gi_n * r;
    gi_r = gi_n * hn * r * (T(1) - r);
    gh_r = gi_r;
    gh_z = gi_z;
    ArrayMap(db_ih, h3) += ConstArrayMap(gi, h3);
    ArrayMap(db_hh, h3) += ConstArrayMap(gh, h3);
    carry = dh * z;
  }

  template <class Block>
  static void zero_reset_columns(Block&& m, const GrowMatrix<std::uint8_t>& resets, Index t) {
    const auto flags = resets.view();
    for (Index b = 0; b < m.cols(); ++b)
      if (flags(b, t) != 0) m.col(b).setZero();
  }

  void check_theta(const Eigen::Ref<const Vector>& theta, const char* where) const {
    REMARL_CHECK(theta.size() == num_parameters(), "remarl::Gru::", where, ": theta has shape ", theta.size(),
                 " x 1, expected ", num_parameters(),
                 " x 1 (num_parameters() = 3 * hidden * (input + hidden + 2))");
  }

  [[nodiscard]] bool holds_forward(const Cache& cache) const {
    return cache.batch >= 1 && cache.steps >= 1 && cache.h.rows() == hid_ && cache.x.rows() == in_ &&
           cache.h.cols() == cache.batch * cache.steps && cache.x.cols() == cache.h.cols() &&
           cache.gates.rows() == 3 * hid_ && cache.gates.cols() == cache.h.cols();
  }

  /// Sizes the forward buffers for (B, T) and the GEMM workspaces of forward and backward.
  void prepare(Cache& cache, Index batch, Index steps) const {
    const Index cols = batch * steps, h3 = 3 * hid_;
    if (cache.sized_batch != batch || cache.sized_steps != steps || cache.x.rows() != in_ ||
        cache.h.rows() != hid_) {
      cache.x.resize(in_, cols);
      cache.gates.resize(h3, cols);
      cache.hn.resize(hid_, cols);
      cache.hprev.resize(hid_, cols);
      cache.h.resize(hid_, cols);
      cache.resets.resize(batch, steps);
      cache.gh.resize(h3, batch);
      cache.sized_batch = batch;
      cache.sized_steps = steps;
      cache.sized_chunk = -1;
    }
    size_workspaces(cache);
  }

  /// GEMM workspaces for the cache's (B, T) and this network's backward chunk (no-op when sized).
  void size_workspaces(Cache& cache) const {
    const Index batch = cache.sized_batch, steps = cache.sized_steps, h3 = 3 * hid_;
    const Index chunk = backward_chunk_steps(batch, steps);
    if (cache.sized_chunk == chunk) return;
    Index need_a = 0, need_b = 0;
    auto need = [&](Index m, Index n, Index k) {
      const auto [a, b] = nn::detail::gemm_workspace<Scalar>(m, n, k);
      need_a = std::max(need_a, a);
      need_b = std::max(need_b, b);
    };
    need(h3, batch * steps, in_);  // input projection
    need(h3, batch, hid_);         // recurrent product
    need(hid_, batch, h3);         // backward: ∂L/∂h'
    // Backward's chunk GEMMs: full chunks and the shorter earliest one.
    for (const Index w : {chunk * batch, (steps % chunk) * batch}) {
      if (w == 0) continue;
      need(h3, hid_, w);  // dW_hh
      need(h3, in_, w);   // dW_ih
      need(in_, w, h3);   // dx
    }
    // Grow-only: a smaller window keeps the larger buffers (the kernels take any size >= need).
    if (cache.pack_a.size() < need_a) cache.pack_a.resize(need_a);
    if (cache.pack_b.size() < need_b) cache.pack_b.resize(need_b);
    Index need_packed = 0;
#if REMARL_NN_OWN_SGEMM
    if constexpr (std::is_same_v<T, float>) {
      if (nn::detail::uses_own_sgemm<float>(h3)) need_packed = nn::detail::packed_lhs_size(h3, hid_);
      if (nn::detail::uses_own_sgemm<float>(hid_))
        need_packed = std::max(need_packed, nn::detail::packed_lhs_size(hid_, h3));
    }
#endif
    cache.packed_w_hh.resize(need_packed);
    cache.sized_chunk = chunk;
  }

  /// Backward's buffers: ∂gi and ∂gh of one chunk, and the step scratch.
  void prepare_backward(Cache& cache) const {
    size_workspaces(cache);
    const Index cols = cache.sized_batch * cache.sized_chunk, h3 = 3 * hid_;
    cache.dgi.resize(h3, cols);
    cache.dgh.resize(h3, cols);
    if (cache.dh.rows() != hid_ || cache.dh.cols() != cache.sized_batch)
      cache.dh.resize(hid_, cache.sized_batch);
    if (cache.carry.rows() != hid_ || cache.carry.cols() != cache.sized_batch)
      cache.carry.resize(hid_, cache.sized_batch);
  }

  /// Packs the recurrent weight operand (m × k in `LhsOrder`, leading dimension 3H) into
  /// cache.packed_w_hh when the product runs on remarl's kernel: the same W_hh enters every
  /// step's product, so packing it once instead of per step saves a 3H × H copy per step (for
  /// H = 512 a 3 MB stream, larger than L2). @return whether it packed.
  template <int LhsOrder>
  static bool pack_recurrent(Index m, Index k, const T* a, Cache& cache) {
#if REMARL_NN_OWN_SGEMM
    if constexpr (std::is_same_v<T, float>) {
      if (nn::detail::uses_own_sgemm<float>(m)) {
        nn::detail::pack_lhs<LhsOrder>(m, k, a, LhsOrder == Eigen::ColMajor ? m : k, cache.packed_w_hh.data(),
                                       cache.packed_w_hh.size());
        return true;
      }
    }
#endif
    (void)m, (void)k, (void)a, (void)cache;
    return false;
  }

  /// `product` for the per-step recurrent product, on the operand `pack_recurrent` packed when
  /// `packed` (bit-identical to packing per call).
  template <int LhsOrder = Eigen::ColMajor>
  static void recurrent_product(bool packed, Index m, Index n, Index k, const T* a, const T* b, Index ldb, T* c,
                                Index ldc, const T* bias, bool accumulate, Cache& cache) {
#if REMARL_NN_OWN_SGEMM
    if constexpr (std::is_same_v<T, float>) {
      if (packed) {
        nn::detail::gemm_fused_packed<Eigen::ColMajor>(m, n, k, cache.packed_w_hh.data(), b, ldb, c, ldc,
                                                       {.accumulate = accumulate, .bias = bias});
        return;
      }
    }
#endif
    (void)packed;
    product<LhsOrder, Eigen::ColMajor>(m, n, k, a, LhsOrder == Eigen::ColMajor ? m : k, b, ldb, c, ldc, bias,
                                       accumulate, cache);
  }

  /// C = [accumulate ? C : 0] + bias·1ᵀ + op(A) op(B) (bias: m entries or null), on remarl's
  /// AVX-512 kernel with the bias fused into the store where it runs, else on Eigen's.
  template <int LhsOrder, int RhsOrder>
  static void product(Index m, Index n, Index k, const T* a, Index lda, const T* b, Index ldb, T* c,
                      Index ldc, const T* bias, bool accumulate, Cache& cache) {
#if REMARL_NN_OWN_SGEMM
    if constexpr (std::is_same_v<T, float>) {
      if (nn::detail::uses_own_sgemm<float>(m)) {
        nn::detail::gemm_fused<LhsOrder, RhsOrder>(m, n, k, a, lda, b, ldb, c, ldc,
                                                   {.accumulate = accumulate, .bias = bias},
                                                   cache.pack_a.data(), cache.pack_a.size());
        return;
      }
    }
#endif
    StridedMap cm(c, m, n, Eigen::OuterStride<>(ldc));
    if (!accumulate) {
      if (bias != nullptr)
        cm.colwise() = Eigen::Map<const Vector>(bias, m);
      else
        cm.setZero();
    } else if (bias != nullptr) {
      cm.colwise() += Eigen::Map<const Vector>(bias, m);
    }
    nn::detail::gemm<T, LhsOrder, RhsOrder>(m, n, k, a, lda, b, ldb, c, ldc, T(1), cache.pack_a.data(),
                                            cache.pack_a.size(), cache.pack_b.data(), cache.pack_b.size());
  }

  Index in_;
  Index hid_;
  Index chunk_cols_ = kDefaultBackwardChunk;
};

/// The float GRU used for training.
using Gru = BasicGru<Scalar>;
/// Double instantiation, for finite-difference gradient checks.
using GruD = BasicGru<double>;

static_assert(SequenceNetwork<Gru>,
              "remarl::nn::Gru must model remarl::SequenceNetwork (concepts/sequence_network.hpp)");

}  // namespace remarl::nn

#endif  // REMARL_NN_GRU_HPP
