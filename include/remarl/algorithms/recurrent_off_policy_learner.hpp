// remarl/algorithms/recurrent_off_policy_learner.hpp — MADDPG / FACMAC with recurrent actors over whole-episode replay (paper §5.2, SMAC).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_RECURRENT_OFF_POLICY_LEARNER_HPP
#define REMARL_ALGORITHMS_RECURRENT_OFF_POLICY_LEARNER_HPP

#include <array>
#include <cmath>
#include <concepts>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/algorithms/joint_action_layout.hpp"
#include "remarl/algorithms/off_policy_config.hpp"
#include "remarl/algorithms/off_policy_levels.hpp"
#include "remarl/algorithms/off_policy_parameters.hpp"
#include "remarl/algorithms/recurrent_actor.hpp"
#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/dense_gru_dense.hpp"
#include "remarl/objectives/deterministic_joint_critic.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Settings of a RecurrentOffPolicyLearner: OffPolicyConfig's (discrete actions only) plus the
/// recurrent ones. The defaults are the paper's SMAC settings (§5.2; FACMAC's facmac_smac.yaml,
/// docs/algorithms/refacmac.md#recurrent-agents): GRU 64 with one dense layer on either side,
/// input o_i + last action + agent one-hot, critic MLP 2 × 64, batches of 32 whole episodes from
/// the most recent 5000, ε 0.5 → 0.05 over 50k env steps, hard targets every 200 iterations,
/// Adam lr 0.0025 (actor) / 0.0005 (critic), gradient clip 10. `batch_size` counts episodes and
/// `buffer_capacity` episodes; `learning_starts` is in env steps.
struct RecurrentOffPolicyConfig : OffPolicyConfig {
  Index hidden = 64;                   ///< GRU state and dense-layer width of the actor
  Index max_episode_steps = 100;       ///< the env's episode limit (episodes are padded to it)
  Index target_update_interval = 200;  ///< hard target copy every this many iterations (0: Polyak τ each one)
  bool last_action = true;             ///< the actor also sees its previous action (one-hot)
  Index epochs = 1;                    ///< iterations per EpisodeRunner::run (train/episode_runner.hpp)
  /// λ of the critic's TD(λ) targets over each stored episode (FACMAC's facmac_smac.yaml: 0.8);
  /// 0 is the one-step target r_t + γ(1 − d_t) Q'(t+1).
  double td_lambda = 0.0;

  RecurrentOffPolicyConfig() {
    n_actions = 2;
    action_dim = 0;
    agent_id = true;
    shared_actor = true;
    actor_hidden = {};
    critic_hidden = {64, 64};
    batch_size = 32;
    buffer_capacity = 5000;
    lr = 0.0025;
    critic_lr = 0.0005;
    max_grad_norm = 10.0;
    learning_starts = 0;
    start_steps = 0;
  }

  void validate() const {
    OffPolicyConfig::validate();
    constexpr const char* w = "remarl::RecurrentOffPolicyConfig: ";
    REMARL_CHECK(discrete() && shared_actor, w, "n_actions ", n_actions, ", shared_actor ", shared_actor,
                 ", expected discrete actions (n_actions > 0) and one shared actor");
    REMARL_CHECK(hidden >= 1 && max_episode_steps >= 1 && epochs >= 1, w, "hidden ", hidden, ", max_episode_steps ",
                 max_episode_steps, ", epochs ", epochs, ", expected all >= 1");
    REMARL_CHECK(target_update_interval >= 0, w, "target_update_interval is ", target_update_interval,
                 ", expected >= 0 (0: Polyak averaging with tau)");
    REMARL_CHECK(td_lambda >= 0.0 && td_lambda <= 1.0, w, "td_lambda is ", td_lambda,
                 ", expected 0 <= td_lambda <= 1 (0: one-step targets)");
  }
  /// Env steps before the first iteration (EpisodeRunner's contract).
  [[nodiscard]] std::int64_t learn_after() const noexcept { return learning_starts; }
  [[nodiscard]] EpisodeSpec episode_spec(Index num_envs) const {
    return EpisodeSpec{.capacity = buffer_capacity, .max_steps = max_episode_steps, .num_envs = num_envs,
                       .num_agents = num_agents, .obs_dim = obs_dim, .state_dim = state_dim, .n_actions = n_actions};
  }
  [[nodiscard]] RecurrentActorInput actor_input() const noexcept {
    return {.num_agents = num_agents, .obs_dim = obs_dim, .n_actions = n_actions, .last_action = last_action,
            .agent_id = agent_id};
  }
};

