// remarl/algorithms/value_based.hpp — IQL, VDN and QMIX over recurrent agent Q-networks and an episode buffer.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_VALUE_BASED_HPP
#define REMARL_ALGORITHMS_VALUE_BASED_HPP

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <concepts>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/algorithms/chunked_gradient.hpp"
#include "remarl/algorithms/epsilon_greedy.hpp"
#include "remarl/algorithms/recurrent_q_network.hpp"
#include "remarl/algorithms/value_based_config.hpp"
#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/concepts/learner.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "remarl/objectives/mixer.hpp"
#include "remarl/objectives/qmix_mixer.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {


/// IQL, VDN and QMIX (JaxMARL's `iql_rnn`, `vdn_rnn`, `qmix_rnn`; paper §5.1) over one shared
/// recurrent agent Q-network (BasicRecurrentQNetwork, agent-id input) and, for QMIX, a
/// monotonic QmixMixer. One flat θ = [θ_agent ; θ_mixer] holds every trained parameter (one Adam,
/// one global-norm clip); θ⁻ (the target) is a hard copy every `target_update_interval` updates.
///
/// A gradient step (`update`) on the batch of B whole episodes given by `set_batch`:
/// every sequence runs from a zero state over its padded episode (time-major, the first
/// max_length + 1 steps), with the online θ and the target θ⁻;
/// @code
///   v'_i(t) = Q⁻_i(τ_{t+1}, argmax_{a avail} Q^{(double_q ? θ : θ⁻)}_i(τ_{t+1}, a))
///   IQL:  y_i(t) = c·r_t + γ (1 − d_t) v'_i(t),              L = mean_{t,b,i filled} (Q_i(τ_t, a_i) − y_i)²
///   VDN:  y(t)   = c·r_t + γ (1 − d_t) Σ_i v'_i(t),          Q_tot = Σ_i Q_i(τ_t, a_i)
///   QMIX: y(t)   = c·r_t + γ (1 − d_t) F⁻(s_{t+1}, v'(t)),   Q_tot = F(s_t, Q(τ_t, a))
/// @endcode
/// with d_t = 1 only at the last step of a *terminated* episode: a truncated one (time limit)
/// bootstraps from its final observation, stored at step L. Unavailable actions never enter a
/// max or an argmax (masked_argmax), in targets as in acting.
///
/// **Chunks and ranks.** The B episodes of a step are split into C = `gradient_chunks` fixed
/// chunks of whole episodes (chunk c: episodes [B·c/C, B·(c+1)/C)); chunk c runs the networks
/// over its episodes only (every sequence is independent: the GRU state, the targets and the
/// mixer are per episode and step) and adds its terms of L — normalised by the *whole* batch's
/// filled count — into its own gradient buffer; the C buffers are summed in chunk order, clipped
/// and stepped (ChunkedGradient). C = 1 is the one-pass step. With `set_communicator` (P ranks,
/// P | C) rank r computes chunks [r·C/P, (r+1)·C/P) only; the chunk gradients and the chunks'
/// loss terms are all-gathered, so every rank takes the one-process step bit for bit, provided
/// every rank holds the same θ, θ⁻ and batch (docs/distributed.md#value-based).
///
/// **Learner contract** (concepts/learner.hpp): `state` / `restore` (θ, θ⁻, Adam, counters),
/// `policies` (θ) and `update(p, level)` model it, so `Recursion<1, …>` runs it and
/// save_learner checkpoints it. Recursion levels k ≥ 2 are refused: a Q-learner's update has
/// no term in which agent i responds to the others' *updated* policies (the TD target's max is
/// per agent, and the joint value is regressed on data, not differentiated through the others'
/// action choice), so "level k against θ^(k−1)" would be the same step repeated
/// (docs/algorithms/value_based.md#recursion).
/// @tparam T float for training, double for gradient checks.
/// @tparam QNet the agent Q-network: BasicRecurrentQNetwork<T> (the default), or a user's float
/// SequenceNetwork (concepts/sequence_network.hpp) with input `config.input_size()`, output
/// `n_actions`, and a one-step `step(θ, x, h, cache)` for acting (StepSequenceNetwork); it is
/// built by the user and passed to the constructor, and initialised by its own `init(θ, rng)`.
template <class T = Scalar, class QNet = BasicRecurrentQNetwork<T>>
  requires(std::same_as<QNet, BasicRecurrentQNetwork<T>> || !std::same_as<T, Scalar> || StepSequenceNetwork<QNet>)
