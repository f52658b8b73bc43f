// remarl/algorithms/happo.hpp — HappoLearner: HAPPO's sequential per-agent PPO update (Kuba et al. 2022).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_HAPPO_HPP
#define REMARL_ALGORITHMS_HAPPO_HPP

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/algorithms/per_agent_adam.hpp"
#include "remarl/algorithms/ppo_checkpoint.hpp"
#include "remarl/algorithms/ppo_family_learner.hpp"
#include "remarl/algorithms/ppo_pipeline.hpp"
#include "remarl/algorithms/ppo_surrogate.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/mlp.hpp"

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// HAPPO (Kuba et al., "Trust Region Policy Optimisation in Multi-Agent Reinforcement Learning",
/// ICLR 2022; the HARL algorithms): the PPO learner with a *sequential* actor update. Each
/// iteration draws a random agent order i_1..i_N (from its own Rng stream, part of State and of
/// the checkpoint); agent i_m takes num_epochs × num_minibatches Adam steps on
///
///   L_m(θ_m) = −mean_t M_t · min(ρ_t A_t, clip(ρ_t, 1−ε, 1+ε) A_t),   ρ_t = π_{θ_m}(a_m|o_m)/π_old(a_m|o_m),
///
/// where the weight M_t = Π_{l<m} π_new_{i_l}(a_{i_l}|o_{i_l}) / π_old_{i_l}(a_{i_l}|o_{i_l}) is
/// the product of the already-updated agents' ratios on the stored actions (a constant: no
/// gradient flows into it). After agent i_m's epochs, M takes on its new ratio. The critic is
/// updated once per iteration (`end_update`, PPO's). docs/algorithms/happo.md derives it and
/// states every choice; in brief:
///
/// - **Per-agent actors, per-agent optimisers.** HAPPO needs non-shared actors
///   (`PpoConfig::share_actor = false`, checked); each agent has its own Adam and its own
///   gradient-norm clip (max_grad_norm), as HARL's per-agent actor objects do.
/// - **Everything else is PPO's**, the PPO family's pipeline (PpoPipeline): GAE on the team reward with the
///   critic's stored values, one minibatch layout per iteration shared by every agent (and every
///   level), per-minibatch advantage normalisation, the per-agent loss a mean over that agent's
///   live columns, the entropy bonus, the lr schedule, the clipped value loss.
/// - **M in log space**: log M = Σ_{l<m} (log π_new − log π_old), as ImportanceRatio's non-self
///   factor of `logp_cur` (dead agents contribute 0), exponentiated once (clamped at ±30).
/// - **Recursion<K, HappoLearner>** (a "ReHAPPO", our extension): at level k >= 2 the agents not
///   yet updated in this level's sequence play their level-(k−1) policies instead of π_old, so
///   M_t = Π_{l<m} π_new/π_old · Π_{l>m} π^(k−1)/π_old: Gauss–Seidel within a level, Jacobi
///   across levels. At level 1 this is HAPPO exactly.
///
/// With one agent HAPPO is PPO: the weight is exactly 1 and every step is PpoLearner's on an
/// unshared actor, bit for bit (tests/happo_learner_test.cpp).
///
/// `update()` returns PpoStats (means over the agents of each agent's statistics; nonfinite and
/// clamped counts summed; max_abs_log_factor the largest |log M| seen), so every PPO runner and
/// report reads it unchanged.
///
/// `HappoUpdate` is the update rule; `BasicHappoLearner<A, C>` is `PpoFamilyLearner<A, C,
/// HappoUpdate>` (algorithms/ppo_family_learner.hpp), which adds the pipeline's data, critic,
/// rollout policy and accessors, and the rule's `last_order()`, `agent_optimizer(i)` and
/// `actor_steps_per_level()`.
template <class Pipe>
class HappoUpdate {
 public:
  /// The snapshot Recursion restores before each level: PPO's (actor, its unused joint Adam,
  /// iteration, shuffle RNG) plus every agent's Adam and the order RNG.
  struct State {
    typename Pipe::State ppo;
    PerAgentAdam::State agent_adam;
    Rng::State order_rng{};
    std::uint64_t order_seed = 0;
  };
  using Stats = PpoStats;
  static constexpr bool kContinuousActions = true;

