// remarl/algorithms/ppo_feed_forward_path.hpp — the PPO family's data path for a feed-forward actor.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_FEED_FORWARD_PATH_HPP
#define REMARL_ALGORITHMS_PPO_FEED_FORWARD_PATH_HPP

#include <algorithm>
#include <cstddef>
#include <vector>

#include "remarl/algorithms/minibatch_layout.hpp"
#include "remarl/algorithms/ppo_config.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/gaussian.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {
/// Columns per fused forward → loss → backward step: the network's column block, so a block's
/// activations are still in L2 when its backward runs (docs/algorithms/remappo.md#speed).
template <class Net>
[[nodiscard]] Index ppo_column_block(const Net& net, Index n_cols) noexcept {
  Index b = 0;  // a network without batch_block(): the whole batch at once
  if constexpr (requires { net.batch_block(); }) b = static_cast<Index>(net.batch_block());
  return b == 0 || b >= n_cols ? std::max<Index>(n_cols, 1) : b;
}
}  // namespace detail

/// A *data path* is the part of PpoPipeline that knows the actor network's kind: how the batch
/// is laid out for the actor (per sample, or in whole sequences), how one gradient chunk's
/// columns run through the actor (`chunk_pass`), and the log-probabilities of a whole batch
/// (`log_probs`). PpoPipeline takes it as a template parameter (PpoDataPathFor picks it from
/// the network's concept); the other data path is algorithms/ppo_sequence_path.hpp.
///
/// This one is for a feed-forward actor (a Network): the actor's columns follow the sample
/// layout of MinibatchLayout (minibatch, chunk, agent, sample), written sample by sample in the
/// pipeline's gather loop, and each chunk runs its columns in the network's column blocks.
class PpoFeedForwardPath {
 public:
  static constexpr bool kRecurrent = false;

  PpoFeedForwardPath() = default;
  explicit PpoFeedForwardPath(const PpoConfig& /*config*/) {}

  [[nodiscard]] static Index sequence_length() noexcept { return 0; }
  template <class Pipe>
  void allocate(const Pipe& /*p*/, Index /*cols*/) {}
  /// Actor columns of gradient chunk c: N agents × its samples.
  template <class Pipe>
  [[nodiscard]] Index chunk_columns(const Pipe& p, Index c) const noexcept {
    const Block b = p.chunk(c);
    return p.N_ * (b.end - b.begin);
  }
  void shuffle(Rng& /*rng*/) {}

  // ---- the gather (PpoPipeline::gather_epoch calls these) ----
  template <class Pipe>
  static void begin_minibatch(Pipe& p, Index* agent_live) {
    std::fill(agent_live, agent_live + p.N_, Index{0});
  }
  /// Writes the actor's column `dst` of epoch uep from buffer column `src` (sample s = t·E + e, agent i).
  template <class Pipe>
  static void write_sample(Pipe& p, std::size_t uep, Index dst, Index src, Index i, Index e, Index t, Index& live,
                           Index* agent_live) {
    const RolloutBuffer& b = *p.batch_;
    const Index N = p.N_;
    p.actor_.write_input(p.x_[uep].col(dst), b.observations.col(src), i);
    if (p.discrete_) {
      p.act_[uep](dst) = b.actions(src);
      p.masks_[uep].col(dst) = b.action_masks.col(src);
    } else {
      p.act_cont_[uep].col(dst) = b.continuous_actions.col(src);
    }
    p.logp_old_[uep](dst) = b.log_probs(src);
    p.active_[uep](dst) = b.active(src);
    p.adv_perm_[uep](dst) = p.per_agent_values() ? p.adv_(e * N + i, t) : p.adv_(e, t);
    live += b.active(src) ? 1 : 0;
    agent_live[i] += b.active(src) ? 1 : 0;
  }
  template <class Pipe>
  static void end_minibatch(Pipe& p, int ep, int mb, Index live) {
    p.normalize_minibatch_advantages(ep, mb, p.mb_samples() * p.N_);
    p.mb_live_[p.mb_index(ep, mb)] = live;
  }
  template <class Pipe>
  void end_epoch(Pipe& /*p*/, int /*ep*/) {}