/// MADDPG and FACMAC (and through Recursion<K, ·> ReMADDPG / ReFACMAC) with a shared recurrent
/// actor trained on batches of whole episodes: the recurrent form of OffPolicyLearner's
/// discrete actor step (same critics, levels and losses), for SMAX with the paper's SMAC
/// settings. The critic is a JointActionCritic over per-step inputs (s_t, o_t, a_t), so
/// CentralQCritic (MADDPG) and FactoredQCritic<QmixMixer> (FACMAC) serve unchanged.
///
/// One iteration on an EpisodeBatch (B episodes, longest L; `set_batch`):
/// @code
/// begin_update();        // TD step over the L·B steps: y_t = r_t + γ(1 − d_t) Q'(s_{t+1}, ā'_{t+1}),
///                        // ā' the target actor's masked argmax, unrolled over steps 0..L; with
///                        // td_lambda = λ > 0 the TD(λ) target of each episode instead (td_targets)
/// update(p, k) k = 1..K  // actor level k: the actor unrolled over steps 0..L−1 from h = 0,
///                        // straight-through Gumbel-softmax actions, others as OffPolicyLearner's
/// end_update();          // hard target copy every target_update_interval iterations
/// @endcode
/// **Masking.** A padded step (filled = 0) has weight 0 in every loss, its critic and actor
/// output gradients are exactly zero, and the losses are means over the batch's filled steps:
/// a padded step changes nothing (tests/recurrent_off_policy_test.cpp asserts it bit for bit).
/// Padded inputs are zeros; since the padding lies after each episode's end, the GRU's earlier
/// states never see it.
/// **Chunks.** The B episodes split into `gradient_chunks` fixed chunks of whole episodes,
/// gradients summed in chunk order (ChunkedGradient): results depend on the chunk count only.
/// @tparam Critic a JointActionCritic over float with `init(θ, rng)`.
/// @tparam Net a SequenceNetwork with `final_state(cache)` (nn::DenseGruDense by default).
template <JointActionCritic Critic, SequenceNetwork Net = nn::DenseGruDense>
class RecurrentOffPolicyLearner {
 public:
  using Policies = Vector;
  using Network = Net;
  using State = OffPolicyParameters::State;

  /// @throws remarl::Error when the config is invalid or the networks' sizes do not fit it.
  RecurrentOffPolicyLearner(const RecurrentOffPolicyConfig& config, Critic critic, Net net)
      : cfg_((config.validate(), config)),
        in_(config.actor_input()),
        net_(std::move(net)),
        critic_(std::move(critic)),
        pool_(config.num_threads),
        p_(net_.num_parameters(), critic_.num_parameters(), config, "remarl::RecurrentOffPolicyLearner"),
        chunks_(static_cast<std::size_t>(config.gradient_chunks)),
        chunk_stats_(static_cast<std::size_t>(config.gradient_chunks)) {
    constexpr const char* who = "remarl::RecurrentOffPolicyLearner: ";
    REMARL_CHECK(net_.input_size() == in_.size() && net_.output_size() == cfg_.n_actions, who, "the actor maps ",
                 net_.input_size(), " -> ", net_.output_size(), " vs expected ", in_.size(), " -> ", cfg_.n_actions,
                 " (obs_dim + n_actions last-action + num_agents id inputs, one logit per action)");
    REMARL_CHECK(critic_.num_agents() == cfg_.num_agents && critic_.action_dim() == cfg_.n_actions, who,
                 "the critic is for ", critic_.num_agents(), " agents of action_dim ", critic_.action_dim(),
                 " vs expected ", cfg_.num_agents, " agents of one-hot width n_actions = ", cfg_.n_actions);
    Rng init(cfg_.seed);
    net_.init(p_.actor, init);
    critic_.init(p_.critic, init);
    p_.copy_targets();
    const auto tau = static_cast<Scalar>(cfg_.gumbel_tau);
    for (Chunk& w : chunks_) {
      w.djc.emplace(critic_, 0);
      w.own.gs = w.prev.gs = nn::GumbelSoftmax(tau);
    }
  }
  /// The default actor: nn::DenseGruDense(input, hidden, {}, n_actions), FACMAC's `qmixrnn`.
  RecurrentOffPolicyLearner(const RecurrentOffPolicyConfig& config, Critic critic)
    requires std::same_as<Net, nn::DenseGruDense>
      : RecurrentOffPolicyLearner(config, std::move(critic),
                                  Net((config.validate(), config.actor_input().size()), config.hidden, {},
                                      config.n_actions)) {}

