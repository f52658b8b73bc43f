// remarl/algorithms/pola.hpp — PolaLearner: outer POLA-PG with advantage estimation for cooperative teams.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_POLA_HPP
#define REMARL_ALGORITHMS_POLA_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/algorithms/per_agent_adam.hpp"
#include "remarl/algorithms/ppo_checkpoint.hpp"
#include "remarl/algorithms/ppo_family_learner.hpp"
#include "remarl/algorithms/ppo_pipeline.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/objectives/pola_gradient.hpp"
#include "remarl/objectives/ppo_loss.hpp"

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// POLA-PG (Zhao et al., "Proximal Learning With Opponent-Learning Awareness", NeurIPS 2022; the
/// paper's §5.1 baseline "Outer POLA with advantage estimation"), for a cooperative team on the
/// PPO learner's data pipeline. Every agent i, from the same pre-update parameters θ^0, takes
/// num_epochs × num_minibatches Adam steps (lr = PpoConfig::lr, annealed) on the loss −O_i of
/// PolaGradient (objectives/pola_gradient.hpp, docs/algorithms/pola.md eq. P1–P13): the team
/// surrogate at the others' one-step lookahead θ'_−i(θ_i), minus β_out KL(π^0_i ‖ π_i). The agents
/// update simultaneously (agent i's lookahead starts from the others' θ^0, not from their new
/// parameters). The critic is PPO's (centralised V(s), GAE, clipped value loss, once per iteration).
///
/// Reused from the PPO family's pipeline (PpoPipeline): GAE on the team reward, the minibatch permutations, the critic,
/// the rollout policy, checkpoints (plus every agent's Adam: PerAgentAdam). Needs per-agent
/// actors (`share_actor = false`), categorical actions and the centralised critic (one team
/// advantage per sample); each is checked. Advantages are normalised per minibatch over its samples.
///
/// **Recursion<K, PolaLearner>** is expressible (Learner contract): at level k >= 2 the lookahead
/// starts from the others' level-(k−1) policies instead of θ^0 (agent i's KL reference stays its
/// own θ^0_i). The paper runs POLA at K = 1 only (a baseline).
///
/// `update()` returns PolaStats: PpoStats' fields where they apply (policy_loss = −O_i, entropy,
/// approx_kl = KL(π^0_i ‖ π_i), grad_norm, max_abs_log_factor = max |log R|; the clip fractions
/// are 0: POLA has no clip), means over agents and steps, plus the lookahead's size.
struct PolaStats : PpoStats {
  double surrogate = 0.0;       ///< J(θ_i, θ'_−i), mean over agents and steps
  double lookahead_norm = 0.0;  ///< ‖θ'_−i − θ^0_−i‖, mean over agents and steps
};

/// POLA's update rule (the Rule of PpoFamilyLearner); `BasicPolaLearner<A, C>` is
/// `PpoFamilyLearner<A, C, PolaUpdate>`, which adds `settings()`, `agent_optimizer(i)` and
/// `gradient_evaluations_per_level()` to the family's interface.
template <class Pipe>
class PolaUpdate {
 public:
  using Settings = PolaSettings;
  using Stats = PolaStats;
  /// PPO's snapshot plus every agent's Adam.
  struct State {
    typename Pipe::State ppo;
    PerAgentAdam::State agent_adam;
  };
  static constexpr bool kContinuousActions = false;

  /// @throws remarl::Error when the config has a shared actor, continuous actions or per-agent critics.
  static const PpoConfig& checked(const PpoConfig& c, const PolaSettings& pola) {
    pola.validate();
    REMARL_CHECK(!c.share_actor, "remarl::PolaLearner: share_actor is true, expected false: POLA shapes each "
                 "agent's own actor against the others' lookahead. Set PpoConfig::share_actor = false");
    REMARL_CHECK(c.n_actions > 0, "remarl::PolaLearner: continuous actions (action_dim ", c.action_dim,
                 ") are not supported, expected n_actions > 0 (categorical policies)");
    REMARL_CHECK(c.critic_input == CriticInput::kState, "remarl::PolaLearner: per-agent critics (IPPO's V(o_i)) "
                 "give one advantage per agent, expected the centralised V(s) (critic_input = kState): the team "
                 "surrogate weighs each joint sample by one advantage");
    return c;
  }
  PolaUpdate(const Pipe& p, const PolaSettings& pola)
      : pola_(pola),
        gradient_(p.actor_.network()),
        agent_adam_(p.N_, p.actor_.network_parameters(), p.actor_.log_std_offset(0), 0,
                    Pipe::adam_config(p.cfg_.lr, p.cfg_.adam_eps)) {
    start_.assign(uz(p.N_), Vector());
    others_.assign(uz(p.N_), Vector());
    batches_.resize(static_cast<std::size_t>(p.cfg_.num_epochs) * static_cast<std::size_t>(p.cfg_.num_minibatches));
  }
  // The gradient object refers to the pipeline's actor network: not movable.
  PolaUpdate(PolaUpdate&&) = delete;

