// remarl/algorithms/ppo_pipeline.hpp — PpoPipeline: what every PPO-family learner is built around.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_PIPELINE_HPP
#define REMARL_ALGORITHMS_PPO_PIPELINE_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "remarl/algorithms/agent_input.hpp"
#include "remarl/algorithms/chunked_gradient.hpp"
#include "remarl/algorithms/minibatch_layout.hpp"
#include "remarl/algorithms/multi_agent_actor.hpp"
#include "remarl/algorithms/ppo_config.hpp"
#include "remarl/algorithms/ppo_feed_forward_path.hpp"
#include "remarl/algorithms/ppo_sequence_path.hpp"
#include "remarl/algorithms/ppo_surrogate.hpp"
#include "remarl/algorithms/value_critic.hpp"
#include "remarl/buffers/rollout.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/gaussian.hpp"
#include "remarl/nn/linear_schedule.hpp"
#include "remarl/objectives/gae.hpp"
#include "remarl/objectives/importance_ratio.hpp"
#include "remarl/objectives/ppo_loss.hpp"

// GCC 12 reports a false -Wmaybe-uninitialized inside its own AVX-512 intrinsics when Eigen's
// packet code is inlined into the learner (GCC PR 105593, as nn/gemm.hpp notes).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The data path for an actor network's kind: PpoSequencePath for a SequenceNetwork, else
/// PpoFeedForwardPath.
template <class ActorNet>
using PpoDataPathFor = std::conditional_t<SequenceNetwork<ActorNet>, PpoSequencePath<ActorNet>, PpoFeedForwardPath>;

/// The part every PPO-family learner (ppo_family_learner.hpp's PpoFamilyLearner: PPO, HAPPO,
/// POLA) is assembled around: the agents' actors (MultiAgentActor) and their flat θ with one
/// Adam, the value critic with its Adam and ValueNorm, the shuffle Rng, the epochs'
/// MinibatchLayout and the per-chunk workspaces; GAE and the gather of the batch into the layout
/// (`prepare`), the non-self log factor of a level (`compute_log_factor`), one actor gradient
/// chunk under any surrogate (`actor_chunk<Surrogate>`, ppo_surrogate.hpp) and the epoch loop
/// around it (`run_actor_epochs`), and the dense-layer FLOP count (`update_flops`). The actor
/// network's kind is the `DataPath` (ppo_feed_forward_path.hpp, ppo_sequence_path.hpp); the
/// critic's epochs are ppo_critic_update.hpp's, the checkpoint keys ppo_checkpoint.hpp's. What a
/// level does to the actors is an update rule's (PpoUpdate, HappoUpdate, PolaUpdate), which
/// reads and writes the pipeline's members: they are public, the pipeline is a part of a
/// learner, not an interface for users.
///
/// All workspaces are sized by the constructor and `set_batch`; updates allocate nothing (as
/// long as the networks' forward / backward do not). Each minibatch's gradient is the sum of
/// `gradient_chunks` column chunks in chunk order (ChunkedGradient), so results are
/// bit-identical for any `num_threads`.
template <class ActorNet, class CriticNet, class DataPath = PpoDataPathFor<ActorNet>>
class PpoPipeline {
 public:
  static constexpr bool kRecurrent = DataPath::kRecurrent;
  using ActorNetwork = ActorNet;
  using CriticNetwork = CriticNet;
  using Actor = BasicMultiAgentActor<ActorNet>;
  using Critic = BasicValueCritic<CriticNet>;
  /// The snapshot Recursion restores before each level (PPO's State).
  struct State {
    Vector actor;
    nn::Adam::State adam;
    std::int64_t iteration = 0;
    Rng::State rng{};
    std::uint64_t rng_seed = 0;
  };
  /// One chunk's distribution and loss workspaces (each chunk owns its own: chunks run in parallel).
  struct ChunkWork {
    nn::Categorical cat, cat_tail;  ///< for full column blocks / the shorter last block
    Matrix dy;  ///< ∂L/∂(actor output), out_dim × chunk columns
    Vector logp, entropy, w_logp, w_entropy;
    FlagMatrix resets;  ///< recurrent actor: one sequence block's reset mask, B × L
  };


