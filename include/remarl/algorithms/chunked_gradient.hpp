// remarl/algorithms/chunked_gradient.hpp — one deterministic optimiser step from chunked gradients.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_CHUNKED_GRADIENT_HPP
#define REMARL_ALGORITHMS_CHUNKED_GRADIENT_HPP

#include <cstddef>
#include <vector>

#include "remarl/core/abi.hpp"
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
/// for any number of threads (and, summed in a fixed order, for any rank count later).
class ChunkedGradient {
 public:
  ChunkedGradient() = default;
  /// @throws remarl::Error when `chunks < 1` or `num_parameters < 0`.
  ChunkedGradient(Index num_parameters, int chunks) {
    REMARL_CHECK(chunks >= 1 && num_parameters >= 0, "remarl::ChunkedGradient: ", chunks, " chunks of ",
                 num_parameters, " parameters, expected chunks >= 1");
    chunk_grads_.assign(static_cast<std::size_t>(chunks), Vector::Zero(num_parameters));
  }

  [[nodiscard]] int chunks() const noexcept { return static_cast<int>(chunk_grads_.size()); }
  /// The last step's summed gradient, after clipping.
  [[nodiscard]] const Vector& gradient() const noexcept { return chunk_grads_[0]; }

  /// One step: `chunk_gradient(c, g)` adds chunk c's gradient into the zeroed `g` (a `Vector&`)
  /// for every chunk (in parallel on `pool`, or the calling thread when null); then
  /// `g = Σ_c g_c` in chunk order, clipped to `max_grad_norm`, and `optimizer.step(theta, g, lr)`.
  /// @return the pre-clip gradient norm (not finite when the gradient diverged).
  template <class ChunkFn>
  double step(ThreadPool* pool, ChunkFn&& chunk_gradient, Vector& theta, nn::Adam& optimizer, Scalar lr,
              double max_grad_norm) {
    Vector& g = sum(pool, chunk_gradient);
    // The clip's factor is applied inside Adam's pass (bit-identical to scaling, then stepping).
    double factor = 1.0;
    const double norm = nn::clip_grad_norm_factor({g}, max_grad_norm, factor);
    optimizer.step_scaled(theta, g, lr, static_cast<Scalar>(factor));
    return norm;
  }

  /// The first half of `step`: every chunk's gradient into its zeroed buffer (in parallel on
  /// `pool`), then `g = Σ_c g_c` in chunk order, not clipped. Returns g (writable: a caller that
  /// steps only part of θ, as HAPPO's per-agent optimisers do, clips and steps it itself).
  template <class ChunkFn>
  Vector& sum(ThreadPool* pool, ChunkFn&& chunk_gradient) {
    const auto n = static_cast<Index>(chunk_grads_.size());
    parallel_for(pool, n, [&](Index begin, Index end) {
      for (Index c = begin; c < end; ++c) {
        Vector& g = chunk_grads_[static_cast<std::size_t>(c)];
        g.setZero();
        chunk_gradient(c, g);
      }
    });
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
                  nn::Adam& optimizer, Scalar lr, double max_grad_norm, OnStep&& on_step) {
    for (int ep = 0; ep < epochs; ++ep)
      for (int mb = 0; mb < minibatches; ++mb)
        on_step(step(
            pool, [&](Index c, Vector& g) { chunk_gradient(ep, mb, c, g); }, theta, optimizer, lr, max_grad_norm));
  }

 private:
  std::vector<Vector> chunk_grads_{Vector()};  // [0] holds the last step's sum
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_CHUNKED_GRADIENT_HPP