  [[nodiscard]] const PolaSettings& settings() const noexcept { return pola_; }

  void on_set_batch() { batches_ready_ = false; }
  /// After PPO's preparation (GAE, permutations): the minibatches in PolaGradient's per-agent form.
  void on_begin_update(const Pipe& p) { build_batches(p); }

  void save_state(const Pipe& p, State& out) const {
    p.save_state(out.ppo);
    agent_adam_.state_into(out.agent_adam);
  }
  void restore(Pipe& p, const State& s) {
    p.restore(s.ppo);
    agent_adam_.restore(s.agent_adam);
  }

  /// Level `level` (>= 1): every agent's outer steps from θ^0 (class comment).
  PolaStats update(Pipe& p, const Vector& respond_to, int level) {
    p.check_and_prepare(respond_to, level, "remarl::PolaLearner::update", "");
    if (!batches_ready_) build_batches(p);
    const Index N = p.N_;
    const Vector& others = level == 1 ? p.theta_ : respond_to;
    for (Index j = 0; j < N; ++j) {
      start_[uz(j)] = p.actor_.parameters(p.theta_, j);
      others_[uz(j)] = p.actor_.parameters(others, j);
    }
    const auto lr = static_cast<Scalar>(p.schedule(p.cfg_.lr, p.iteration_));
    PolaStats stats;
    double steps = 0.0;
    for (Index i = 0; i < N; ++i) {
      base_ = others_;
      base_[uz(i)] = start_[uz(i)];  // agent i's KL reference: its own pre-update policy
      theta_i_ = start_[uz(i)];
      for (int ep = 0; ep < p.cfg_.num_epochs; ++ep)
        for (int mb = 0; mb < p.cfg_.num_minibatches; ++mb) {
          const PolaGradientStats g =
              gradient_.loss_gradient(i, theta_i_, base_, batches_[p.mb_index(ep, mb)], pola_, grad_i_);
          const double norm = agent_adam_.step_part(i, grad_i_, p.theta_, lr, p.cfg_.max_grad_norm);
          theta_i_ = p.actor_.parameters(p.theta_, i);
          stats.finite = stats.finite && std::isfinite(norm) && std::isfinite(g.objective);
          stats.policy_loss -= g.objective;
          stats.entropy += g.entropy;
          stats.approx_kl += g.kl;
          stats.grad_norm += norm;
          stats.surrogate += g.surrogate;
          stats.lookahead_norm += g.lookahead_norm;
          stats.max_abs_log_factor = std::max(stats.max_abs_log_factor, g.max_abs_log_ratio);
          if (g.max_abs_log_ratio > ImportanceRatio::kMaxLogRatio) ++stats.clamped_log_ratios;
          steps += 1.0;
        }
    }
    for (double* f : {&stats.policy_loss, &stats.entropy, &stats.approx_kl, &stats.grad_norm, &stats.surrogate,
                      &stats.lookahead_norm})
      *f /= std::max(1.0, steps);
    ++p.iteration_;
    return stats;
  }

  /// Agent i's optimiser.
  [[nodiscard]] const nn::Adam& agent_optimizer(Index i) const { return agent_adam_.optimizer(i); }

  template <class Writer>
  void save(const Pipe& p, Writer& w, std::string_view prefix) const {
    save_ppo_pipeline(p, w, prefix);
    agent_adam_.save(w, prefix);
  }
  template <class Reader>
  void load(Pipe& p, const Reader& r, std::string_view prefix) {
    PerAgentAdam::State adams;
    agent_adam_.read(r, prefix, adams);
    load_ppo_pipeline(p, r, prefix);
    agent_adam_.restore(adams);
  }

  // ---- Cost --------------------------------------------------------------------------------