  static MultiAgentActorSpec actor_spec(const PpoConfig& config) {
    return {.num_agents = config.num_agents,
            .obs_dim = config.obs_dim,
            .hidden = config.hidden,
            .n_actions = config.n_actions,
            .action_dim = config.action_dim,
            .shared = config.share_actor};
  }
  static ValueCriticSpec critic_spec(const PpoConfig& config) {
    return {.input = config.critic_input,
            .num_agents = config.num_agents,
            .obs_dim = config.obs_dim,
            .state_dim = config.state_dim,
            .hidden = config.hidden};
  }
  /// The config is validated before either piece is built (make_actor / make_critic build them).
  template <class MakeActor, class MakeCritic>
  PpoPipeline(const PpoConfig& config, MakeActor&& make_actor, MakeCritic&& make_critic)
      : cfg_((config.validate(), config)),
        discrete_(config.n_actions > 0),
        N_(config.num_agents),
        actor_(make_actor()),
        critic_(make_critic()),
        value_norm_(config.value_norm, config.value_norm_beta),
        adam_(actor_.num_parameters(), adam_config(config.lr, config.adam_eps)),
        critic_adam_(critic_.num_parameters(), adam_config(config.critic_lr, config.adam_eps)),
        rng_(Rng::stream(config.seed, 0xB0B)),
        layout_(config.num_steps * config.num_envs, config.num_agents, config.num_minibatches,
                config.gradient_chunks, config.num_epochs),
        actor_step_(actor_.num_parameters(), config.gradient_chunks),
        critic_step_(critic_.num_parameters(), config.gradient_chunks) {
    // Orthogonal init as PPO implementations: hidden gain √2, policy head 0.01, value head 1.
    Rng init = Rng::stream(config.seed, 0x1417);
    actor_.init(theta_, init, 0.01f, cfg_.init_log_std);
    critic_.init(critic_theta_, init);
    if (cfg_.num_threads > 1) pool_ = std::make_unique<ThreadPool>(cfg_.num_threads);
    path_ = DataPath(cfg_);  // a sequence path checks that minibatches hold whole sequences
    allocate_workspaces();
  }

  PpoPipeline(PpoPipeline&&) = default;
  PpoPipeline& operator=(PpoPipeline&&) = default;

  // ---- sizes and schedules ----

  /// The PPO family passes its annealed lr to every Adam step (nn::AdamRate::kPerStep).
  static nn::AdamConfig adam_config(double lr, double eps) {
    return nn::learner_adam_config(lr, eps, nn::AdamRate::kPerStep);
  }
  [[nodiscard]] double schedule(double lr, std::int64_t it) const {
    if (!cfg_.anneal_lr) return lr;
    return nn::LinearSchedule{.start = lr, .end = 0.0, .total_steps = cfg_.total_iterations}.at(it);
  }
  [[nodiscard]] Index nets() const noexcept { return actor_.num_networks(); }
  [[nodiscard]] Index out_dim() const noexcept { return actor_.output_dim(); }
  [[nodiscard]] Index samples() const noexcept { return cfg_.num_steps * cfg_.num_envs; }
  [[nodiscard]] Index mb_samples() const noexcept { return layout_.minibatch_samples(); }
  [[nodiscard]] Block chunk(Index c) const noexcept { return layout_.chunk(c); }
  [[nodiscard]] std::size_t mb_index(int ep, int mb) const noexcept {
    return static_cast<std::size_t>(ep) * static_cast<std::size_t>(cfg_.num_minibatches) +
           static_cast<std::size_t>(mb);
  }
  [[nodiscard]] bool per_agent_values() const noexcept { return cfg_.critic_input == CriticInput::kObservation; }
  [[nodiscard]] Index hidden_size() const noexcept {
    if constexpr (kRecurrent) {
      return actor_.network().hidden_size();
    } else {
      return 0;
    }
  }
  /// The buffer layout the learner trains on (for a recurrent actor with its hidden size and
  /// sequence length).
  [[nodiscard]] RolloutSpec rollout_spec() const {
    RolloutSpec s = cfg_.rollout_spec();
    s.hidden_size = hidden_size();
    s.sequence_length = path_.sequence_length();
    return s;
  }