class BasicValueBasedLearner {
 public:
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using QNetwork = QNet;  ///< the agent Q-network type (not named `Network`: that is the concept)
  using Adam = nn::BasicAdam<T>;
  static constexpr bool kOnPolicy = false;
  static constexpr bool kDiscreteActions = true;
  static constexpr bool kContinuousActions = false;

  struct State {
    Vector theta;   ///< [θ_agent ; θ_mixer]
    Vector target;  ///< θ⁻
    typename Adam::State adam;
    std::int64_t updates = 0;     ///< finish_update calls (the target schedule's clock)
    std::int64_t grad_steps = 0;  ///< gradient steps taken
  };
  using Policies = Vector;

  /// What the last gradient step computed, per filled or padded column (read-only, for tests).
  struct Workspace {
    Matrix x;            ///< input_size × S·B·N, S = max_length + 1
    Matrix h0;           ///< H × B·N zeros
    Matrix q, q_target;  ///< n_actions × S·B·N: online and target Q of every step
    Matrix q_taken;      ///< N × L·B: Q_i(τ_t, a_i,t)
    Matrix v_next;       ///< N × L·B: v'_i(t)
    Matrix s_now, s_next;  ///< state_dim × L·B (QMIX)
    Vector q_tot;        ///< L·B: trained value (VDN / QMIX)
    Matrix targets;      ///< 1 × L·B (VDN / QMIX) or N × L·B (IQL): y
    Matrix dq;           ///< N × L·B: ∂L/∂Q_i(τ_t, a_i)
    Matrix dq_all;       ///< n_actions × S·B·N
    Vector dq_tot;
    Index steps = 0;     ///< L = max_length of the batch
  };

  /// The default network, BasicRecurrentQNetwork(input_size, hidden, n_actions).
  explicit BasicValueBasedLearner(const ValueBasedConfig& c)
    requires std::same_as<QNet, BasicRecurrentQNetwork<T>>
      : BasicValueBasedLearner(c, QNet(validated(c).input_size(), c.hidden, c.n_actions)) {}

  /// A user's Q-network (`config.hidden` is not read: the state has `net.hidden_size()` rows).
  /// @throws remarl::Error when the config is invalid or the network's sizes do not fit it.
  BasicValueBasedLearner(const ValueBasedConfig& c, QNet net)
      : cfg_(validated(c)),
        net_(checked_network(std::move(net), c)),
        qmix_(c.num_agents, c.state_dim, c.mixer_embed, c.mixer_hidden, true),
        agent_params_(net_.num_parameters()),
        mixer_params_(c.mixing == ValueMixing::kQmix ? qmix_.num_parameters() : 0),
        adam_(agent_params_ + mixer_params_, nn::learner_adam_config(c.lr, c.adam_eps, nn::AdamRate::kStored)),
        pool_(c.num_threads),
        step_(agent_params_ + mixer_params_, c.gradient_chunks),
        chunks_(static_cast<std::size_t>(c.gradient_chunks)),
        records_(static_cast<std::size_t>(c.gradient_chunks)) {
    state_.theta = Vector::Zero(agent_params_ + mixer_params_);
    Rng init = Rng::stream(c.seed, 0x51AB);
    net_.init(state_.theta.head(agent_params_), init);
    if (mixer_params_ > 0) qmix_.init_orthogonal(state_.theta.tail(mixer_params_), init, T(c.mixer_init_scale));
    state_.target = state_.theta;
    state_.adam = adam_.state();
  }

