// remarl/algorithms/minibatch_layout.hpp — epochs × minibatches × chunks: where each sample's columns go.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_MINIBATCH_LAYOUT_HPP
#define REMARL_ALGORITHMS_MINIBATCH_LAYOUT_HPP

#include <cstddef>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Where a learner's gathered copy of a batch puts each sample, for every epoch.
///
/// A batch has `S` samples of `N` agents each; buffer agent column `s·N + i` is (sample s,
/// agent i). Each epoch draws a permutation (Fisher–Yates, one Rng, epochs in order); epoch
/// `ep`'s minibatch `mb` holds samples `perm[mb·M, (mb+1)·M)`, `M = S / minibatches`. A
/// minibatch is split into `chunks` fixed column chunks (`static_block(M, chunks, c)`; a number
/// fixed by the config, never by the thread count, so gradients summed in chunk order do not
/// depend on threads). Within chunk c (samples `[b, e)`, `Sc = e − b`) the agent columns are
/// agent-major:
///
///     agent column of (mb, q, i) = mb·M·N + N·b + i·Sc + (q − b)        (q in [b, e))
///     sample column of (mb, q)   = mb·M + q
///
/// so agent i's columns of a chunk are contiguous (an unshared actor runs one forward per
/// agent on them) and a chunk is one contiguous column block. `source(ep)[j]` is the buffer
/// agent column of layout agent column j.
class MinibatchLayout {
 public:
  MinibatchLayout() = default;
  /// @throws remarl::Error when `minibatches` does not divide `samples`, or `chunks` is not in [1, M].
  MinibatchLayout(Index samples, Index agents, int minibatches, int chunks, int epochs)
      : S_(samples), N_(agents), minibatches_(minibatches), chunks_(chunks) {
    REMARL_CHECK(samples >= 1 && agents >= 1 && epochs >= 1 && minibatches >= 1 && samples % minibatches == 0,
                 "remarl::MinibatchLayout: ", samples, " samples, ", agents, " agents, ", epochs, " epochs, ",
                 minibatches, " minibatches; expected all >= 1 and minibatches dividing the samples");
    REMARL_CHECK(chunks >= 1 && chunks <= samples / minibatches, "remarl::MinibatchLayout: ", chunks,
                 " chunks, expected in [1, samples per minibatch = ", samples / minibatches, "]");
    perms_.assign(static_cast<std::size_t>(epochs), std::vector<Index>(static_cast<std::size_t>(S_)));
    src_.assign(static_cast<std::size_t>(epochs), std::vector<Index>(static_cast<std::size_t>(S_ * N_)));
  }

  [[nodiscard]] Index samples() const noexcept { return S_; }
  [[nodiscard]] Index agents() const noexcept { return N_; }
  [[nodiscard]] int epochs() const noexcept { return static_cast<int>(perms_.size()); }
  [[nodiscard]] int minibatches() const noexcept { return minibatches_; }
  [[nodiscard]] int chunks() const noexcept { return chunks_; }
  /// Samples per minibatch (M).
  [[nodiscard]] Index minibatch_samples() const noexcept { return S_ / minibatches_; }
  /// Sample range [begin, end) of chunk c within a minibatch.
  [[nodiscard]] Block chunk(Index c) const noexcept {
    return static_block(minibatch_samples(), chunks_, static_cast<int>(c));
  }
  /// First agent column of chunk c of minibatch mb (its columns are `N·Sc` from there).
  [[nodiscard]] Index chunk_column(int mb, Index c) const noexcept {
    return mb * minibatch_samples() * N_ + N_ * chunk(c).begin;
  }

  /// Draws every epoch's permutation from `rng` (epochs in order) and fills the source maps.
  void shuffle(Rng& rng) {
    for (std::size_t ep = 0; ep < perms_.size(); ++ep) {
      std::vector<Index>& perm = perms_[ep];
      for (Index s = 0; s < S_; ++s) perm[static_cast<std::size_t>(s)] = s;
      for (Index s = S_ - 1; s > 0; --s)  // Fisher-Yates
        std::swap(perm[static_cast<std::size_t>(s)],
                  perm[static_cast<std::size_t>(rng.below(static_cast<std::uint64_t>(s + 1)))]);
      std::vector<Index>& src = src_[ep];
      for (int mb = 0; mb < minibatches_; ++mb)
        for_each_sample(static_cast<int>(ep), mb, 0, [&](const Slot& slot) {
          for (Index i = 0; i < N_; ++i)
            src[static_cast<std::size_t>(slot.agent_column + i * slot.agent_stride)] = slot.sample * N_ + i;
        });
    }
  }

  /// Epoch ep's sample permutation (valid after shuffle).
  [[nodiscard]] const std::vector<Index>& permutation(int ep) const { return perms_.at(static_cast<std::size_t>(ep)); }
  /// Epoch ep's map: layout agent column → buffer agent column (valid after shuffle).
  [[nodiscard]] const std::vector<Index>& source(int ep) const { return src_.at(static_cast<std::size_t>(ep)); }

  /// Where one sample of a minibatch goes.
  struct Slot {
    Index sample;         ///< s: the sample's index in the batch (buffer sample column)
    Index sample_column;  ///< its layout column for per-sample data (V(s) inputs)
    Index agent_column;   ///< layout column of agent 0; agent i at agent_column + i·agent_stride
    Index agent_stride;   ///< Sc, the chunk's sample count
    Index ahead;          ///< the sample `lookahead` places later in the same chunk, or -1 (to prefetch)
  };

  /// Calls `f(slot)` for every sample of minibatch mb of epoch ep, chunk by chunk in column order.
  template <class F>
  void for_each_sample(int ep, int mb, Index lookahead, F&& f) const {
    const std::vector<Index>& perm = perms_[static_cast<std::size_t>(ep)];
    const Index M = minibatch_samples();
    for (Index c = 0; c < chunks_; ++c) {
      const Block blk = chunk(c);
      const Index Sc = blk.end - blk.begin;
      for (Index q = blk.begin; q < blk.end; ++q) {
        const Index ahead =
            lookahead > 0 && q + lookahead < blk.end ? perm[static_cast<std::size_t>(mb * M + q + lookahead)] : -1;
        f(Slot{perm[static_cast<std::size_t>(mb * M + q)], mb * M + q, mb * M * N_ + N_ * blk.begin + (q - blk.begin),
               Sc, ahead});
      }
    }
  }

  /// `out(j) = in(source(ep)[j])`: a per-agent-column vector in buffer order, gathered into
  /// epoch ep's layout.
  void gather(int ep, const Vector& in, Vector& out) const {
    const std::vector<Index>& src = source(ep);
    for (std::size_t j = 0; j < src.size(); ++j) out(static_cast<Index>(j)) = in(src[j]);
  }
  /// `out(source(ep)[j]) = in(j)`: the inverse of gather (layout order back to buffer order).
  void scatter(int ep, const Vector& in, Vector& out) const {
    const std::vector<Index>& src = source(ep);
    for (std::size_t j = 0; j < src.size(); ++j) out(src[j]) = in(static_cast<Index>(j));
  }

 private:
  Index S_ = 0, N_ = 1;
  int minibatches_ = 1, chunks_ = 1;
  std::vector<std::vector<Index>> perms_, src_;
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_MINIBATCH_LAYOUT_HPP