  // ---- the actor's level state (what Recursion restores) ----

  void save_state(State& out) const {
    out.actor = theta_;
    out.adam = adam_.state();
    out.iteration = iteration_;
    out.rng = rng_.state();
    out.rng_seed = rng_.seed();
  }
  void restore(const State& s) {
    check_shape(s.actor, theta_.size(), 1, "remarl::PpoLearner::restore", "state.actor", "the actor's size");
    theta_ = s.actor;
    adam_.restore(s.adam);
    iteration_ = s.iteration;
    rng_.set_state(s.rng, s.rng_seed);
  }

  // ---- data ----

  /// Hands the learner one iteration of data (kept by pointer until the next set_batch).
  void set_batch(const RolloutBuffer& buffer) {
    const RolloutSpec& s = buffer.spec();
    const RolloutSpec w = rollout_spec();
    REMARL_CHECK(s == w, "remarl::PpoLearner::set_batch: the buffer's spec (T ", s.num_steps, ", E ", s.num_envs,
                 ", N ", s.num_agents, ", obs ", s.obs_dim, ", state ", s.state_dim, ", actions ", s.n_actions, "/",
                 s.action_dim, ", per-agent values ", s.per_agent_values,
                 ") does not match the learner's config (T ", w.num_steps, ", E ", w.num_envs, ", N ", w.num_agents,
                 ", obs ", w.obs_dim, ", state ", w.state_dim, ", actions ", w.n_actions, "/", w.action_dim,
                 ", per-agent values ", w.per_agent_values, "). Build the buffer with RolloutBuffer(learner.rollout_spec())");
    batch_ = &buffer;
    prepared_ = false;
    value_norm_.new_batch();
  }

  /// Once per iteration, before level 1: GAE with the stored (old-critic) values, the epochs'
  /// minibatch permutations, and the batch laid out in minibatch order.
  PpoBatchStats begin_update() {
    REMARL_CHECK(batch_ != nullptr, "remarl::PpoLearner: no data. Call set_batch(buffer) before updating");
    prepare();
    return {.live_columns = live_columns_,
            .critic_columns = critic_live_,
            .value_norm_mu = cfg_.value_norm ? value_norm_.stats().mu() : 0.0,
            .value_norm_sigma = cfg_.value_norm ? value_norm_.stats().sigma() : 1.0};
  }

  /// Data-parallel updates (docs/distributed.md): with `comm` of P > 1 ranks, every rank holds
  /// the whole batch (the same set_batch) and computes only its block of each minibatch's
  /// gradient chunks; the chunks are gathered and summed in chunk order, so parameters and
  /// statistics are bit-identical to one process. nullptr (the default) is one process.
  /// Not owned; must outlive the learner's updates.
  /// @throws remarl::Error when the rank count does not divide gradient_chunks.
  void set_communicator(Communicator* comm) {
    actor_step_.set_communicator(comm);
    critic_step_.set_communicator(comm);
  }

  /// Critic updates completed (drives the critic's lr annealing); not part of State.
  void set_critic_iteration(std::int64_t n) {
    REMARL_CHECK(n >= 0, "remarl::PpoLearner::set_critic_iteration: n = ", n, ", expected >= 0");
    critic_iteration_ = n;
  }
  void set_value_norm_stats(const ValueNormStats& s) {
    value_norm_.set_stats(s, "remarl::PpoLearner::set_value_norm_stats");
  }

  /// The critic's values of a batch: `state` (state_dim × E) for V(s), or `obs` (obs_dim × E·N).
  void values(const Matrix& obs, const Matrix& state, Vector& out) {
    critic_.values(critic_theta_, obs, state, out);
    value_norm_.denormalize(out);  // the critic predicts standardised returns
  }


  // ---- Cost --------------------------------------------------------------------------------