  [[nodiscard]] const ValueBasedConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] const QNetwork& network() const noexcept { return net_; }
  [[nodiscard]] const QmixMixer<T>& mixer() const noexcept { return qmix_; }
  [[nodiscard]] Index num_agent_parameters() const noexcept { return agent_params_; }
  [[nodiscard]] Index num_parameters() const noexcept { return agent_params_ + mixer_params_; }
  [[nodiscard]] EpisodeSpec episode_spec(Index num_envs) const { return cfg_.episode_spec(num_envs); }
  /// What the last `loss_and_gradient` computed (or the last update's chunk 0: the whole batch
  /// when gradient_chunks = 1).
  [[nodiscard]] const Workspace& workspace() const noexcept { return chunks_[0].ws; }
  /// The last update's gradient: the chunks' sum, after clipping.
  [[nodiscard]] const Vector& gradient() const noexcept { return step_.gradient(); }

  /// Spreads the gradient chunks over `comm`'s ranks (nullptr or one rank: all here;
  /// ChunkedGradient). Every rank must hold the same parameters and train on the same batches (a
  /// replicated episode buffer sampled from the same stream, as remarl-train's data-parallel runs
  /// keep); the steps, and so the parameters, are then bit-identical to one process.
  /// @throws remarl::Error when the rank count does not divide gradient_chunks.
  void set_communicator(Communicator* comm) { step_.set_communicator(comm); }

  // --- Learner contract --------------------------------------------------------------------------
  [[nodiscard]] const State& state() const {
    sync_adam();
    return state_;
  }
  void restore(const State& s) {
    REMARL_CHECK(s.theta.size() == state_.theta.size() && s.target.size() == state_.theta.size(),
                 "remarl::ValueBasedLearner::restore: the state holds ", s.theta.size(), " parameters vs expected ",
                 state_.theta.size(), "; restore a state of a learner with the same config");
    adam_.restore(s.adam);
    state_ = s;
  }
  [[nodiscard]] const Policies& policies() const noexcept { return state_.theta; }
  /// θ (to change it by hand in tests; the target is not touched).
  [[nodiscard]] Vector& parameters() noexcept { return state_.theta; }
  [[nodiscard]] Vector& target_parameters() noexcept { return state_.target; }
  [[nodiscard]] std::int64_t updates() const noexcept { return state_.updates; }
  [[nodiscard]] std::int64_t grad_steps() const noexcept { return state_.grad_steps; }

  /// The batch the next `update` trains on (held by reference: keep it alive until then).
  void set_batch(const EpisodeBatch& batch) {
    REMARL_CHECK(batch.spec().num_agents == cfg_.num_agents && batch.spec().obs_dim == cfg_.obs_dim &&
                     batch.spec().state_dim == cfg_.state_dim && batch.spec().n_actions == cfg_.n_actions &&
                     batch.spec().max_steps == cfg_.max_episode_steps,
                 "remarl::ValueBasedLearner::set_batch: the batch was built for another env (agents ",
                 batch.spec().num_agents, ", obs_dim ", batch.spec().obs_dim, ", state_dim ", batch.spec().state_dim,
                 ", n_actions ", batch.spec().n_actions, ", max_steps ", batch.spec().max_steps,
                 "); build it with EpisodeBatch(learner.episode_spec(E), batch_size)");
    batch_ = &batch;
  }

  /// One gradient step on the batch (level 1 only; see the class comment for why).
  ValueBasedStats update(const Policies& /*others*/, int level = 1);

  /// Ends one update (`epochs` gradient steps): counts it, and copies θ into θ⁻ every
  /// `target_update_interval` updates (JaxMARL: n_updates % TARGET_UPDATE_INTERVAL == 0).
  void finish_update() {
    ++state_.updates;
    if (state_.updates % cfg_.target_update_interval == 0) state_.target = state_.theta;
  }

  /// The loss of the batch at parameters `theta` (targets from θ⁻), adding ∂L/∂θ to `grad`
  /// (the targets held constant): one pass over the whole batch (the step of gradient_chunks = 1).
  /// Public for finite-difference tests.
  ValueBasedStats loss_and_gradient(const Vector& theta, const EpisodeBatch& batch, Vector& grad);

  // --- acting ---------------------------------------------------------------------------------------
  /// ε-greedy actions for one env step: obs obs_dim × E·N, masks n_actions × E·N; `hidden`
  /// (H × E·N, zero at an episode start; the caller zeroes finished copies' columns) advances.
  void act(const remarl::Matrix& obs, const FlagMatrix& masks, double epsilon, Rng& rng, Matrix& hidden,
           VectorI& actions);

  /// Greedy (masked argmax) actions with the learner's own evaluation memory (see reset_memory).
  void act_greedy(const remarl::Matrix& obs, const FlagMatrix& masks, VectorI& actions);
  /// Forgets the evaluation memory (every copy starts a new episode): evaluate_episodes calls
  /// it after each env reset.
  void reset_memory() { eval_hidden_.resize(0, 0); }
  /// Zeroes the evaluation memory of copies whose episode ended (they auto-reset).
  void observe_episode_ends(const Flags& terminated, const Flags& truncated) {
    if (eval_hidden_.cols() == 0) return;
    const Index N = cfg_.num_agents;
    for (Index e = 0; e < terminated.size(); ++e)
      if (terminated(e) != 0 || truncated(e) != 0) eval_hidden_.middleCols(e * N, N).setZero();
  }

  // --- checkpoints ----------------------------------------------------------------------------------
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    const std::string p(prefix);
    w.put(p + "mixing", static_cast<std::int64_t>(cfg_.mixing));
    nn::put_adam_network(w, p + "theta", state_.theta, adam_.state());
    w.put(p + "target", state_.target);
    w.put(p + "updates", state_.updates);
    w.put(p + "grad_steps", state_.grad_steps);
  }
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    const std::string p(prefix);
    const auto mixing = r.template get<std::int64_t>(p + "mixing");
    REMARL_CHECK(mixing == static_cast<std::int64_t>(cfg_.mixing), "remarl::ValueBasedLearner::load: '", p,
                 "mixing' is ", mixing, " vs this learner's ", static_cast<int>(cfg_.mixing), " (",
                 mixing_name(cfg_.mixing), "); load into a learner of the checkpoint's algorithm");
    State st = state();
    nn::get_adam_network(r, p + "theta", st.theta, st.adam);
    r.get(p + "target", st.target, st.theta.size(), 1);
    st.updates = r.template get<std::int64_t>(p + "updates");
    st.grad_steps = r.template get<std::int64_t>(p + "grad_steps");
    check_entry_finite("remarl::ValueBasedLearner::load", p + "target", st.target);
    check_entry_range("remarl::ValueBasedLearner::load", p + "updates", st.updates, 0, kMaxLoadedCounter);
    check_entry_range("remarl::ValueBasedLearner::load", p + "grad_steps", st.grad_steps, 0, kMaxLoadedCounter);
    restore(st);
  }

 private:
  static const ValueBasedConfig& validated(const ValueBasedConfig& c) {
    c.validate("remarl::ValueBasedLearner");
    return c;
  }
  static QNet checked_network(QNet net, const ValueBasedConfig& c) {
    REMARL_CHECK(net.input_size() == c.input_size() && net.output_size() == c.n_actions,
                 "remarl::ValueBasedLearner: the Q-network maps ", net.input_size(), " -> ", net.output_size(),
                 " vs expected ", c.input_size(), " -> ", c.n_actions, " (obs_dim",
                 c.agent_id ? " + num_agents (agent id)" : "", " -> n_actions)");
    return net;
  }
  /// Rows of the agents' recurrent state.
  [[nodiscard]] Index hidden_rows() const { return static_cast<Index>(net_.hidden_size()); }
  void sync_adam() const { state_.adam = adam_.state(); }
  [[nodiscard]] ThreadPool* pool() noexcept { return cfg_.num_threads > 1 ? &pool_ : nullptr; }

  /// One gradient chunk's workspaces (chunk c's networks run over its episodes only).
  struct Chunk {
    Workspace ws;
    typename QNetwork::Cache cache, target_cache;
    typename QmixMixer<T>::Workspace qmix, qmix_target;
    typename VdnMixer<T>::Workspace vdn;
  };
  /// A chunk's unnormalised loss terms: Σ squared TD errors, Σ trained values, Σ targets, FLOPs.
  using ChunkRecord = std::array<double, 4>;

  /// The loss's normaliser: the batch's filled steps (× N for IQL, whose terms are per agent).
  [[nodiscard]] double normaliser(const EpisodeBatch& batch) const {
    REMARL_CHECK(batch.max_length >= 1,
                 "remarl::ValueBasedLearner: the batch holds no sampled episode; call buffer.sample first");
    double filled = 0;
    for (Index j = 0; j < batch.max_length * batch.batch_size(); ++j) filled += batch.filled(j) != 0 ? 1.0 : 0.0;
    return cfg_.mixing == ValueMixing::kIql ? filled * static_cast<double>(cfg_.num_agents) : filled;
  }

  static ValueBasedStats stats_of(const ChunkRecord& r, double count) {
    ValueBasedStats st;
    st.loss = r[0] / count;
    st.mean_q = r[1] / count;
    st.mean_target = r[2] / count;
    st.flops = r[3];
    return st;
  }

  /// The TD loss terms of episodes [b0, b0 + n) of `batch` (their columns of the one-pass
  /// computation, over the batch's first max_length + 1 steps), normalised by the whole batch's
  /// `count`: adds their gradient to `grad` and returns their unnormalised sums. Writes only `w`
  /// (chunks run in parallel). Chunk-local column (t·n + e)·N + i is the batch's
  /// (t·B + b0 + e)·N + i, entry t·n + e the batch's t·B + b0 + e.
  ChunkRecord chunk_loss_and_gradient(const Vector& theta, const EpisodeBatch& batch, Index b0, Index n, double count,
                                      Vector& grad, Chunk& w) const {
    ChunkRecord rec{0.0, 0.0, 0.0, 0.0};
    Workspace& ws = w.ws;
    const Index B = batch.batch_size(), N = cfg_.num_agents, L = batch.max_length, S = L + 1, A = cfg_.n_actions;
    const Index nN = n * N, cols = S * nN, ln = L * n, BN = B * N;
    const auto batch_col = [&](Index col) { return (col / nN) * BN + b0 * N + col % nN; };
    const auto batch_entry = [&](Index j) { return (j / n) * B + b0 + j % n; };
    ws.steps = L;
    // Inputs [o_i ; e_i] of every stored step (the final observation at step L included).
    const Index D = cfg_.obs_dim;
    ws.x.resize(cfg_.input_size(), cols);
    for (Index t = 0; t < S; ++t)
      ws.x.topRows(D).middleCols(t * nN, nN) = batch.observations.middleCols(t * BN + b0 * N, nN).template cast<T>();
    if (cfg_.agent_id) {
      ws.x.bottomRows(N).setZero();
      for (Index c = 0; c < cols; ++c) ws.x(D + c % N, c) = T(1);
    }
    ws.h0.setZero(hidden_rows(), nN);
    const auto online = theta.head(agent_params_);
    const auto target = state_.target.head(agent_params_);
    if constexpr (requires { net_.forward(online, ws.x, ws.h0, w.cache); }) {
      ws.q = net_.forward(online, ws.x, ws.h0, w.cache);
      ws.q_target = net_.forward(target, ws.x, ws.h0, w.target_cache);
    } else {  // the SequenceNetwork call: every sequence starts at h0, no reset inside the window
      const FlagMatrix no_resets = FlagMatrix::Zero(nN, S);
      ws.q = net_.forward(online, ws.x, ws.h0, no_resets, w.cache);
      ws.q_target = net_.forward(target, ws.x, ws.h0, no_resets, w.target_cache);
    }
    const auto& masks = batch.action_masks;
    ws.q_taken.resize(N, ln);
    ws.v_next.resize(N, ln);
    for (Index t = 0; t < L; ++t)
      for (Index e = 0; e < n; ++e)
        for (Index i = 0; i < N; ++i) {
          const Index col = (t * n + e) * N + i, next = col + nN, j = t * n + e, next_mask = batch_col(next);
          ws.q_taken(i, j) = ws.q(batch.actions(batch_col(col)), col);
          const Index a_star = cfg_.double_q ? masked_argmax(ws.q, next, masks, next_mask)
                                             : masked_argmax(ws.q_target, next, masks, next_mask);
          ws.v_next(i, j) = ws.q_target(a_star, next);
        }
    const T gamma = T(cfg_.gamma), scale = T(cfg_.reward_scale);
    const auto discount = [&](Index g) { return batch.terminated(g) != 0 ? T(0) : gamma; };
    ws.dq.setZero(N, ln);
    double loss = 0, qsum = 0, ysum = 0;
    if constexpr (requires { net_.multiply_adds(); net_.backward_multiply_adds(); }) {
      const double net_fwd = 2.0 * static_cast<double>(net_.multiply_adds()) * static_cast<double>(cols);
      rec[3] = 2.0 * net_fwd + 2.0 * static_cast<double>(net_.backward_multiply_adds()) * static_cast<double>(cols);
    } else {
      rec[3] = std::numeric_limits<double>::quiet_NaN();  // a network without FLOP counts (nn/flops.hpp)
    }
    if (cfg_.mixing == ValueMixing::kIql) {
      ws.targets.resize(N, ln);
      for (Index j = 0; j < ln; ++j) {
        const Index g = batch_entry(j);
        for (Index i = 0; i < N; ++i) {
          const T y = scale * T(batch.rewards(g)) + discount(g) * ws.v_next(i, j);
          ws.targets(i, j) = y;
          if (batch.filled(g) == 0) continue;
          const T d = ws.q_taken(i, j) - y;
          loss += static_cast<double>(d) * static_cast<double>(d);
          qsum += static_cast<double>(ws.q_taken(i, j));
          ysum += static_cast<double>(y);
          ws.dq(i, j) = T(2.0 / count) * d;
        }
      }
    } else {
      Vector next_tot;
      if (cfg_.mixing == ValueMixing::kVdn) {
        ws.q_tot = vdn_.forward(Vector(), Matrix(), ws.q_taken, w.vdn);
        next_tot = ws.v_next.colwise().sum().transpose();
      } else {
        ws.s_now.resize(cfg_.state_dim, ln);
        ws.s_next.resize(cfg_.state_dim, ln);
        for (Index t = 0; t < L; ++t) {
          ws.s_now.middleCols(t * n, n) = batch.states.middleCols(t * B + b0, n).template cast<T>();
          ws.s_next.middleCols(t * n, n) = batch.states.middleCols((t + 1) * B + b0, n).template cast<T>();
        }
        const auto mix = theta.tail(mixer_params_);
        const auto mix_target = state_.target.tail(mixer_params_);
        next_tot = qmix_.forward(mix_target, ws.s_next, ws.v_next, w.qmix_target);
        ws.q_tot = qmix_.forward(mix, ws.s_now, ws.q_taken, w.qmix);
        rec[3] += 4.0 * 2.0 * static_cast<double>(qmix_.multiply_adds()) * static_cast<double>(ln);
      }
      ws.targets.resize(1, ln);
      ws.dq_tot.setZero(ln);
      for (Index j = 0; j < ln; ++j) {
        const Index g = batch_entry(j);
        const T y = scale * T(batch.rewards(g)) + discount(g) * next_tot(j);
        ws.targets(0, j) = y;
        if (batch.filled(g) == 0) continue;
        const T d = ws.q_tot(j) - y;
        loss += static_cast<double>(d) * static_cast<double>(d);
        qsum += static_cast<double>(ws.q_tot(j));
        ysum += static_cast<double>(y);
        ws.dq_tot(j) = T(2.0 / count) * d;
      }
      if (cfg_.mixing == ValueMixing::kVdn) {
        vdn_.backward(Vector(), w.vdn, ws.dq_tot, Eigen::Ref<Vector>(grad.head(0)), ws.dq);
      } else {
        auto dmix = grad.tail(mixer_params_);
        qmix_.backward(theta.tail(mixer_params_), w.qmix, ws.dq_tot, dmix, ws.dq);
      }
    }
    rec[0] = loss;
    rec[1] = qsum;
    rec[2] = ysum;
    // ∂L/∂Q(τ_t, ·) is nonzero at the taken action only; the final step L gets none.
    ws.dq_all.setZero(A, cols);
    for (Index t = 0; t < L; ++t)
      for (Index e = 0; e < n; ++e)
        for (Index i = 0; i < N; ++i) {
          const Index col = (t * n + e) * N + i;
          ws.dq_all(batch.actions(batch_col(col)), col) += ws.dq(i, t * n + e);
        }
    auto dagent = grad.head(agent_params_);
    net_.backward(online, w.cache, ws.dq_all, dagent, nullptr, nullptr);
    return rec;
  }

  const Matrix& step_q(const remarl::Matrix& obs, Matrix& hidden) {
    const Index N = cfg_.num_agents, D = cfg_.obs_dim;
    check_shape(obs, D, -1, "remarl::ValueBasedLearner::act", "observations", "obs_dim x num_envs*num_agents");
    REMARL_CHECK(obs.cols() % N == 0, "remarl::ValueBasedLearner::act: ", obs.cols(),
                 " observation columns, expected a multiple of num_agents = ", N);
    if (hidden.rows() != hidden_rows() || hidden.cols() != obs.cols()) hidden.setZero(hidden_rows(), obs.cols());
    act_x_.resize(cfg_.input_size(), obs.cols());
    act_x_.topRows(D) = obs.template cast<T>();
    if (cfg_.agent_id) {
      act_x_.bottomRows(N).setZero();
      for (Index c = 0; c < obs.cols(); ++c) act_x_(D + c % N, c) = T(1);
    }
    return net_.step(state_.theta.head(agent_params_), act_x_, hidden, act_cache_);
  }

  ValueBasedConfig cfg_;
  QNetwork net_;
  QmixMixer<T> qmix_;
  VdnMixer<T> vdn_;
  Index agent_params_, mixer_params_;
  Adam adam_;
  ThreadPool pool_;
  BasicChunkedGradient<T> step_;
  std::vector<Chunk> chunks_;
  std::vector<ChunkRecord> records_;  ///< per chunk: the last step's loss terms (shared over ranks)
  mutable State state_;
  const EpisodeBatch* batch_ = nullptr;
  typename QNetwork::Cache act_cache_;
  Matrix act_x_, eval_hidden_;
};