  [[nodiscard]] const RecurrentOffPolicyConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] const Net& network() const noexcept { return net_; }
  [[nodiscard]] const Critic& critic() const noexcept { return critic_; }
  [[nodiscard]] EpisodeSpec episode_spec(Index num_envs) const { return cfg_.episode_spec(num_envs); }
  [[nodiscard]] Vector& actor_parameters() noexcept { return p_.actor; }
  [[nodiscard]] const Vector& actor_parameters() const noexcept { return p_.actor; }
  [[nodiscard]] Vector& critic_parameters() noexcept { return p_.critic; }
  [[nodiscard]] const Vector& critic_parameters() const noexcept { return p_.critic; }
  [[nodiscard]] const Vector& target_actor_parameters() const noexcept { return p_.target_actor; }
  [[nodiscard]] const Vector& target_critic_parameters() const noexcept { return p_.target_critic; }
  /// The last critic step's and actor level's summed gradient (after clipping).
  [[nodiscard]] const Vector& critic_gradient() const noexcept { return p_.critic_step.gradient(); }
  [[nodiscard]] const Vector& actor_gradient() const noexcept { return p_.actor_step.gradient(); }
  [[nodiscard]] std::int64_t iterations() const noexcept { return p_.iterations; }
  /// Dense-layer FLOPs of the last begin_update and actor levels (nn/flops.hpp's rule).
  [[nodiscard]] double last_flops() const noexcept { return flops_; }
  /// Recursion's hook (OffPolicyLearner::plan_levels): the coming update's last level.
  void plan_levels(int last) noexcept { levels_.plan(last); }
  /// See OffPolicyLearner::set_communicator (replicated buffer, same batches on every rank).
  void set_communicator(Communicator* comm) { p_.set_communicator(comm); }

  // ---- Learner contract ----------------------------------------------------------------------
  [[nodiscard]] const State& state() const { return p_.state(); }
  void save_state(State& out) const { p_.save_state(out); }
  void restore(const State& s) { p_.restore(s); }
  [[nodiscard]] const Policies& policies() const noexcept { return p_.actor; }

  /// The batch of the next iteration (kept by pointer: it must outlive the iteration).
  void set_batch(const EpisodeBatch& batch) {
    const EpisodeSpec& s = batch.spec();
    REMARL_CHECK(s.num_agents == cfg_.num_agents && s.obs_dim == cfg_.obs_dim && s.state_dim == cfg_.state_dim &&
                     s.n_actions == cfg_.n_actions && s.max_steps == cfg_.max_episode_steps &&
                     batch.batch_size() == cfg_.batch_size,
                 "remarl::RecurrentOffPolicyLearner::set_batch: the batch holds ", batch.batch_size(),
                 " episodes of agents ", s.num_agents, ", obs_dim ", s.obs_dim, ", state_dim ", s.state_dim,
                 ", n_actions ", s.n_actions, ", max_steps ", s.max_steps, " vs the learner's ", cfg_.batch_size, ", ",
                 cfg_.num_agents, ", ", cfg_.obs_dim, ", ", cfg_.state_dim, ", ", cfg_.n_actions, ", ",
                 cfg_.max_episode_steps, "; build it with EpisodeBatch(learner.episode_spec(E), batch_size)");
    REMARL_CHECK(batch.max_length >= 1 && batch.max_length <= s.max_steps,
                 "remarl::RecurrentOffPolicyLearner::set_batch: the batch's max_length is ", batch.max_length,
                 ", expected 1..max_steps (sample it from an EpisodeBuffer first)");
    batch_ = &batch;
    for (Chunk& w : chunks_) w.ready = false;
    flops_ = 0.0;
  }

  /// The critic's TD step over every filled step of the batch (once per iteration).
  OffPolicyCriticStats begin_update() {
    const EpisodeBatch& b = checked_batch("begin_update");
    const Index N = cfg_.num_agents, L = b.max_length, R = td_replicas();
    const double count = filled_count(b);
    const auto gamma = static_cast<Scalar>(cfg_.gamma);
    const auto scale = static_cast<Scalar>(2.0 / count);
    const double norm = p_.critic_step.step(
        pool(),
        [&](Index c, Vector& g) {
          Chunk& w = prepared(static_cast<int>(c));
          const Index n = w.n, nN = n * N, T = L * n;
          w.target.forward(net_, p_.target_actor, w.x.view(), L + 1, nN);
          w.target.greedy(w.masks.view().middleCols(nN, T * N), nN);
          const JointActionBatch<Scalar> next{w.states.view().middleCols(n, T), w.obs.view().middleCols(nN, T * N),
                                              detail::replicated(joint_view(w.target.y), R, w.next_joint), R};
          const Vector& q_next = critic_.q(p_.target_critic, next, w.critic);
          td_targets(b, w, q_next, R, gamma);
          const JointActionBatch<Scalar> now{w.states.view().leftCols(T), w.obs.view().leftCols(T * N),
                                             detail::replicated(joint_view(w.one_hot), R, w.now_joint), R};
          const Vector& q = critic_.q(p_.critic, now, w.critic);
          w.dq.resize(T * R);
          std::array<double, 3> st{0.0, 0.0, 0.0};
          for (Index k = 0; k < T * R; ++k) {
            const Scalar m = w.weight(k / R), d = q(k) - w.y(k);
            w.dq(k) = scale * m * d;
            st[0] += static_cast<double>(m * d * d);
            st[1] += static_cast<double>(m * q(k));
            st[2] += static_cast<double>(m * w.y(k));
          }
          chunk_stats_[static_cast<std::size_t>(c)] = st;
          critic_.backward(p_.critic, w.critic, w.dq, g, w.dq_da);
        },
        p_.critic, p_.critic_adam, static_cast<Scalar>(cfg_.critic_lr), cfg_.max_grad_norm);
    p_.critic_step.share(chunk_stats_);
    OffPolicyCriticStats s;
    for (const auto& st : chunk_stats_) {
      s.critic_loss += st[0];
      s.mean_q += st[1];
      s.mean_target += st[2];
    }
    const double samples = count * static_cast<double>(R);
    s.critic_loss /= samples;
    s.mean_q /= samples;
    s.mean_target /= samples;
    s.grad_norm = norm;
    s.finite = std::isfinite(norm) && std::isfinite(s.critic_loss);
    flops_ += critic_step_flops(L);
    ++p_.critic_steps;
    return s;
  }

  /// Actor level `level` against `others` (the level-(k−1) actor parameters; not read at level
  /// 1): OffPolicyLearner::update's step with the actor unrolled over the episodes. The loss is
  /// −(mean over filled steps of Q_tot) for FACMAC, −(mean over filled steps and agents of
  /// Q(s, a^(i))) for MADDPG. Every level draws the same Gumbel noise (one stream per iteration
  /// and chunk), the others' level-(k−1) actions included. `level_step`, `level_lr`,
  /// `level_inner_steps` and `maddpg_others` act as in OffPolicyLearner::update; levels k >= 2
  /// report grad_change and others_change (the RMS over the filled steps' action entries).
  OffPolicyActorStats update(const Policies& others, int level) {
    const EpisodeBatch& b = checked_batch("update");
    REMARL_CHECK(level >= 1, "remarl::RecurrentOffPolicyLearner::update: level is ", level, ", expected >= 1");
    REMARL_CHECK(level == 1 || others.size() == p_.actor.size(), "remarl::RecurrentOffPolicyLearner::update: the level-",
                 level - 1, " policies hold ", others.size(), " parameters vs expected ", p_.actor.size());
    const Index N = cfg_.num_agents, L = b.max_length, A = cfg_.n_actions;
    const bool centralised = level == 1 && cfg_.style == OffPolicyStyle::kFacmac;
    const double count = filled_count(b);
    const auto weight = static_cast<Scalar>(cfg_.style == OffPolicyStyle::kFacmac ? 1.0 / count
                                                                                   : 1.0 / (count * static_cast<double>(N)));
    const bool look = levels_.look(cfg_.level_step, level), keep = levels_.keep(level);
    levels_.begin(level);
    bool store = keep;  // the others' actions of level 1's first step (at θ) only
    const auto chunk_gradient = [&](Index c, Vector& g) {
      Chunk& w = prepared(static_cast<int>(c));
      const Index n = w.n, nN = n * N, T = L * n;
      const auto masks = w.masks.view().leftCols(T * N);
      Rng noise = gumbel_stream(c);
      w.own.forward(net_, p_.actor, w.x.view(), L, nN);
      w.own.sample(masks, noise);
      double q_sum = 0.0, others_sq = 0.0;
      if (centralised) {
        const JointActionBatch<Scalar> joint{w.states.view().leftCols(T), w.obs.view().leftCols(T * N), joint_view(w.own.y), 1};
        const Vector& q = critic_.q(p_.critic, joint, w.critic);
        w.dq.resize(T);
        for (Index j = 0; j < T; ++j) {
          w.dq(j) = -weight * w.weight(j);
          q_sum += static_cast<double>(w.weight(j) * q(j));
        }
        critic_action_gradient(critic_, p_.critic, w.critic, w.dq, w.dq_da, w.scratch);
        w.da = Eigen::Map<const Matrix>(w.dq_da.data(), A, T * N);
        if (store) keep_others(w, w.own.y);
      } else {
        if (level == 1) {
          const Eigen::Ref<const Matrix> a_others = cfg_.maddpg_others == MaddpgOthers::kPolicy
                                                        ? Eigen::Ref<const Matrix>(w.own.y)
                                                        : Eigen::Ref<const Matrix>(w.one_hot.view());
          w.djc->evaluate(p_.critic, w.states.view().leftCols(T), w.obs.view().leftCols(T * N), w.own.y, a_others);
          if (store) keep_others(w, a_others);
        } else {
          Rng same = gumbel_stream(c);
          w.prev.forward(net_, others, w.x.view(), L, nN);
          w.prev.sample(masks, same);
          w.djc->evaluate(p_.critic, w.states.view().leftCols(T), w.obs.view().leftCols(T * N), w.own.y, w.prev.y);
          if (levels_.valid())
            for (Index k = 0; k < T * N; ++k)
              if (w.weight(k / N) != 0)
                others_sq += (w.prev.y.col(k) - w.others1.view().col(k)).template cast<double>().squaredNorm();
        }
        w.da.resize(A, T * N);
        for (Index k = 0; k < T * N; ++k) {
          const Scalar m = w.weight(k / N);
          w.da.col(k) = (-weight * m) * w.djc->action_gradient().col(k);
          q_sum += static_cast<double>(m * w.djc->q()(k));
        }
      }
      chunk_stats_[static_cast<std::size_t>(c)] = {-static_cast<double>(weight) * q_sum, q_sum, others_sq};
      w.own.backward(net_, p_.actor, w.da, g);
    };
    double norm = 0.0;
    const int inner = look ? cfg_.level_inner_steps : 1;
    if (look) {
      norm = OffPolicyLevels::plain_steps(
          p_.actor_step, pool(), chunk_gradient, p_.actor, cfg_.level_lr, inner,
          [&](const Vector& g) {
            p_.actor_step.share(chunk_stats_);  // the statistics of the step at θ
            levels_.record(g, level, keep);
            stats_ws_ = chunk_stats_;
          },
          [&] { store = false; });
      chunk_stats_ = stats_ws_;
    } else {
      norm = levels_.optimizer_step(p_.actor_step, pool(), chunk_gradient, p_.actor, p_.actor_adam, static_cast<Scalar>(cfg_.lr),
                                    cfg_.max_grad_norm, level, keep);
      p_.actor_step.share(chunk_stats_);
    }
    OffPolicyActorStats s;
    double q_sum = 0.0, others_sq = 0.0;
    for (const auto& st : chunk_stats_) {
      s.actor_loss += st[0];
      q_sum += st[1];
      others_sq += st[2];
    }
    s.mean_q = q_sum / (centralised ? count : count * static_cast<double>(N));
    s.grad_norm = norm;
    levels_.report(s, level, others_sq, count * static_cast<double>(N * A));
    s.finite = std::isfinite(norm) && std::isfinite(s.actor_loss);
    levels_.end(keep);
    flops_ += static_cast<double>(inner) * actor_level_flops(L, level);
    ++p_.actor_steps;
    return s;
  }

  /// After the last level: the hard target copy every target_update_interval iterations (0:
  /// Polyak averaging θ' ← (1 − τ)θ' + τθ every iteration).
  void end_update() {
    ++p_.iterations;
    if (cfg_.target_update_interval == 0) {
      p_.polyak(cfg_.tau);
    } else if (p_.iterations % cfg_.target_update_interval == 0) {
      p_.copy_targets();
    }
  }

  /// The Gumbel stream of chunk c in the current iteration (see OffPolicyLearner::gumbel_stream).
  [[nodiscard]] Rng gumbel_stream(Index c) const { return p_.gumbel_stream(c); }

  // ---- acting ----------------------------------------------------------------------------------
  /// Behaviour actions of one env step (EpisodeRunner's contract): ε-mixed softmax sampling.
  /// `memory` ((hidden + n_actions) × E·N: the GRU state over the last action's one-hot; the
  /// runner zeroes an ended copy's columns, which starts its next episode afresh) advances.
  void act(const Matrix& obs, const FlagMatrix& masks, double epsilon, Rng& rng, Matrix& memory, VectorI& actions) {
    const Matrix& logits = step_logits(obs, memory);
    epsilon_softmax(act_cat_, logits, masks, epsilon, rng, actions);
    remember(actions, memory);
  }
  /// Greedy (masked argmax) actions with the learner's own evaluation memory.
  void act_greedy(const Matrix& obs, const FlagMatrix& masks, VectorI& actions) {
    const Matrix& logits = step_logits(obs, eval_memory_);
    actions.resize(logits.cols());
    for (Index c = 0; c < logits.cols(); ++c) actions(c) = static_cast<int>(masked_argmax(logits, masks, c));
    remember(actions, eval_memory_);
  }
  /// Every copy starts a new episode (evaluate_episodes calls it after each env reset).
  void reset_memory() { eval_memory_.resize(0, 0); }
  /// Zeroes the evaluation memory of copies whose episode ended (they auto-reset).
  void observe_episode_ends(const Flags& terminated, const Flags& truncated) {
    if (eval_memory_.cols() == 0) return;
    const Index N = cfg_.num_agents;
    for (Index e = 0; e < terminated.size(); ++e)
      if (terminated(e) != 0 || truncated(e) != 0) eval_memory_.middleCols(e * N, N).setZero();
  }

  // ---- cost --------------------------------------------------------------------------------------
  /// Dense-layer FLOPs of one iteration with `levels` levels on a batch whose longest episode
  /// has `steps` steps: the critic step (target actor over steps + 1, target critic, critic
  /// forward + backward over the steps·B transitions) and per level the actor's forward and
  /// backward through time, the critic's action-gradient pass, the level-(k−1) actor forward.
  [[nodiscard]] double iteration_flops(int levels, Index steps) const {
    double total = critic_step_flops(steps);
    for (int k = 1; k <= levels; ++k) {
      const bool look = cfg_.level_step == LevelStep::kGradient && k < levels;  // level_inner_steps passes
      total += static_cast<double>(look ? cfg_.level_inner_steps : 1) * actor_level_flops(steps, k);
    }
    return total;
  }

  // ---- checkpoints -------------------------------------------------------------------------------
  /// OffPolicyLearner's layout (OffPolicyParameters::save / load: every key, shape, float and
  /// counter is checked before the learner changes).
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    p_.save(w, prefix);
  }
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    p_.load(r, prefix);
  }

 private:
  /// Chunk c's episodes [b0, b0 + n) of the current batch, in chunk-local time-major layout.
  struct Chunk {
    Index b0 = 0, n = 0;
    bool ready = false;  ///< the inputs below are the current batch's
    // The inputs keep the longest batch's storage (nn::GrowMatrix; docs/architecture.md#freed-memory).
    nn::GrowMatrix<Scalar> x;            ///< actor inputs, steps 0..L
    nn::GrowMatrix<std::uint8_t> masks;  ///< n_actions × (L+1)·n·N
    nn::GrowMatrix<Scalar> states, obs;  ///< state_dim × (L+1)·n, obs_dim × (L+1)·n·N
    nn::GrowMatrix<Scalar> one_hot;      ///< n_actions × L·n·N: the buffer's actions
    Vector weight;       ///< L·n: 1 where the step is filled, else 0
    RecurrentActorPass<Net> own, prev, target;
    typename Critic::Workspace critic;
    std::optional<DeterministicJointCritic<Critic>> djc;
    Vector y, dq, scratch;
    Matrix dq_da, da, next_joint, now_joint;
    nn::GrowMatrix<Scalar> others1;  ///< the others' actions level 1 responded to (diagnostics of levels k >= 2)
  };

  [[nodiscard]] ThreadPool* pool() noexcept { return cfg_.num_threads > 1 ? &pool_ : nullptr; }

  const EpisodeBatch& checked_batch(const char* where) const {
    REMARL_CHECK(batch_ != nullptr, "remarl::RecurrentOffPolicyLearner::", where,
                 ": no batch; call set_batch(batch) with an EpisodeBatch sampled from the episode buffer first");
    return *batch_;
  }
  static double filled_count(const EpisodeBatch& b) {
    double filled = 0;
    for (Index j = 0; j < b.max_length * b.batch_size(); ++j) filled += b.filled(j) != 0 ? 1.0 : 0.0;
    REMARL_CHECK(filled >= 1, "remarl::RecurrentOffPolicyLearner: the batch has no filled step");
    return filled;
  }
  /// w.y = the TD targets of chunk w's L·n transitions (R replicas each) from the target values
  /// q_next(j·R + r) = Q'(t+1) of transition j = t·n + e. One-step (td_lambda = 0): y_t = r_t +
  /// γ(1 − d_t) Q'(t+1). TD(λ), backwards over each episode as FACMAC's build_td_lambda_targets:
  /// y_t = r_t + γ(1 − d_t) ((1 − λ) Q'(t+1) + λ G_{t+1}), where G_{t+1} = y_{t+1} while step t+1
  /// is filled and Q'(t+1) after the episode's last stored step (its bootstrap when truncated;
  /// a terminated step has d_t = 1). Padded steps get the one-step value (weight 0 in the loss).
  void td_targets(const EpisodeBatch& b, Chunk& w, const Vector& q_next, Index R, Scalar gamma) const {
    const Index n = w.n, T = b.max_length * n;
    w.y.resize(T * R);
    const auto lambda = static_cast<Scalar>(cfg_.td_lambda);
    for (Index j = T - 1; j >= 0; --j) {
      const Index e = entry(b, w, j);
      const Scalar bootstrap = b.terminated(e) != 0 ? Scalar(0) : gamma;
      const bool chained = lambda != Scalar(0) && b.filled(e) != 0 && j + n < T && b.filled(entry(b, w, j + n)) != 0;
      for (Index r = 0; r < R; ++r) {
        const Scalar q = q_next(j * R + r);
        const Scalar g = chained ? (Scalar(1) - lambda) * q + lambda * w.y((j + n) * R + r) : q;
        w.y(j * R + r) = b.rewards(e) + bootstrap * g;
      }
    }
  }
  /// The batch entry (t·B + b0 + e) of chunk-local transition j = t·n + e.
  static Index entry(const EpisodeBatch& b, const Chunk& w, Index j) {
    return (j / w.n) * b.batch_size() + w.b0 + j % w.n;
  }

  /// Chunk c with its inputs built from the current batch (once per batch).
  Chunk& prepared(int c) {
    Chunk& w = chunks_[static_cast<std::size_t>(c)];
    if (w.ready) return w;
    const EpisodeBatch& b = *batch_;
    const Index B = cfg_.batch_size, C = cfg_.gradient_chunks, N = cfg_.num_agents, L = b.max_length, S = L + 1;
    w.b0 = B * c / C;
    w.n = B * (c + 1) / C - w.b0;
    const Index n = w.n, nN = n * N, BN = B * N;
    in_.write(b, w.b0, n, S, w.x, w.masks);
    w.states.resize(cfg_.state_dim, S * n);
    w.obs.resize(cfg_.obs_dim, S * nN);
    for (Index t = 0; t < S; ++t) {
      w.states.view().middleCols(t * n, n) = b.states.middleCols(t * B + w.b0, n);
      w.obs.view().middleCols(t * nN, nN) = b.observations.middleCols(t * BN + w.b0 * N, nN);
    }
    w.one_hot.setZero(cfg_.n_actions, L * nN);
    auto one_hot = w.one_hot.view();
    w.weight.resize(L * n);
    for (Index j = 0; j < L * n; ++j) {
      const Index e = entry(b, w, j);
      w.weight(j) = b.filled(e) != 0 ? Scalar(1) : Scalar(0);
      for (Index i = 0; i < N; ++i) {
        const Index a = b.actions(e * N + i);
        REMARL_CHECK(a >= 0 && a < cfg_.n_actions, "remarl::RecurrentOffPolicyLearner: a stored action is ", a,
                     ", expected 0 <= a < n_actions = ", cfg_.n_actions);
        if (w.weight(j) != 0) one_hot(a, j * N + i) = Scalar(1);
      }
    }
    w.ready = true;
    return w;
  }

  static void keep_others(Chunk& w, const Eigen::Ref<const Matrix>& a) {
    w.others1.resize(a.rows(), a.cols());
    w.others1.view() = a;
  }

  /// An n_actions × T·N agent-column matrix read as the N·n_actions × T joint actions.
  template <class M>
  [[nodiscard]] Eigen::Map<const Matrix> joint_view(const M& agent_columns) const {
    return detail::joint_view(agent_columns, cfg_.num_agents, cfg_.n_actions);
  }
  [[nodiscard]] Index td_replicas() const { return detail::td_replicas(critic_); }

  const Matrix& step_logits(const Matrix& obs, Matrix& memory) {
    const Index H = net_.hidden_size(), A = cfg_.n_actions, cols = obs.cols();
    if (memory.rows() != H + A || memory.cols() != cols) memory.setZero(H + A, cols);
    in_.write_step(obs, memory.bottomRows(A), act_x_);
    act_h_ = memory.topRows(H);
    if (act_resets_.rows() != cols) act_resets_.setZero(cols, 1);
    const Matrix& logits = net_.forward(p_.actor, act_x_, act_h_, act_resets_, act_cache_);
    memory.topRows(H) = net_.final_state(act_cache_);
    return logits;
  }
  void remember(const VectorI& actions, Matrix& memory) const {
    const Index H = net_.hidden_size();
    memory.bottomRows(cfg_.n_actions).setZero();
    for (Index c = 0; c < actions.size(); ++c) memory(H + actions(c), c) = Scalar(1);
  }

  [[nodiscard]] double actor_forward_flops(Index columns) const {
    return 2.0 * static_cast<double>(net_.multiply_adds()) * static_cast<double>(columns);
  }
  [[nodiscard]] double critic_step_flops(Index steps) const {
    const double T = static_cast<double>(steps * cfg_.batch_size), R = static_cast<double>(td_replicas());
    return actor_forward_flops((steps + 1) * cfg_.batch_size * cfg_.num_agents) + critic_.forward_flops() * T * R +
           critic_.train_flops() * T * R;
  }
  [[nodiscard]] double actor_level_flops(Index steps, int level) const {
    const Index cols = steps * cfg_.batch_size * cfg_.num_agents;
    const double T = static_cast<double>(steps * cfg_.batch_size);
    const bool centralised = level == 1 && cfg_.style == OffPolicyStyle::kFacmac;
    double f = actor_forward_flops(cols) + 2.0 * static_cast<double>(net_.backward_multiply_adds()) * static_cast<double>(cols);
    f += critic_.action_gradient_flops() * (centralised ? T : T * static_cast<double>(cfg_.num_agents));
    if (level >= 2) f += actor_forward_flops(cols);
    return f;
  }

  RecurrentOffPolicyConfig cfg_;
  RecurrentActorInput in_;
  Net net_;
  Critic critic_;
  ThreadPool pool_;
  OffPolicyParameters p_;  ///< θ_μ, θ_Q, targets, Adam states, gradient steps, counters
  std::vector<Chunk> chunks_;
  std::vector<std::array<double, 3>> chunk_stats_;  ///< per chunk: loss, Q sum, the others' squared change
  std::vector<std::array<double, 3>> stats_ws_;     ///< a plain-step level's first-step statistics
  OffPolicyLevels levels_;
  const EpisodeBatch* batch_ = nullptr;
  double flops_ = 0.0;
  // Acting.
  Matrix act_x_, act_h_, eval_memory_;
  FlagMatrix act_resets_;
  typename Net::Cache act_cache_;
  nn::Categorical act_cat_;
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_RECURRENT_OFF_POLICY_LEARNER_HPP