  /// Dense-layer FLOPs of one update with `levels` recursion levels (a compute-fair axis): per
  /// level, num_epochs forward + backward passes of the actor over every agent column (forward
  /// 2·MACs; backward 2·MACs for the weight gradients plus 2·MACs for the input gradients of every
  /// layer but the first); per level k >= 2, one more actor forward over the batch (the non-self
  /// factor of eq. 8); and the critic's num_epochs forward + backward passes over its value columns,
  /// once. Losses, softmax, Adam and the gather are not counted (they are O(parameters + columns)).
  /// @throws remarl::Error when `levels < 1`.
  [[nodiscard]] double update_flops(int levels) const {
    REMARL_CHECK(levels >= 1, "remarl::PpoLearner::update_flops: levels is ", levels, ", expected >= 1");
    const auto forward_backward = [](const auto& net) { return detail::forward_backward_flops(net); };
    const double cols = static_cast<double>(samples() * N_);
    const double vcols = static_cast<double>(per_agent_values() ? samples() * N_ : samples());
    const double k = levels;
    const double actor = k * cfg_.num_epochs * forward_backward(actor_.network()) * cols +
                         (k - 1) * detail::forward_flops(actor_.network()) * cols;
    return actor + cfg_.num_epochs * forward_backward(critic_.network()) * vcols;
  }


  // ---- the pieces of a level (the update rules call them) ----

  /// The actor's epochs × minibatches: `step(ep, mb)` takes one optimiser step and returns its
  /// pre-clip gradient norm; the chunks' statistics are summed into `stats` after each step and
  /// averaged at the end over `live` columns per epoch (PpoStats' means).
  template <class StepFn>
  void run_actor_epochs(PpoStats& stats, Index live, StepFn&& step) {
    PpoStatsSum sum;
    for (int ep = 0; ep < cfg_.num_epochs; ++ep)
      for (int mb = 0; mb < cfg_.num_minibatches; ++mb) {
        const double norm = step(ep, mb);
        actor_step_.share(chunk_stats_);  // data-parallel: the other ranks' chunk statistics
        sum.add_step(stats, norm, chunk_stats_);
      }
    sum.finish(stats, live, cfg_.num_epochs, cfg_.num_minibatches);
  }

  void allocate_workspaces() {
    const auto C = static_cast<std::size_t>(cfg_.gradient_chunks);
    chunk_cache_.assign(2 * C * static_cast<std::size_t>(nets()), typename ActorNet::Cache{});
    critic_cache_.assign(2 * C, typename CriticNet::Cache{});
    work_.assign(C, ChunkWork{});
    critic_dy_.assign(C, Matrix());
    chunk_stats_.assign(C, PpoChunkStats{});
    for (std::size_t c = 0; c < C; ++c) {
      const Index S = chunk(static_cast<Index>(c)).end - chunk(static_cast<Index>(c)).begin;
      const Index A = path_.chunk_columns(*this, static_cast<Index>(c));
      work_[c].dy.setZero(out_dim(), A);
      work_[c].logp.setZero(A);
      work_[c].entropy.setZero(A);
      work_[c].w_logp.setZero(A);
      work_[c].w_entropy.setZero(A);
      critic_dy_[c].setZero(1, per_agent_values() ? N_ * S : S);
    }
    const auto E = static_cast<std::size_t>(cfg_.num_epochs);
    const Index cols = samples() * N_, vcols = per_agent_values() ? cols : samples();
    x_.assign(E, Matrix::Zero(actor_.input_dim(), cols));
    if (discrete_) {
      act_.assign(E, VectorI::Zero(cols));
      masks_.assign(E, FlagMatrix::Ones(cfg_.n_actions, cols));
    } else {
      act_cont_.assign(E, Matrix::Zero(cfg_.action_dim, cols));
    }
    logp_old_.assign(E, Vector::Zero(cols));
    log_factor_.assign(E, Vector::Zero(cols));
    adv_perm_.assign(E, Vector::Zero(cols));
    active_.assign(E, Flags::Ones(cols));
    critic_x_.assign(E, Matrix::Zero(critic_.input_dim(), vcols));
    ret_perm_.assign(E, Vector::Zero(vcols));
    vold_perm_.assign(E, Vector::Zero(vcols));
    critic_active_.assign(E, Flags::Ones(vcols));
    mb_live_.assign(E * static_cast<std::size_t>(cfg_.num_minibatches), 0);
    mb_flags_.assign(E, Flags::Zero(mb_samples() * N_));
    critic_mb_live_.assign(E * static_cast<std::size_t>(cfg_.num_minibatches), 0);
    agent_mb_live_.assign(E * static_cast<std::size_t>(cfg_.num_minibatches) * static_cast<std::size_t>(N_), 0);
    logp_prev_.setZero(cols);
    logp_prev_buf_.setZero(cols);
    log_factor_buf_.setZero(cols);
    team_rewards_.setZero(cfg_.num_envs, cfg_.num_steps);
    path_.allocate(*this, cols);
  }