// Out of line (templates, not inline): a compiled-mode translation unit, which sees the `extern
// template` declaration below, compiles none of what they call (docs/architecture.md#compiled-mode).
template <class T, class QNet>
  requires(std::same_as<QNet, BasicRecurrentQNetwork<T>> || !std::same_as<T, Scalar> || StepSequenceNetwork<QNet>)
ValueBasedStats BasicValueBasedLearner<T, QNet>::update(const Policies& /*others*/, int level) {
  REMARL_CHECK(level == 1, "remarl::ValueBasedLearner::update: level ", level,
               " requested; IQL, VDN and QMIX have no recursive form (K must be 1). "
               "See docs/algorithms/value_based.md#recursion");
  REMARL_CHECK(batch_ != nullptr, "remarl::ValueBasedLearner::update: no batch; call set_batch first");
  const EpisodeBatch& batch = *batch_;
  const Index B = batch.batch_size(), C = cfg_.gradient_chunks;
  REMARL_CHECK(B >= C, "remarl::ValueBasedLearner::update: the batch holds ", B, " episodes for ", C,
               " gradient chunks, expected at least one episode per chunk");
  const double count = normaliser(batch);
  // Chunk c: episodes [B·c/C, B·(c+1)/C) into its own buffer; summed in chunk order.
  Vector& g = step_.sum(pool(), [&](Index c, Vector& chunk_grad) {
    const Index b0 = B * c / C, b1 = B * (c + 1) / C;
    records_[static_cast<std::size_t>(c)] =
        chunk_loss_and_gradient(state_.theta, batch, b0, b1 - b0, count, chunk_grad, chunks_[static_cast<std::size_t>(c)]);
  });
  step_.share(records_);  // the loss terms of the chunks other ranks computed (no-op in one process)
  ChunkRecord total{0.0, 0.0, 0.0, 0.0};
  for (const ChunkRecord& r : records_)
    for (std::size_t k = 0; k < total.size(); ++k) total[k] += r[k];
  ValueBasedStats st = stats_of(total, count);
  st.grad_norm = nn::clip_grad_norm({Eigen::Ref<Vector>(g)}, cfg_.max_grad_norm);
  st.finite = std::isfinite(st.loss) && std::isfinite(st.grad_norm);
  if (st.finite) adam_.step(state_.theta, g);
  ++state_.grad_steps;
  return st;
}

