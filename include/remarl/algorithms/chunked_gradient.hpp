// remarl/algorithms/chunked_gradient.hpp — one deterministic optimiser step from chunked gradients.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_CHUNKED_GRADIENT_HPP
#define REMARL_ALGORITHMS_CHUNKED_GRADIENT_HPP

#include <cstddef>
#include <cstring>
#include <span>
#include <type_traits>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/clip_grad_norm.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The deterministic gradient step every learner takes (actor or critic, PPO or off-policy):
/// a minibatch is split into a fixed number of chunks; chunk c's gradient goes to its own
/// zeroed buffer (chunks run in parallel over a ThreadPool), the buffers are summed in chunk
/// order, the sum is clipped to a global norm, and one Adam step is taken. The chunk count is
/// fixed by the caller's config and never by the thread count, so the step is bit-identical
/// for any number of threads.
///
/// **Ranks.** With a communicator of P > 1 ranks (`set_communicator`; chunks % P == 0), rank r
/// computes only its own block of chunks (RankBlock), the chunk gradients are all-gathered, and
/// every rank sums all C of them in chunk order exactly as one process does: the step, and so
/// the parameters, are bit-identical to a one-process run for any P that divides the chunks.
/// The learner's per-chunk records (losses, counts) are shared the same way (`share`).
///
/// Users: the PPO family's actor and critic steps, the off-policy family's TD and actor steps,
/// and the value-based learners' TD step (whose float / double template runs it in double for
/// gradient checks).
/// @tparam T float for training, double for gradient checks.
template <class T = Scalar>
class BasicChunkedGradient {
 public:
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  BasicChunkedGradient() = default;
  /// @throws remarl::Error when `chunks < 1` or `num_parameters < 0`.
  BasicChunkedGradient(Index num_parameters, int chunks) {
    REMARL_CHECK(chunks >= 1 && num_parameters >= 0, "remarl::ChunkedGradient: ", chunks, " chunks of ",
                 num_parameters, " parameters, expected chunks >= 1");
    chunk_grads_.assign(static_cast<std::size_t>(chunks), Vector::Zero(num_parameters));
  }

  [[nodiscard]] int chunks() const noexcept { return static_cast<int>(chunk_grads_.size()); }

  /// Spreads the chunks over `comm`'s ranks (nullptr or one rank: every chunk here).
  /// @throws remarl::Error when the rank count does not divide the chunk count.
  void set_communicator(Communicator* comm) {
    comm_ = (comm != nullptr && comm->size() > 1) ? comm : nullptr;
    if (comm_ == nullptr) return;
    REMARL_CHECK(chunks() % comm_->size() == 0, "remarl::ChunkedGradient: ", chunks(), " gradient chunks over ",
                 comm_->size(), " ranks, expected the rank count to divide gradient_chunks");
  }
  /// The chunks [begin, end) this rank computes.
  [[nodiscard]] RankBlock own_chunks() const noexcept {
    return comm_ == nullptr ? RankBlock{0, chunks()} : RankBlock::of(chunks(), comm_->rank(), comm_->size());
  }

  /// After a step: `records[c]` (one trivially copyable record per chunk, written by the chunk
  /// function) of every chunk this rank did not compute is filled from the rank that did.
  template <class Record>
  void share(std::vector<Record>& records) {
    static_assert(std::is_trivially_copyable_v<Record>, "remarl::ChunkedGradient::share: records must be trivially "
                  "copyable");
    if (comm_ == nullptr) return;
    REMARL_CHECK(records.size() == chunk_grads_.size(), "remarl::ChunkedGradient::share: ", records.size(),
                 " records for ", chunk_grads_.size(), " chunks");
    const RankBlock own = own_chunks();
    const auto n = static_cast<std::size_t>(own.end - own.begin);
    record_ws_.resize(n * sizeof(Record));
    std::memcpy(record_ws_.data(), records.data() + own.begin, n * sizeof(Record));
    comm_->all_gather_bytes(record_ws_.data(), n * sizeof(Record), records.data());
  }
  /// The last step's summed gradient, after clipping.
  [[nodiscard]] const Vector& gradient() const noexcept { return chunk_grads_[0]; }