  /// Actor gradient evaluations per level, in passes over the whole batch's agent columns (PPO's
  /// unit: one minibatch step of all N agents): every agent's e·mb steps each make
  /// PolaSettings::gradient_passes(N) forward + backward passes over one agent's minibatch
  /// columns (PolaGradient: 2N − 1 with one inner step, (N − 1)(3n − 1) + 1 with n), so
  /// e·mb·gradient_passes(N) per level. The lookahead's backward passes and the Hessian-vector
  /// products' gradients are in it; the forward-only passes (the JVPs' probes, the ratios, the
  /// KL references) are in update_flops.
  [[nodiscard]] std::int64_t gradient_evaluations_per_level(const Pipe& p) const noexcept {
    return static_cast<std::int64_t>(p.cfg_.num_epochs) * p.cfg_.num_minibatches *
           pola_.gradient_passes(p.N_);
  }
  /// Dense-layer FLOPs of one update with `levels` levels: per level, for each agent and each of
  /// its e·mb steps, PolaSettings::gradient_passes(N) forward + backward and
  /// PolaSettings::forward_passes(N) forward passes over one agent's minibatch columns ((2N − 1)
  /// and (4N − 2) with one inner step); plus the critic's passes (as PpoLearner::update_flops
  /// counts them).
  [[nodiscard]] double update_flops(const Pipe& p, int levels) const {
    const auto& net = p.actor_.network();
    const double N = static_cast<double>(p.N_), cols = static_cast<double>(p.samples());
    const double per_epoch =
        N * cols * (static_cast<double>(pola_.gradient_passes(p.N_)) * detail::forward_backward_flops(net) +
                    static_cast<double>(pola_.forward_passes(p.N_)) * detail::forward_flops(net));
    const double critic_flops = p.update_flops(1) - p.cfg_.num_epochs * detail::forward_backward_flops(net) *
                                                        static_cast<double>(p.samples() * p.N_);
    return levels * p.cfg_.num_epochs * per_epoch + critic_flops;
  }

 private:
  static std::size_t uz(Index k) noexcept { return static_cast<std::size_t>(k); }
  /// Minibatch (ep, mb) of every agent: samples permutation(ep)[mb·M, (mb+1)·M), s = t·E + e.
  void build_batches(const Pipe& p) {
    const RolloutBuffer& b = *p.batch_;
    const Index N = p.N_, E = p.cfg_.num_envs, M = p.mb_samples();
    for (int ep = 0; ep < p.cfg_.num_epochs; ++ep) {
      const std::vector<Index>& perm = p.layout_.permutation(ep);
      for (int mb = 0; mb < p.cfg_.num_minibatches; ++mb) {
        PolaBatch<Scalar>& pb = batches_[p.mb_index(ep, mb)];
        pb.inputs.resize(uz(N));
        pb.actions.resize(uz(N));
        pb.masks.resize(uz(N));
        pb.logp_old.resize(uz(N));
        pb.active.resize(uz(N));
        pb.advantages.resize(M);
        for (Index j = 0; j < N; ++j) {
          pb.inputs[uz(j)].resize(p.actor_.input_dim(), M);
          pb.actions[uz(j)].resize(M);
          pb.masks[uz(j)].resize(p.cfg_.n_actions, M);
          pb.logp_old[uz(j)].resize(M);
          pb.active[uz(j)].resize(M);
        }
        for (Index q = 0; q < M; ++q) {
          const Index s = perm[static_cast<std::size_t>(mb * M + q)], t = s / E, e = s % E;
          pb.advantages(q) = p.adv_(e, t);
          for (Index j = 0; j < N; ++j) {
            const Index col = s * N + j;
            p.actor_.write_input(pb.inputs[uz(j)].col(q), b.observations.col(col), j);
            pb.actions[uz(j)](q) = b.actions(col);
            pb.masks[uz(j)].col(q) = b.action_masks.col(col);
            pb.logp_old[uz(j)](q) = b.log_probs(col);
            pb.active[uz(j)](q) = b.active(col);
          }
        }
        normalize_advantages(pb.advantages);
      }
    }
    batches_ready_ = true;
  }

  PolaSettings pola_;
  PolaGradient<typename Pipe::ActorNetwork> gradient_;
  PerAgentAdam agent_adam_;
  std::vector<PolaBatch<Scalar>> batches_;
  bool batches_ready_ = false;
  std::vector<Vector> start_, others_, base_;
  Vector theta_i_, grad_i_;
};

template <class ActorNet = nn::Mlp, class CriticNet = ActorNet>
  requires(check_network<ActorNet>() && check_network<CriticNet>())  // one static_assert naming what is missing
using BasicPolaLearner = PpoFamilyLearner<ActorNet, CriticNet, PolaUpdate>;

/// POLA on remarl's MLPs.
using PolaLearner = BasicPolaLearner<nn::Mlp>;

}  // namespace remarl

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // REMARL_ALGORITHMS_POLA_HPP