  static constexpr Index kPrefetchAhead = 8;
  /// Software prefetch of n floats from p (a hint: no effect on results).
  static void prefetch(const Scalar* p, Index n) noexcept {
#if defined(__GNUC__)
    for (Index i = 0; i < n; i += 64 / static_cast<Index>(sizeof(Scalar))) __builtin_prefetch(p + i);
#else
    (void)p;
    (void)n;
#endif
  }

  /// Every update rule's first checks (data, level >= 1, respond_to's size), then prepare() once.
  void check_and_prepare(const Vector& respond_to, int level, const char* who, const char* levels) {
    REMARL_CHECK(batch_ != nullptr, who, ": no data. Call set_batch(buffer) first");
    REMARL_CHECK(level >= 1, who, ": level is ", level, ", expected >= 1", levels);
    check_shape(respond_to, theta_.size(), 1, who, "respond_to", "the actor's parameter count");
    if (!prepared_) prepare();
  }

  /// GAE, permutations and the per-epoch minibatch layout (once per iteration).
  void prepare() {
    const RolloutBuffer& b = *batch_;
    const Index T = cfg_.num_steps, E = cfg_.num_envs, N = N_;
    const GaeParams gp{.gamma = cfg_.gamma, .lambda = cfg_.gae_lambda};
    if (per_agent_values()) {
      compute_gae(b.rewards, b.values, b.bootstrap_values, b.last_values, b.terminated, b.truncated, gp, adv_, ret_);
    } else {
      // A centralised V(s) learns the team return: the mean of the agents' rewards per copy.
      for (Index t = 0; t < T; ++t)
        for (Index e = 0; e < E; ++e) {
          double r = 0.0;
          for (Index i = 0; i < N; ++i) r += b.rewards(e * N + i, t);
          team_rewards_(e, t) = static_cast<Scalar>(r / static_cast<double>(N));
        }
      compute_gae(team_rewards_, b.values, b.bootstrap_values, b.last_values, b.terminated, b.truncated, gp, adv_,
                  ret_);
    }
    // ValueNorm counts live agents only for per-agent values (as the critic loss); V(s) every copy.
    value_norm_.observe(ret_, per_agent_values() ? &b.active : nullptr);
    // The permutations draw from one RNG stream, in epoch order; each epoch's layout is then
    // independent of the others and runs in parallel over epochs (same result for any thread count).
    layout_.shuffle(rng_);
    path_.shuffle(rng_);  // a sequence path's minibatches, after the critic's
    parallel_for(pool_.get(), cfg_.num_epochs, [&](Index e0, Index e1) {
      for (Index e = e0; e < e1; ++e) gather_epoch(static_cast<int>(e));
    });
    live_columns_ = 0;
    critic_live_ = 0;
    for (std::size_t i = 0; i < mb_live_.size(); ++i) {
      live_columns_ += mb_live_[i];
      critic_live_ += critic_mb_live_[i];
    }
    live_columns_ /= cfg_.num_epochs;
    critic_live_ /= cfg_.num_epochs;
    prepared_ = true;
  }