  /// One step: `chunk_gradient(c, g)` adds chunk c's gradient into the zeroed `g` (a `Vector&`)
  /// for every chunk (in parallel on `pool`, or the calling thread when null); then
  /// `g = Σ_c g_c` in chunk order, clipped to `max_grad_norm`, and `optimizer.step(theta, g, lr)`.
  /// @return the pre-clip gradient norm (not finite when the gradient diverged).
  template <class ChunkFn>
  double step(ThreadPool* pool, ChunkFn&& chunk_gradient, Vector& theta, nn::BasicAdam<T>& optimizer, T lr,
              double max_grad_norm) {
    Vector& g = sum(pool, chunk_gradient);
    // The clip's factor is applied inside Adam's pass (bit-identical to scaling, then stepping).
    double factor = 1.0;
    const double norm = nn::clip_grad_norm_factor({g}, max_grad_norm, factor);
    optimizer.step_scaled(theta, g, lr, static_cast<T>(factor));
    return norm;
  }

  /// The first half of `step`: every chunk's gradient into its zeroed buffer (in parallel on
  /// `pool`), then `g = Σ_c g_c` in chunk order, not clipped. Returns g (writable: a caller that
  /// steps only part of θ, as HAPPO's per-agent optimisers do, clips and steps it itself).
  template <class ChunkFn>
  Vector& sum(ThreadPool* pool, ChunkFn&& chunk_gradient) {
    const auto n = static_cast<Index>(chunk_grads_.size());
    const RankBlock own = own_chunks();
    parallel_for(pool, own.end - own.begin, [&](Index begin, Index end) {
      for (Index c = own.begin + begin; c < own.begin + end; ++c) {
        Vector& g = chunk_grads_[static_cast<std::size_t>(c)];
        g.setZero();
        chunk_gradient(c, g);
      }
    });
    if (comm_ != nullptr) gather_chunks(own);
    // Chunk 0's buffer becomes the sum (g_0 + g_1 + … in chunk order, as a separate sum would).
    Vector& total = chunk_grads_[0];
    for (Index c = 1; c < n; ++c) total += chunk_grads_[static_cast<std::size_t>(c)];
    return total;
  }

  /// The learner's epoch loop: for every epoch, every minibatch in order, one `step` with
  /// `chunk_gradient(ep, mb, c, g)` as its chunk gradient, then `on_step(norm)` (the pre-clip
  /// norm; read the chunks' statistics there).
  template <class ChunkFn, class OnStep>
  void run_epochs(ThreadPool* pool, int epochs, int minibatches, ChunkFn&& chunk_gradient, Vector& theta,
                  nn::BasicAdam<T>& optimizer, T lr, double max_grad_norm, OnStep&& on_step) {
    for (int ep = 0; ep < epochs; ++ep)
      for (int mb = 0; mb < minibatches; ++mb)
        on_step(step(
            pool, [&](Index c, Vector& g) { chunk_gradient(ep, mb, c, g); }, theta, optimizer, lr, max_grad_norm));
  }

 private:
  // Every rank's chunk gradients into chunk_grads_ (one all-gather of the owned blocks).
  void gather_chunks(const RankBlock& own) {
    const Index p = chunk_grads_[0].size(), mine = own.end - own.begin;
    send_.resize(p * mine);
    recv_.resize(p * static_cast<Index>(chunk_grads_.size()));
    for (Index c = 0; c < mine; ++c) send_.segment(c * p, p) = chunk_grads_[static_cast<std::size_t>(own.begin + c)];
    comm_->all_gather(std::span<const T>(send_.data(), static_cast<std::size_t>(send_.size())),
                      std::span<T>(recv_.data(), static_cast<std::size_t>(recv_.size())));
    for (std::size_t c = 0; c < chunk_grads_.size(); ++c) chunk_grads_[c] = recv_.segment(static_cast<Index>(c) * p, p);
  }

  std::vector<Vector> chunk_grads_{Vector()};  // [0] holds the last step's sum
  Communicator* comm_ = nullptr;
  Vector send_, recv_;
  std::vector<std::byte> record_ws_;
};

/// The float step every training learner takes.
using ChunkedGradient = BasicChunkedGradient<Scalar>;

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_CHUNKED_GRADIENT_HPP
