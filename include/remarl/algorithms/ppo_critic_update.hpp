// remarl/algorithms/ppo_critic_update.hpp — the PPO family's critic update: MAPPO's clipped value loss.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_CRITIC_UPDATE_HPP
#define REMARL_ALGORITHMS_PPO_CRITIC_UPDATE_HPP

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "remarl/algorithms/ppo_config.hpp"
#include "remarl/algorithms/ppo_feed_forward_path.hpp"
#include "remarl/algorithms/ppo_surrogate.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/objectives/ppo_loss.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The critic part of the PPO family, over a PpoPipeline `p` (ppo_pipeline.hpp) whose batch is
/// prepared: num_epochs × num_minibatches Adam steps of the critic on MAPPO's clipped value
/// loss, on the same minibatches as the actor, in `gradient_chunks` chunks summed in chunk order.

/// Critic gradient of chunk c of minibatch mb (epoch ep) into the zeroed grad.
template <class Pipe>
void ppo_critic_chunk(Pipe& p, int ep, int mb, Index c, Vector& grad) {
  const auto uc = static_cast<std::size_t>(c), uep = static_cast<std::size_t>(ep);
  const Block blk = p.chunk(c);
  const Index Sc = blk.end - blk.begin, M = p.mb_samples(), g = p.per_agent_values() ? p.N_ : 1;
  const Index off = (mb * M + blk.begin) * g, n_cols = Sc * g;
  const Index live = p.critic_mb_live_[p.mb_index(ep, mb)];
  const float w = live > 0 ? static_cast<float>(p.cfg_.vf_coef) / static_cast<float>(live) : 0.0f;
  const auto eps = static_cast<float>(p.cfg_.value_clip_eps);
  const auto& net = p.critic_.network();
  Matrix& dy_all = p.critic_dy_[uc];
  double loss = 0.0;
  const Index bs = detail::ppo_column_block(net, n_cols);
  for (Index j0 = 0; j0 < n_cols; j0 += bs) {  // fused per column block, as the actor's
    const Index nb = std::min(bs, n_cols - j0);
    auto& cc = p.critic_cache_[2 * uc + (nb < bs ? 1 : 0)];
    const Matrix& v = net.forward(p.critic_theta_, p.critic_x_[uep].middleCols(off + j0, nb), cc);
    auto dy = dy_all.middleCols(j0, nb);
    for (Index j = 0; j < nb; ++j) {
      const Index col = off + j0 + j;
      if (!p.critic_active_[uep](col)) {
        dy(0, j) = 0.0f;
        continue;
      }
      const ValueTerm<float> term = clipped_value_loss(v(0, j), p.vold_perm_[uep](col), p.ret_perm_[uep](col), eps);
      dy(0, j) = term.dloss_dv * w;
      loss += term.loss;
    }
    net.backward(p.critic_theta_, cc, dy, grad, nullptr);
  }
  p.chunk_stats_[uc].loss = loss;
}

/// Once per iteration, after the last level: the critic's epochs × minibatches.
template <class Pipe>
PpoCriticStats ppo_critic_update(Pipe& p) {
  REMARL_CHECK(p.batch_ != nullptr && p.prepared_, "remarl::PpoLearner::end_update: no prepared batch. Call "
               "set_batch(buffer) and begin_update() (Recursion::update does) first");
  PpoCriticStats stats;
  const auto lr = static_cast<Scalar>(p.schedule(p.cfg_.critic_lr, p.critic_iteration_));
  p.critic_step_.run_epochs(
      p.pool_.get(), p.cfg_.num_epochs, p.cfg_.num_minibatches,
      [&](int ep, int mb, Index c, Vector& g) { ppo_critic_chunk(p, ep, mb, c, g); }, p.critic_theta_,
      p.critic_adam_, lr, p.cfg_.max_grad_norm, [&](double norm) {
        p.critic_step_.share(p.chunk_stats_);
        stats.finite &= std::isfinite(norm);
        stats.grad_norm += norm;
        for (const PpoChunkStats& cs : p.chunk_stats_) stats.value_loss += cs.loss;
      });
  const double steps = static_cast<double>(p.cfg_.num_epochs) * p.cfg_.num_minibatches;
  stats.grad_norm /= steps;
  stats.value_loss /= std::max<double>(1.0, static_cast<double>(p.critic_live_) * p.cfg_.num_epochs);
  stats.finite &= std::isfinite(stats.value_loss);
  ++p.critic_iteration_;
  p.prepared_ = false;
  return stats;
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_CRITIC_UPDATE_HPP