  /// Gathers the batch into epoch ep's minibatch layout (advantages normalised per minibatch).
  void gather_epoch(int ep) {
    const RolloutBuffer& b = *batch_;
    const Index E = cfg_.num_envs, N = N_;
    const auto uep = static_cast<std::size_t>(ep);
    for (int mb = 0; mb < cfg_.num_minibatches; ++mb) {
      Index live = 0, critic_live = 0;
      Index* agent_live = &agent_mb_live_[mb_index(ep, mb) * static_cast<std::size_t>(N)];
      DataPath::begin_minibatch(*this, agent_live);
      layout_.for_each_sample(ep, mb, kPrefetchAhead, [&](const MinibatchLayout::Slot& slot) {
        const Index s = slot.sample, t = s / E, e = s % E;
        // The gather is bound by the latency of its random reads: fetch a later sample's
        // observations (and state) while this one is copied.
        if (slot.ahead >= 0) {
          prefetch(b.observations.col(slot.ahead * N).data(), N * cfg_.obs_dim);
          if (!per_agent_values()) prefetch(b.states.col(slot.ahead).data(), b.states.rows());
        }
        for (Index i = 0; i < N; ++i) {
          const Index src = s * N + i;  // buffer column of (sample s, agent i)
          const Index dst = slot.agent_column + i * slot.agent_stride;
          // The actor's column (a sequence path writes its columns in whole sequences, end_epoch).
          DataPath::write_sample(*this, uep, dst, src, i, e, t, live, agent_live);
          if (per_agent_values()) {
            write_agent_input(critic_x_[uep].col(dst), b.observations.col(src), i, N);
            ret_perm_[uep](dst) = value_norm_.target(ret_(e * N + i, t));
            vold_perm_[uep](dst) = value_norm_.old_value(b.values(e * N + i, t));
            critic_active_[uep](dst) = b.active(src);
            critic_live += b.active(src) ? 1 : 0;
          }
        }
        if (!per_agent_values()) {
          const Index dst = slot.sample_column;
          critic_x_[uep].col(dst) = b.states.col(s);
          ret_perm_[uep](dst) = value_norm_.target(ret_(e, t));
          vold_perm_[uep](dst) = value_norm_.old_value(b.values(e, t));
          critic_active_[uep](dst) = 1;
          ++critic_live;
        }
      });
      DataPath::end_minibatch(*this, ep, mb, live);
      critic_mb_live_[mb_index(ep, mb)] = critic_live;
    }
    path_.end_epoch(*this, ep);
  }

  /// Per-minibatch advantage normalisation over its live agent columns (n_mb actor columns a minibatch).
  void normalize_minibatch_advantages(int ep, int mb, Index n_mb) {
    const auto uep = static_cast<std::size_t>(ep);
    Flags& act_flags = active_[uep];
    Eigen::Ref<Vector> adv_mb = adv_perm_[uep].segment(mb * n_mb, n_mb);
    Flags& mb_flags = mb_flags_[uep];  // per epoch: epochs are laid out in parallel
    mb_flags = act_flags.segment(mb * n_mb, n_mb);
    normalize_advantages(adv_mb, &mb_flags);
  }

  /// log π^(k−1)(a_j|o_j) over the whole batch (epoch-0 layout), then the non-self log factor
  /// in buffer order, then gathered into every epoch's layout. Returns max |log factor| over the
  /// finite entries and adds the number of non-finite live entries to `nonfinite`.
  double compute_log_factor(const Vector& prev, std::int64_t& nonfinite) {
    forward_log_probs(prev);
    return log_factor_from(logp_prev_buf_, nonfinite);
  }