  /// `out(j) = in(source(j))` for the actor's layout of epoch ep (buffer order → layout order).
  template <class Pipe>
  void gather(const Pipe& p, int ep, const Vector& in, Vector& out) const {
    p.layout_.gather(ep, in, out);
  }
  /// The inverse of gather (layout order → buffer order).
  template <class Pipe>
  void scatter(const Pipe& p, int ep, const Vector& in, Vector& out) const {
    p.layout_.scatter(ep, in, out);
  }

  /// Network k's columns of chunk c of minibatch mb (epoch uep) under its parameters theta_k:
  /// forward, `loss(off, nb, local, y, cat)` (writes ∂L/∂y into the chunk's dy), backward into
  /// g_k, one column block at a time (the block's activations stay in cache); dθ accumulates
  /// block by block in column order, as one whole-chunk backward would.
  template <class Pipe, class Params, class Grad, class Loss>
  void chunk_pass(Pipe& p, std::size_t uep, int mb, Index c, Index k, const Params& theta_k, Grad&& g_k,
                  typename Pipe::ChunkWork& wk, Loss&& loss) const {
    const auto& net = p.actor_.network();
    const Block blk = p.chunk(c);
    const Index Sc = blk.end - blk.begin;
    const Index col0 = p.layout_.chunk_column(mb, c);
    const Index n_cols = p.cfg_.share_actor ? p.N_ * Sc : Sc;
    const Index local0 = p.cfg_.share_actor ? 0 : k * Sc;
    const Index bs = detail::ppo_column_block(net, n_cols);
    for (Index j0 = 0; j0 < n_cols; j0 += bs) {
      const Index nb = std::min(bs, n_cols - j0), off = col0 + local0 + j0;
      auto& cc = p.cache(c, k, nb < bs);
      const Matrix& y = net.forward(theta_k, p.x_[uep].middleCols(off, nb), cc);
      loss(off, nb, local0 + j0, y, nb < bs ? wk.cat_tail : wk.cat);
      net.backward(theta_k, cc, wk.dy.middleCols(local0 + j0, nb), g_k, nullptr);
    }
  }

  /// log π(a|o) under actor parameters `params` over the whole batch (epoch-0 layout), into
  /// `p.logp_prev_buf_` in buffer order (every network, or only network `only_net` when >= 0:
  /// the other agents' entries are then stale and must not be read).
  template <class Pipe>
  void log_probs(Pipe& p, const Vector& params, Index only_net) const {
    const Index chunks = p.cfg_.gradient_chunks, N = p.N_;
    const auto& net = p.actor_.network();
    parallel_for(p.pool_.get(), chunks, [&](Index begin, Index end) {
      for (Index c = begin; c < end; ++c) {
        const Block blk = p.chunk(c);
        const Index Sc = blk.end - blk.begin;
        auto& wk = p.work_[static_cast<std::size_t>(c)];
        for (int mb = 0; mb < p.cfg_.num_minibatches; ++mb) {
          const Index col0 = p.layout_.chunk_column(mb, c);
          for (Index k = 0; k < p.nets(); ++k) {
            if (only_net >= 0 && k != only_net) continue;
            const Index n_cols = p.cfg_.share_actor ? N * Sc : Sc;
            const Index off0 = col0 + (p.cfg_.share_actor ? 0 : k * Sc);
            const Index bs = detail::ppo_column_block(net, n_cols);
            for (Index j0 = 0; j0 < n_cols; j0 += bs) {
              const Index nb = std::min(bs, n_cols - j0), off = off0 + j0;
              const Matrix& y =
                  net.forward(p.actor_.parameters(params, k), p.x_[0].middleCols(off, nb), p.cache(c, k, nb < bs));
              if (p.discrete_) {
                nn::Categorical& cat = nb < bs ? wk.cat_tail : wk.cat;
                cat.compute(y, p.masks_[0].middleCols(off, nb));
                cat.log_prob(p.act_[0].segment(off, nb), p.logp_prev_.segment(off, nb));
              } else {
                nn::Gaussian::log_prob(y, p.actor_.log_std(params, k), p.act_cont_[0].middleCols(off, nb),
                                       p.logp_prev_.segment(off, nb));
              }
            }
          }
        }
      }
    });
    p.layout_.scatter(0, p.logp_prev_, p.logp_prev_buf_);
  }
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_FEED_FORWARD_PATH_HPP
