// remarl/algorithms/ppo_sequence_path.hpp — the PPO family's data path for a recurrent (sequence) actor.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_SEQUENCE_PATH_HPP
#define REMARL_ALGORITHMS_PPO_SEQUENCE_PATH_HPP

#include <algorithm>
#include <cstddef>
#include <vector>

#include "remarl/algorithms/minibatch_layout.hpp"
#include "remarl/algorithms/ppo_config.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/categorical.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The PPO family's data path (algorithms/ppo_feed_forward_path.hpp describes the part) for a
/// recurrent actor, a SequenceNetwork (docs/algorithms/remappo.md#recurrent). The rollout stores
/// the actors' hidden state at the start of every sequence of L = sequence_length steps; each
/// epoch shuffles whole sequences (copy e, sequence q, all N agents) into the minibatches with a
/// second MinibatchLayout (a "sample" is a sequence, q·E + e; its "agents" the N·L agent-steps),
/// drawn after the critic's; the actor's log π' and a level's log π^(k−1) are recomputed by
/// running the actor over each sequence from its stored state, with the GRU's reset mask at the
/// episode starts inside it; the gradient is backpropagation through the whole sequence.
/// Discrete actions only. The critic stays on the pipeline's per-sample layout.
template <class ActorNet>
class PpoSequencePath {
 public:
  static constexpr bool kRecurrent = true;

  PpoSequencePath() = default;
  /// @throws remarl::Error for continuous actions, or minibatches / chunks that do not hold
  /// whole sequences.
  explicit PpoSequencePath(const PpoConfig& cfg) {
    constexpr const char* w = "remarl::RecurrentPpoLearner: ";
    REMARL_CHECK(cfg.n_actions > 0, w, "action_dim is ", cfg.action_dim,
                 "; the recurrent actor supports discrete actions only (n_actions > 0). Use PpoLearner "
                 "(feed-forward) for continuous actions");
    L_ = cfg.sequence_length > 0 ? cfg.sequence_length : cfg.num_steps;
    const Index units = cfg.num_envs * (cfg.num_steps / L_);
    REMARL_CHECK(units % cfg.num_minibatches == 0, w, "num_minibatches (", cfg.num_minibatches,
                 ") does not divide the ", units, " sequences of an iteration (num_envs ", cfg.num_envs,
                 " x num_steps / sequence_length = ", cfg.num_steps / L_,
                 "); minibatches hold whole sequences, choose a divisor");
    REMARL_CHECK(cfg.gradient_chunks <= units / cfg.num_minibatches, w, "gradient_chunks is ",
                 cfg.gradient_chunks, ", expected in [1, sequences per minibatch = ", units / cfg.num_minibatches,
                 "] (a chunk holds whole sequences)");
    layout_ = MinibatchLayout(units, cfg.num_agents * L_, cfg.num_minibatches, cfg.gradient_chunks, cfg.num_epochs);
  }

  /// L, steps per training sequence.
  [[nodiscard]] Index sequence_length() const noexcept { return L_; }
  /// The sequence layout (a "sample" is a sequence, q·E + e; valid after the pipeline's prepare).
  [[nodiscard]] const MinibatchLayout& sequence_layout() const noexcept { return layout_; }
  /// Epoch ep's map from actor layout column to buffer agent column.
  [[nodiscard]] const std::vector<Index>& source(int ep) const { return src_.at(static_cast<std::size_t>(ep)); }

  template <class Pipe>
  void allocate(const Pipe& p, Index cols) {
    const auto E = static_cast<std::size_t>(p.cfg_.num_epochs);
    h0_.assign(E, Matrix::Zero(p.actor_.network().hidden_size(), layout_.samples() * p.N_));
    resets_.assign(E, Flags::Zero(cols));
    src_.assign(E, std::vector<Index>(static_cast<std::size_t>(cols), 0));
  }
  /// Actor columns of gradient chunk c: N agents × L steps × its sequences.
  template <class Pipe>
  [[nodiscard]] Index chunk_columns(const Pipe& p, Index c) const noexcept {
    const Block b = layout_.chunk(c);
    return p.N_ * L_ * (b.end - b.begin);
  }
  /// The sequence minibatches of the iteration, drawn after the critic's sample permutations.
  void shuffle(Rng& rng) { layout_.shuffle(rng); }

  // ---- the gather: the pipeline's per-sample loop writes the critic's columns only ----
  template <class Pipe>
  static void begin_minibatch(Pipe& /*p*/, Index* /*agent_live*/) {}
  template <class Pipe>
  static void write_sample(Pipe& /*p*/, std::size_t /*uep*/, Index /*dst*/, Index /*src*/, Index /*i*/,
                           Index /*e*/, Index /*t*/, Index& /*live*/, Index* /*agent_live*/) {}
  template <class Pipe>
  static void end_minibatch(Pipe& /*p*/, int /*ep*/, int /*mb*/, Index /*live*/) {}