  /// log π(a|o) under actor parameters `params` over the whole batch, into `logp_prev_buf_` in
  /// buffer order (every network, or only network `only_net` when >= 0: the other agents'
  /// entries of `logp_prev_buf_` are then stale and must not be read).
  void forward_log_probs(const Vector& params, Index only_net = -1) { path_.log_probs(*this, params, only_net); }
  /// The non-self log factor `Σ_{j≠i} log π_cur_j − log π_j` from `logp_cur` (buffer order; π the
  /// behaviour policy), gathered into every epoch's layout. Returns max |log factor| over the
  /// finite entries and adds the number of non-finite live entries to `nonfinite`.
  double log_factor_from(const Vector& logp_cur, std::int64_t& nonfinite) {
    ImportanceRatio::non_self_log_factor(logp_cur, batch_->log_probs, &batch_->active, N_, log_factor_buf_);
    double max_abs = 0.0;
    for (Index j = 0; j < log_factor_buf_.size(); ++j) {
      const double lf = log_factor_buf_(j);
      if (!std::isfinite(lf)) {
        if (batch_->active(j)) ++nonfinite;
        continue;
      }
      max_abs = std::max(max_abs, std::abs(lf));
    }
    for (int ep = 0; ep < cfg_.num_epochs; ++ep) path_.gather(*this, ep, log_factor_buf_, log_factor_[static_cast<std::size_t>(ep)]);
    return max_abs;
  }

  /// Actor cache of chunk c, net k: one for full column blocks, one for the shorter last block
  /// (an Mlp cache reallocates when its batch size changes).
  typename ActorNet::Cache& cache(Index c, Index k, bool tail) {
    return chunk_cache_[static_cast<std::size_t>(2 * (c * nets() + k) + (tail ? 1 : 0))];
  }
  /// Gradient of chunk c of minibatch mb (epoch ep) into the zeroed g, with the surrogate `sur`
  /// (ppo_surrogate.hpp) of every network, or only of network `only_net` when >= 0 (its loss a
  /// mean over its own live columns: HAPPO's per-agent steps).
  template <class Surrogate>
  void actor_chunk(int ep, int mb, Index c, Vector& g, const Surrogate& sur, Index only_net = -1) {
    const auto uc = static_cast<std::size_t>(c), uep = static_cast<std::size_t>(ep);
    const Index N = N_;
    const Index live = only_net >= 0 ? agent_mb_live_[mb_index(ep, mb) * static_cast<std::size_t>(N) +
                                                      static_cast<std::size_t>(only_net)]
                                     : mb_live_[mb_index(ep, mb)];
    const float w = live > 0 ? 1.0f / static_cast<float>(live) : 0.0f;  // loss = mean over live columns
    ChunkWork& wk = work_[uc];
    PpoChunkStats st;
    for (Index k = 0; k < nets(); ++k) {
      if (only_net >= 0 && k != only_net) continue;
      const auto theta_k = actor_.parameters(theta_, k);
      const auto log_std = actor_.log_std(theta_, k);
      float w_h_sum = 0.0f;
      path_.chunk_pass(*this, uep, mb, c, k, theta_k, actor_.parameters(g, k), wk,
                       [&](Index off, Index nb, Index local, const Matrix& y, nn::Categorical& cat) {
                         block_loss(uep, off, nb, local, y, cat, log_std, k, w, g, wk, st, w_h_sum, sur);
                       });
      if (!discrete_ && static_cast<float>(cfg_.ent_coef) != 0.0f)
        nn::Gaussian::entropy_grad(log_std, w_h_sum, g.segment(actor_.log_std_offset(k), cfg_.action_dim));
    }
    chunk_stats_[uc] = st;
  }