  /// @throws remarl::Error when `config.share_actor` is true.
  static const PpoConfig& checked(const PpoConfig& config, const NoPpoRuleSettings& /*settings*/) {
    REMARL_CHECK(!config.share_actor, "remarl::HappoLearner: share_actor is true, expected false: HAPPO updates "
                 "each agent's own actor in turn (Kuba et al. 2022). Set PpoConfig::share_actor = false");
    return config;
  }
  HappoUpdate(const Pipe& p, const NoPpoRuleSettings& /*settings*/)
      : agent_adam_(p.N_, p.actor_.network_parameters(), p.actor_.log_std_offset(0),
                    p.actor_.has_log_std() ? p.cfg_.action_dim : 0, Pipe::adam_config(p.cfg_.lr, p.cfg_.adam_eps)),
        order_rng_(Rng::stream(p.cfg_.seed, kOrderStream)),
        order_(static_cast<std::size_t>(p.N_)) {
    std::iota(order_.begin(), order_.end(), Index{0});
    logp_cur_.setZero(p.samples() * p.N_);
  }

  // ---- Learner contract ------------------------------------------------------------------

  /// The snapshot written into `out`'s existing storage (PpoPipeline::save_state).
  void save_state(const Pipe& p, State& out) const {
    p.save_state(out.ppo);
    agent_adam_.state_into(out.agent_adam);
    out.order_rng = order_rng_.state();
    out.order_seed = order_rng_.seed();
  }
  void restore(Pipe& p, const State& s) {
    REMARL_CHECK(s.agent_adam.size() == static_cast<std::size_t>(agent_adam_.agents()),
                 "remarl::HappoLearner::restore: the state has ", s.agent_adam.size(), " agent optimisers, expected ",
                 agent_adam_.agents());
    p.restore(s.ppo);
    agent_adam_.restore(s.agent_adam);
    order_rng_.set_state(s.order_rng, s.order_seed);
  }

  /// Level `level` (>= 1) of HAPPO's sequential update: a fresh random order, then every agent's
  /// epochs in turn, weighted by M (class comment). At level >= 2 the not-yet-updated agents
  /// play `respond_to` (the level-(k−1) actors). @throws remarl::Error without data, when
  /// `level < 1` or `respond_to` has the wrong size.
  PpoStats update(Pipe& p, const Vector& respond_to, int level) {
    p.check_and_prepare(respond_to, level, "remarl::HappoLearner::update",
                   " (1 = HAPPO, k >= 2: the not-yet-updated agents play the level-(k-1) actors)");
    const Index N = p.N_;
    // The agent order: Fisher–Yates on the order stream (one draw per position).
    std::iota(order_.begin(), order_.end(), Index{0});
    for (Index m = N - 1; m > 0; --m)
      std::swap(order_[static_cast<std::size_t>(m)],
                order_[static_cast<std::size_t>(order_rng_.below(static_cast<std::uint64_t>(m + 1)))]);
    // log π_cur per agent column (buffer order): the behaviour policy at level 1, the
    // level-(k−1) actors at level k >= 2; agent i_m's entries become π_new after its epochs.
    if (level == 1) {
      logp_cur_ = p.batch_->log_probs;
    } else {
      p.forward_log_probs(respond_to);
      logp_cur_ = p.logp_prev_buf_;
    }
    const auto lr = static_cast<Scalar>(p.schedule(p.cfg_.lr, p.iteration_));
    PpoStats total;
    const SelfClipSurrogate sur = sequential_weight_surrogate(p.cfg_.clip_eps);  // Kuba et al.'s M
    for (Index pos = 0; pos < N; ++pos) {
      const Index m = order_[static_cast<std::size_t>(pos)];
      PpoStats st;
      // M = 1 exactly for the first agent of level 1 (no pass); else log M from logp_cur.
      p.factor_is_one_ = (level == 1 && pos == 0);
      if (!p.factor_is_one_) st.max_abs_log_factor = p.log_factor_from(logp_cur_, st.nonfinite);
      Index live = 0;
      for (Index ep = 0; ep < p.cfg_.num_epochs; ++ep)
        for (int mb = 0; mb < p.cfg_.num_minibatches; ++mb)
          live += p.agent_mb_live_[p.mb_index(static_cast<int>(ep), mb) * static_cast<std::size_t>(N) +
                                   static_cast<std::size_t>(m)];
      live /= p.cfg_.num_epochs;
      p.run_actor_epochs(st, live, [&](int ep, int mb) { return agent_step(p, sur, m, ep, mb, lr); });
      // M takes on i_m's new ratio: log π_new(a_m|o_m) into logp_cur (not needed after the last).
      if (pos + 1 < N) {
        p.forward_log_probs(p.theta_, m);
        for (Index s = 0; s < logp_cur_.size() / N; ++s) logp_cur_(s * N + m) = p.logp_prev_buf_(s * N + m);
      }
      accumulate(total, st, N);
    }
    ++p.iteration_;
    return total;
  }