  /// Gathers epoch ep's sequence minibatches (layout_: a sequence is copy e's
  /// steps [q·L, (q+1)·L) for all N agents, unit u = q·E + e). Within chunk c (sequences
  /// [b, b + Sc) of the minibatch) the actor columns are, for sequence slot ul and step t,
  ///   shared actor:   chunk column + (t·N + i)·Sc + ul   (step t's B = N·Sc columns contiguous)
  ///   unshared actor: chunk column + (i·L + t)·Sc + ul   (agent i's L·Sc columns, B = Sc, contiguous)
  /// so each network's block is time-major as nn::Gru wants it. h0_ holds each sequence's stored
  /// state at column mb·M·N + N·b + i·Sc + ul, resets_ the flag "an episode starts at this step"
  /// (t > 0 and the copy's episode ended at the step before), src_ the buffer column.
  template <class Pipe>
  void end_epoch(Pipe& p, int ep) {
    const RolloutBuffer& b = *p.batch_;
    const Index E = p.cfg_.num_envs, N = p.N_, L = L_, NL = N * L, M = layout_.minibatch_samples();
    const auto uep = static_cast<std::size_t>(ep);
    const std::vector<Index>& perm = layout_.permutation(ep);
    std::vector<Index>& src_map = src_[uep];
    for (int mb = 0; mb < p.cfg_.num_minibatches; ++mb) {
      Index live = 0;
      Index* agent_live = &p.agent_mb_live_[p.mb_index(ep, mb) * static_cast<std::size_t>(N)];
      std::fill(agent_live, agent_live + N, Index{0});
      for (Index c = 0; c < layout_.chunks(); ++c) {
        const Block blk = layout_.chunk(c);
        const Index Sc = blk.end - blk.begin, col0 = layout_.chunk_column(mb, static_cast<int>(c));
        const Index h0col0 = mb * M * N + N * blk.begin;
        for (Index qs = blk.begin; qs < blk.end; ++qs) {
          const Index u = perm[static_cast<std::size_t>(mb * M + qs)], q = u / E, e = u % E, ul = qs - blk.begin;
          for (Index i = 0; i < N; ++i) h0_[uep].col(h0col0 + i * Sc + ul) = b.hidden_states.col(u * N + i);
          for (Index t = 0; t < L; ++t) {
            const Index tg = q * L + t;
            const bool reset = t > 0 && (b.terminated(e, tg - 1) != 0 || b.truncated(e, tg - 1) != 0);
            for (Index i = 0; i < N; ++i) {
              const Index src = (tg * E + e) * N + i;
              const Index v = p.cfg_.share_actor ? t * N + i : i * L + t;
              const Index dst = col0 + v * Sc + ul;
              p.actor_.write_input(p.x_[uep].col(dst), b.observations.col(src), i);
              p.act_[uep](dst) = b.actions(src);
              p.masks_[uep].col(dst) = b.action_masks.col(src);
              p.logp_old_[uep](dst) = b.log_probs(src);
              p.active_[uep](dst) = b.active(src);
              p.adv_perm_[uep](dst) = p.per_agent_values() ? p.adv_(e * N + i, tg) : p.adv_(e, tg);
              resets_[uep](dst) = reset ? 1 : 0;
              src_map[static_cast<std::size_t>(dst)] = src;
              live += b.active(src) ? 1 : 0;
              agent_live[i] += b.active(src) ? 1 : 0;
            }
          }
        }
      }
      p.normalize_minibatch_advantages(ep, mb, M * NL);
      p.mb_live_[p.mb_index(ep, mb)] = live;
    }
  }

  /// `out(j) = in(source(j))` for the actor's layout of epoch ep (buffer order → layout order).
  template <class Pipe>
  void gather(const Pipe& /*p*/, int ep, const Vector& in, Vector& out) const {
    const std::vector<Index>& src = src_[static_cast<std::size_t>(ep)];
    for (std::size_t j = 0; j < src.size(); ++j) out(static_cast<Index>(j)) = in(src[j]);
  }
  /// The inverse of gather (layout order → buffer order).
  template <class Pipe>
  void scatter(const Pipe& /*p*/, int ep, const Vector& in, Vector& out) const {
    const std::vector<Index>& src = src_[static_cast<std::size_t>(ep)];
    for (std::size_t j = 0; j < src.size(); ++j) out(src[j]) = in(static_cast<Index>(j));
  }