template <class T, class QNet>
  requires(std::same_as<QNet, BasicRecurrentQNetwork<T>> || !std::same_as<T, Scalar> || StepSequenceNetwork<QNet>)
ValueBasedStats BasicValueBasedLearner<T, QNet>::loss_and_gradient(const Vector& theta, const EpisodeBatch& batch, Vector& grad) {
  const double count = normaliser(batch);
  return stats_of(chunk_loss_and_gradient(theta, batch, 0, batch.batch_size(), count, grad, chunks_[0]), count);
}

template <class T, class QNet>
  requires(std::same_as<QNet, BasicRecurrentQNetwork<T>> || !std::same_as<T, Scalar> || StepSequenceNetwork<QNet>)
void BasicValueBasedLearner<T, QNet>::act(const remarl::Matrix& obs, const FlagMatrix& masks, double epsilon, Rng& rng, Matrix& hidden,
         VectorI& actions) {
  const Matrix& q = step_q(obs, hidden);
  epsilon_greedy(q, masks, epsilon, rng, actions);
}

template <class T, class QNet>
  requires(std::same_as<QNet, BasicRecurrentQNetwork<T>> || !std::same_as<T, Scalar> || StepSequenceNetwork<QNet>)
void BasicValueBasedLearner<T, QNet>::act_greedy(const remarl::Matrix& obs, const FlagMatrix& masks, VectorI& actions) {
  if (eval_hidden_.rows() != hidden_rows() || eval_hidden_.cols() != obs.cols())
    eval_hidden_.setZero(hidden_rows(), obs.cols());
  const Matrix& q = step_q(obs, eval_hidden_);
  if (actions.size() != q.cols()) actions.resize(q.cols());
  for (Index c = 0; c < q.cols(); ++c) actions(c) = static_cast<int>(masked_argmax(q, masks, c));
}

using ValueBasedLearner = BasicValueBasedLearner<Scalar>;

static_assert(Learner<ValueBasedLearner>, "remarl::ValueBasedLearner must model remarl::Learner (concepts/learner.hpp)");

#ifdef REMARL_COMPILED
// Compiled mode (remarl::compiled; docs/architecture.md#compiled-mode): compiled once, in src/value_based.cpp.
extern template class BasicValueBasedLearner<Scalar>;
#endif

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_VALUE_BASED_HPP