  /// The agent order of the last `update` (i_1..i_N).
  [[nodiscard]] const std::vector<Index>& last_order() const noexcept { return order_; }
  /// Agent i's optimiser (its Adam over network i's parameters, then its log σ for continuous actions).
  [[nodiscard]] const nn::Adam& agent_optimizer(Index i) const { return agent_adam_.optimizer(i); }

  // ---- Whole state (checkpoints) ----------------------------------------------------------

  /// PpoLearner::save's keys, then `agent<i>_adam_m/_v/_step` for every agent and `order_rng`.
  template <class Writer>
  void save(const Pipe& p, Writer& w, std::string_view prefix) const {
    save_ppo_pipeline(p, w, prefix);
    agent_adam_.save(w, prefix);
    w.put(std::string(prefix) + "order_rng", order_rng_);
  }
  /// Reads what `save` wrote (into a learner built with the same config).
  template <class Reader>
  void load(Pipe& p, const Reader& r, std::string_view prefix) {
    PerAgentAdam::State adams;
    agent_adam_.read(r, prefix, adams);
    const Rng order = r.get_rng(std::string(prefix) + "order_rng");
    load_ppo_pipeline(p, r, prefix);  // everything read and checked before anything changes below
    agent_adam_.restore(adams);
    order_rng_ = order;
  }

  // ---- Cost --------------------------------------------------------------------------------

  /// Dense-layer FLOPs of one update with `levels` levels: PpoLearner::update_flops (each agent's
  /// epochs over its own columns add up to PPO's actor passes; the level-(k−1) forward at k >= 2;
  /// the critic), plus per level the forward passes that give M its new ratios, one per agent
  /// but the last: (N − 1)/N of an actor forward over the batch.
  [[nodiscard]] double update_flops(const Pipe& p, int levels) const {
    const double cols = static_cast<double>(p.samples());  // one agent's columns
    return p.update_flops(levels) +
           levels * static_cast<double>(p.N_ - 1) * detail::forward_flops(p.actor_.network()) * cols;
  }
  /// Actor optimiser steps per level (each on one agent's columns): N · epochs · minibatches.
  [[nodiscard]] std::int64_t actor_steps_per_level(const Pipe& p) const noexcept {
    return static_cast<std::int64_t>(p.N_) * p.cfg_.num_epochs * p.cfg_.num_minibatches;
  }

 private:
  static constexpr std::uint64_t kOrderStream = 0x4A770;  ///< Rng stream id of the agent order

  /// One Adam step of agent m on minibatch (ep, mb): the chunked gradient (only network m is
  /// touched), agent m's part clipped to max_grad_norm on its own, agent m's Adam.
  double agent_step(Pipe& p, const SelfClipSurrogate& sur, Index m, int ep, int mb, Scalar lr) {
    const Vector& g =
        p.actor_step_.sum(p.pool_.get(), [&](Index c, Vector& gc) { p.actor_chunk(ep, mb, c, gc, sur, m); });
    return agent_adam_.step(m, g, p.theta_, lr, p.cfg_.max_grad_norm);
  }

  /// Adds agent stats `st` into the level's: means over the N agents, counts summed, max of the max.
  static void accumulate(PpoStats& total, const PpoStats& st, Index N) {
    const double w = 1.0 / static_cast<double>(N);
    total.policy_loss += w * st.policy_loss;
    total.entropy += w * st.entropy;
    total.approx_kl += w * st.approx_kl;
    total.clip_fraction += w * st.clip_fraction;
    total.no_grad_fraction += w * st.no_grad_fraction;
    total.grad_norm += w * st.grad_norm;
    total.max_abs_log_factor = std::max(total.max_abs_log_factor, st.max_abs_log_factor);
    total.nonfinite += st.nonfinite;
    total.clamped_log_ratios += st.clamped_log_ratios;
    total.finite = total.finite && st.finite;
  }

  PerAgentAdam agent_adam_;
  Rng order_rng_;
  std::vector<Index> order_;
  Vector logp_cur_;
};

template <class ActorNet = nn::Mlp, class CriticNet = ActorNet>
  requires(check_network<ActorNet>() && check_network<CriticNet>())  // one static_assert naming what is missing
using BasicHappoLearner = PpoFamilyLearner<ActorNet, CriticNet, HappoUpdate>;

/// HAPPO on remarl's MLPs.
using HappoLearner = BasicHappoLearner<nn::Mlp>;

}  // namespace remarl

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // REMARL_ALGORITHMS_HAPPO_HPP