  /// Where network k's sequences of chunk c of minibatch mb lie.
  struct SequenceBlock {
    Index off;     ///< first actor column (the pipeline's x_, act_, ... of the epoch)
    Index cols;    ///< its columns: L steps × batch
    Index batch;   ///< B, sequences run side by side (N·Sc shared, Sc unshared)
    Index h0_col;  ///< first column of their initial states in h0_
    Index local;   ///< first column within the chunk's workspaces
  };
  template <class Pipe>
  [[nodiscard]] SequenceBlock sequence_block(const Pipe& p, int mb, Index c, Index k) const {
    const Block blk = layout_.chunk(c);
    const Index Sc = blk.end - blk.begin, L = L_, M = layout_.minibatch_samples();
    const Index B = p.cfg_.share_actor ? p.N_ * Sc : Sc, local = p.cfg_.share_actor ? 0 : k * L * Sc;
    return {.off = layout_.chunk_column(mb, static_cast<int>(c)) + local,
            .cols = B * L,
            .batch = B,
            .h0_col = mb * M * p.N_ + p.N_ * blk.begin + (p.cfg_.share_actor ? 0 : k * Sc),
            .local = local};
  }
  /// The actor's outputs over one sequence block of epoch ep under network
  /// parameters `params` (forward through time from the stored states, resets inside).
  template <class Pipe, class Params>
  const Matrix& sequence_forward(const Pipe& p, std::size_t uep, const SequenceBlock& sb, const Params& params,
                                 typename Pipe::ChunkWork& wk, typename ActorNet::Cache& cc) const {
    if (wk.resets.rows() != sb.batch || wk.resets.cols() != L_) wk.resets.resize(sb.batch, L_);
    for (Index t = 0; t < L_; ++t)
      for (Index j = 0; j < sb.batch; ++j) wk.resets(j, t) = resets_[uep](sb.off + t * sb.batch + j);
    return p.actor_.network().forward(params, p.x_[uep].middleCols(sb.off, sb.cols),
                                      h0_[uep].middleCols(sb.h0_col, sb.batch), wk.resets, cc);
  }

  /// Network k's sequences of chunk c of minibatch mb (epoch uep) at once: forward through time
  /// from the stored states, `loss(off, cols, local, y, cat)` for every step, then
  /// backpropagation through time into g_k.
  template <class Pipe, class Params, class Grad, class Loss>
  void chunk_pass(Pipe& p, std::size_t uep, int mb, Index c, Index k, const Params& theta_k, Grad&& g_k,
                  typename Pipe::ChunkWork& wk, Loss&& loss) const {
    const SequenceBlock sb = sequence_block(p, mb, c, k);
    typename ActorNet::Cache& cc = p.cache(c, k, false);
    const Matrix& y = sequence_forward(p, uep, sb, theta_k, wk, cc);
    loss(sb.off, sb.cols, sb.local, y, wk.cat);
    p.actor_.network().backward(theta_k, cc, wk.dy.middleCols(sb.local, sb.cols), g_k, nullptr, nullptr);
  }

  /// log π(a|τ) under `params` over the whole batch, each sequence re-run from its stored state
  /// (epoch-0 sequence layout), into `p.logp_prev_buf_` in buffer order (every network, or only
  /// network `only_net` when >= 0).
  template <class Pipe>
  void log_probs(Pipe& p, const Vector& params, Index only_net) const {
    parallel_for(p.pool_.get(), p.cfg_.gradient_chunks, [&](Index begin, Index end) {
      for (Index c = begin; c < end; ++c) {
        auto& wk = p.work_[static_cast<std::size_t>(c)];
        for (int mb = 0; mb < p.cfg_.num_minibatches; ++mb)
          for (Index k = 0; k < p.nets(); ++k) {
            if (only_net >= 0 && k != only_net) continue;
            const SequenceBlock sb = sequence_block(p, mb, c, k);
            const Matrix& y = sequence_forward(p, 0, sb, p.actor_.parameters(params, k), wk, p.cache(c, k, false));
            wk.cat.compute(y, p.masks_[0].middleCols(sb.off, sb.cols));
            wk.cat.log_prob(p.act_[0].segment(sb.off, sb.cols), p.logp_prev_.segment(sb.off, sb.cols));
          }
      }
    });
    scatter(p, 0, p.logp_prev_, p.logp_prev_buf_);
  }

 private:
  Index L_ = 0;
  MinibatchLayout layout_;
  // Per epoch: the sequences' stored initial states, reset flags and buffer columns.
  std::vector<Matrix> h0_;
  std::vector<Flags> resets_;
  std::vector<std::vector<Index>> src_;
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_SEQUENCE_PATH_HPP