  /// The surrogate loss of nb actor columns of epoch uep from `off` (chunk workspace columns
  /// from `local`), given the actor's outputs `y` for them: log π', entropy, the surrogate's
  /// term of every live column, and ∂L/∂y into `wk.dy` (for a Gaussian, the log σ gradient
  /// into g; `w_h_sum` collects the entropy weights).
  template <class LogStd, class Surrogate>
  void block_loss(std::size_t uep, Index off, Index nb, Index local, const Matrix& y, nn::Categorical& cat,
                  const LogStd& log_std, Index k, float w, Vector& g, ChunkWork& wk, PpoChunkStats& st,
                  float& w_h_sum, const Surrogate& sur) {
    const float eps = sur.eps, ent = static_cast<float>(cfg_.ent_coef);
    auto lp = wk.logp.segment(local, nb);
    auto h = wk.entropy.segment(local, nb);
    auto w_lp = wk.w_logp.segment(local, nb);
    auto w_h = wk.w_entropy.segment(local, nb);
    auto dy = wk.dy.middleCols(local, nb);
    dy.setZero();
    if (discrete_) {
      cat.compute(y, masks_[uep].middleCols(off, nb));
      cat.log_prob(act_[uep].segment(off, nb), lp);
      cat.entropy(h);
    } else {
      nn::Gaussian::log_prob(y, log_std, act_cont_[uep].middleCols(off, nb), lp);
      h.setConstant(nn::Gaussian::entropy(log_std));
    }
    for (Index j = 0; j < nb; ++j) {
      const Index col = off + j;
      if (!active_[uep](col)) {  // dead / absent agents: no loss, no gradient
        w_lp(j) = 0.0f;
        w_h(j) = 0.0f;
        continue;
      }
      const float lo = logp_old_[uep](col);
      const float lf = factor_is_one_ ? 0.0f : log_factor_[uep](col);
      const float r = sur.ratio(lp(j), lo, lf);  // the ratio the surrogate's clip acts on
      const SurrogateTerm<float> term = sur.term(r, lf, adv_perm_[uep](col));
      w_lp(j) = term.dloss_dlogp * w;  // ∂L/∂log π'
      w_h(j) = -ent * w;               // ∂L/∂H of the −c_H·H bonus
      w_h_sum += w_h(j);
      st.add(term, r, lp(j), lo, lf, h(j), eps);
    }
    if (discrete_) {
      cat.log_prob_grad(act_[uep].segment(off, nb), w_lp, dy);
      if (ent != 0.0f) cat.entropy_grad(w_h, dy);
    } else {
      auto dlog_std = g.segment(actor_.log_std_offset(k), cfg_.action_dim);
      nn::Gaussian::log_prob_grad(y, log_std, act_cont_[uep].middleCols(off, nb), w_lp, dy, dlog_std);
    }
  }

  PpoConfig cfg_;
  bool discrete_;
  Index N_;
  Actor actor_;
  Critic critic_;
  ValueNorm value_norm_;
  Vector theta_, critic_theta_;
  nn::Adam adam_, critic_adam_;
  Rng rng_;
  std::int64_t iteration_ = 0, critic_iteration_ = 0;
  std::unique_ptr<ThreadPool> pool_;
  MinibatchLayout layout_;
  ChunkedGradient actor_step_, critic_step_;

  const RolloutBuffer* batch_ = nullptr;
  bool prepared_ = false, factor_is_one_ = true;
  Matrix team_rewards_, adv_, ret_;
  Index live_columns_ = 0, critic_live_ = 0;
  // Per-epoch gathered batch, in the layout's column order (minibatch, chunk, agent, sample).
  std::vector<Matrix> x_, act_cont_, critic_x_;
  std::vector<VectorI> act_;
  std::vector<FlagMatrix> masks_;
  std::vector<Vector> logp_old_, log_factor_, adv_perm_, ret_perm_, vold_perm_;
  std::vector<Flags> active_, critic_active_;
  std::vector<Index> mb_live_, critic_mb_live_;
  /// Live columns of agent i in minibatch (ep, mb), at `mb_index(ep, mb) · N + i` (HAPPO's per-agent means).
  std::vector<Index> agent_mb_live_;
  std::vector<Flags> mb_flags_;
  Vector logp_prev_, logp_prev_buf_, log_factor_buf_;
  DataPath path_;  ///< the actor's data path (its own layout and buffers for sequences)
  // Per-chunk workspaces.
  std::vector<typename ActorNet::Cache> chunk_cache_;
  std::vector<typename CriticNet::Cache> critic_cache_;
  std::vector<ChunkWork> work_;
  std::vector<Matrix> critic_dy_;
  std::vector<PpoChunkStats> chunk_stats_;
};

}  // namespace remarl

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // REMARL_ALGORITHMS_PPO_PIPELINE_HPP

