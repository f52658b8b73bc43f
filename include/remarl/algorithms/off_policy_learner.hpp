// remarl/algorithms/off_policy_learner.hpp — MADDPG and FACMAC as one level-aware learner over any JointActionCritic.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_OFF_POLICY_LEARNER_HPP
#define REMARL_ALGORITHMS_OFF_POLICY_LEARNER_HPP

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/algorithms/actor_pass.hpp"
#include "remarl/algorithms/epsilon_greedy.hpp"
#include "remarl/algorithms/joint_action_layout.hpp"
#include "remarl/algorithms/multi_agent_actor.hpp"
#include "remarl/algorithms/off_policy_config.hpp"
#include "remarl/algorithms/off_policy_levels.hpp"
#include "remarl/algorithms/off_policy_parameters.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/gumbel_softmax.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/nn/network_calls.hpp"
#include "remarl/objectives/deterministic_joint_critic.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The off-policy learner of the DDPG family for N agents: deterministic actors μ(o) (tanh,
/// shared or per agent), a JointActionCritic (MADDPG's CentralQCritic or FACMAC's
/// FactoredQCritic<Mixer>, or a user's), target copies of both with Polyak averaging, one Adam
/// each. It models remarl::Learner, so `Recursion<K, OffPolicyLearner<C>>` is ReMADDPG /
/// ReFACMAC (algorithms/maddpg.hpp, facmac.hpp; paper eq. 11-12).
///
/// One training iteration on a ReplayBatch handed over by `set_batch` is Recursion's update:
/// @code
/// begin_update();        // the critic's TD step, once per iteration (not recursed)
/// update(p, k) k = 1..K  // actor level k from the same θ_μ and Adam moments; others from p
/// end_update();          // Polyak: θ' ← (1 − τ) θ' + τ θ for actor and critic
/// @endcode
/// Level 1 (MADDPG): a_-i from the buffer; (FACMAC): every action μ(o) at once. Level k >= 2:
/// a_-i = μ_{θ^(k-1)}(o_-i), the others' level-(k−1) actions, through DeterministicJointCritic.
/// The critic and targets are untouched by the levels, so the level snapshot (`State`) is the
/// actor's parameters, its Adam moments and its step count alone. With `level_step = kGradient`
/// the levels below the last (Recursion says which, `plan_levels`) take plain gradient steps
/// instead of Adam's (eq. 2; docs/algorithms/refacmac.md#level-step). Levels k >= 2 report
/// `grad_change` and `others_change` against level 1 of the same iteration.
///
/// Layout: agent columns `b·N + i` as the replay batch holds them. Allocation: everything is
/// sized at construction for `batch_size`; an iteration allocates nothing.
/// @tparam Critic a JointActionCritic over float with `init(θ, rng)` (both bundled critics, over
/// their default MLPs or a user's Network).
/// @tparam ActorNet each agent's actor network (concepts/network.hpp): input obs_dim (+ N with
/// `shared_actor && agent_id`), output action_width() (the learner applies no output squashing:
/// nn::Mlp's default has a tanh output for continuous actions, a user's network brings its own).
/// Initialised with `init_uniform` when it has one (PyTorch's Linear init), else `init(θ, rng, 1)`.
template <JointActionCritic Critic, class ActorNet = nn::Mlp>
  requires Network<ActorNet>
class OffPolicyLearner {
 public:
  using Net = ActorNet;
  using Actor = BasicMultiAgentActor<Net>;
  /// What the other agents respond to: the actors' flat parameters θ_μ.
  using Policies = Vector;
  /// The level snapshot: what a level changes.
  using State = OffPolicyParameters::State;

  /// The default actor, an MLP from `config.actor_hidden` (ReLU; tanh output, or logits).
  /// @throws remarl::Error when the config is invalid or the critic's sizes do not fit it.
  OffPolicyLearner(const OffPolicyConfig& config, Critic critic)
    requires std::same_as<ActorNet, nn::Mlp>
      : OffPolicyLearner(config, default_actor(config), std::move(critic)) {}

  /// A user's actor network (`config.actor_hidden` is not read).
  /// @throws remarl::Error when the config is invalid or the network's or critic's sizes do not fit it.
  OffPolicyLearner(const OffPolicyConfig& config, ActorNet actor_net, Critic critic)
      : cfg_((config.validate(), config)),
        actor_(actor_spec(config), std::move(actor_net)),
        critic_(std::move(critic)),
        pool_(config.num_threads),
        p_(actor_.num_parameters(), critic_.num_parameters(), config, "remarl::OffPolicyLearner") {
    REMARL_CHECK(critic_.num_agents() == cfg_.num_agents && critic_.action_dim() == cfg_.action_width(),
                 "remarl::OffPolicyLearner: the critic is for ", critic_.num_agents(), " agents of action_dim ",
                 critic_.action_dim(), " vs the config's ", cfg_.num_agents, " agents of action_dim ",
                 cfg_.action_width(), cfg_.discrete() ? " (n_actions: the critic sees one-hot actions)" : "");
    Rng init(cfg_.seed);
    for (Index k = 0; k < actor_.num_networks(); ++k)
      detail::init_default(actor_.network(), actor_.parameters(p_.actor, k), init);
    critic_.init(p_.critic, init);
    p_.copy_targets();
    const int C = cfg_.gradient_chunks;
    chunks_.resize(static_cast<std::size_t>(C));
    chunk_stats_.assign(static_cast<std::size_t>(C), {});
    for (int c = 0; c < C; ++c) {
      const Index n = chunk_end(c) - chunk_begin(c);
      Chunk& w = chunks_[static_cast<std::size_t>(c)];
      w.djc.emplace(critic_, n);
      for (Pass* p : {&w.own, &w.prev, &w.target}) p->prepare(actor_, cfg_.gumbel_tau);
    }
  }

  [[nodiscard]] const OffPolicyConfig& config() const noexcept { return cfg_; }
  [[nodiscard]] const Actor& actor() const noexcept { return actor_; }
  [[nodiscard]] const Critic& critic() const noexcept { return critic_; }
  /// The replay layout this learner trains on (for the runner's ReplayBuffer).
  [[nodiscard]] ReplaySpec replay_spec(Index num_envs) const {
    return {.capacity = cfg_.buffer_capacity, .num_envs = num_envs, .num_agents = cfg_.num_agents,
            .obs_dim = cfg_.obs_dim, .state_dim = cfg_.state_dim, .n_actions = cfg_.n_actions,
            .action_dim = cfg_.action_dim};
  }

  // ---- parameters ----------------------------------------------------------------------------
  [[nodiscard]] Vector& actor_parameters() noexcept { return p_.actor; }
  [[nodiscard]] const Vector& actor_parameters() const noexcept { return p_.actor; }
  [[nodiscard]] Vector& critic_parameters() noexcept { return p_.critic; }
  [[nodiscard]] const Vector& critic_parameters() const noexcept { return p_.critic; }
  [[nodiscard]] Vector& target_actor_parameters() noexcept { return p_.target_actor; }
  [[nodiscard]] const Vector& target_actor_parameters() const noexcept { return p_.target_actor; }
  [[nodiscard]] Vector& target_critic_parameters() noexcept { return p_.target_critic; }
  [[nodiscard]] const Vector& target_critic_parameters() const noexcept { return p_.target_critic; }
  /// The last critic step's summed gradient (after clipping) and the last actor level's.
  [[nodiscard]] const Vector& critic_gradient() const noexcept { return p_.critic_step.gradient(); }
  [[nodiscard]] const Vector& actor_gradient() const noexcept { return p_.actor_step.gradient(); }
  /// Spreads the critic's and the actor's gradient chunks over `comm`'s ranks (nullptr or one
  /// rank: all here; ChunkedGradient). Every rank must hold the same parameters and sample the
  /// same batches (a replicated replay buffer, as remarl-train's data-parallel runs keep); the
  /// steps, and so the parameters, are then bit-identical to one process.
  /// @throws remarl::Error when the rank count does not divide gradient_chunks.
  void set_communicator(Communicator* comm) { p_.set_communicator(comm); }
  /// Recursion's hook: `last` is the last level of the coming update (with LevelStep::kGradient
  /// the levels below it take plain gradient steps; without this call every level is the last).
  void plan_levels(int last) noexcept { levels_.plan(last); }

  /// Completed iterations (end_update calls).
  [[nodiscard]] std::int64_t iterations() const noexcept { return p_.iterations; }

  // ---- Learner contract ----------------------------------------------------------------------
  /// Snapshot into storage kept across iterations (returned by reference, as the PPO learner's):
  /// a snapshot by value would allocate θ_μ and both Adam moments afresh every iteration, fresh
  /// pages that a K >= 2 iteration paid for in page faults.
  [[nodiscard]] const State& state() const { return p_.state(); }
  /// The snapshot written into `out` (same-size vectors: copied into its existing storage):
  /// Recursion's level-0 snapshot then costs one copy of θ_μ and both moments, not two.
  void save_state(State& out) const { p_.save_state(out); }
  void restore(const State& s) { p_.restore(s); }
  [[nodiscard]] const Policies& policies() const noexcept { return p_.actor; }

  /// The batch the next iteration trains on (kept by pointer: it must outlive the iteration).
  /// @throws remarl::Error when its spec or batch size does not fit this learner.
  void set_batch(const ReplayBatch& batch) {
    const ReplaySpec& s = batch.spec();
    REMARL_CHECK(s.num_agents == cfg_.num_agents && s.obs_dim == cfg_.obs_dim && s.state_dim == cfg_.state_dim &&
                     s.action_dim == cfg_.action_dim && s.n_actions == cfg_.n_actions,
                 "remarl::OffPolicyLearner::set_batch: the batch holds ", s.num_agents, " agents, obs_dim ", s.obs_dim,
                 ", state_dim ", s.state_dim, ", action_dim ", s.action_dim, ", n_actions ", s.n_actions,
                 " vs the learner's ", cfg_.num_agents, ", ", cfg_.obs_dim, ", ", cfg_.state_dim, ", ", cfg_.action_dim,
                 ", ", cfg_.n_actions);
    REMARL_CHECK(batch.batch_size() == cfg_.batch_size, "remarl::OffPolicyLearner::set_batch: the batch has ",
                 batch.batch_size(), " transitions vs the config's batch_size ", cfg_.batch_size);
    batch_ = &batch;
    own_valid_ = false;
  }

  /// The critic's TD step (once per iteration, before the actor levels):
  /// y = r + γ(1 − terminated) Q'(s', μ'(o')), L = mean_b (Q(s, a) − y)², one clipped Adam step.
  OffPolicyCriticStats begin_update() {
    const ReplayBatch& b = checked_batch("begin_update");
    own_valid_ = false;  // a new iteration: level 1 computes the actors' forward afresh
    const Index N = cfg_.num_agents, B = cfg_.batch_size, R = td_replicas();
    const Scalar gamma = static_cast<Scalar>(cfg_.gamma), scale = Scalar(2) / static_cast<Scalar>(B);
    const double norm = p_.critic_step.step(
        pool(),
        [&](Index c, Vector& g) {
          Chunk& w = chunks_[static_cast<std::size_t>(c)];
          const Index b0 = chunk_begin(static_cast<int>(c)), n = chunk_end(static_cast<int>(c)) - b0;
          // Target: the target actors' noise-free actions at o', the target critic at (s', o', a').
          w.target.forward(actor_, p_.target_actor, b.next_observations.middleCols(b0 * N, n * N),
                           masks_of(b.next_action_masks, b0, n), nullptr);
          const JointActionBatch<Scalar> next{b.next_states.middleCols(b0, n),
                                              b.next_observations.middleCols(b0 * N, n * N),
                                              detail::replicated(joint_view(w.target.y), R, w.next_joint), R};
          const Vector& q_next = critic_.q(p_.target_critic, next, w.critic);
          w.y.resize(n * R);
          for (Index t = 0; t < n; ++t)
            w.y.segment(t * R, R) = (b.rewards(b0 + t) + gamma * (Scalar(1) - static_cast<Scalar>(b.terminated(b0 + t))) *
                                                             q_next.segment(t * R, R).array())
                                        .matrix();
          const JointActionBatch<Scalar> now{b.states.middleCols(b0, n), b.observations.middleCols(b0 * N, n * N),
                                             detail::replicated(joint_view(buffer_actions(b, b0, n, w)), R, w.now_joint), R};
          const Vector& q = critic_.q(p_.critic, now, w.critic);
          // The gradient of Σ_r mean_b (Q_r − y_r)²: every critic of a per-agent family fits its
          // own target as if alone (R = 1: the one critic's mean squared TD error).
          w.dq = scale * (q - w.y);
          chunk_stats_[static_cast<std::size_t>(c)] = {(q - w.y).squaredNorm(), q.sum(), w.y.sum()};
          critic_.backward(p_.critic, w.critic, w.dq, g, w.dq_da);
        },
        p_.critic, p_.critic_adam, static_cast<Scalar>(cfg_.critic_lr), cfg_.max_grad_norm);
    p_.critic_step.share(chunk_stats_);  // the chunks other ranks computed (no-op in one process)
    OffPolicyCriticStats s;
    for (const auto& st : chunk_stats_) {
      s.critic_loss += st[0];
      s.mean_q += st[1];
      s.mean_target += st[2];
    }
    const double samples = static_cast<double>(B * td_replicas());
    s.critic_loss /= samples;
    s.mean_q /= samples;
    s.mean_target /= samples;
    s.grad_norm = norm;
    s.finite = std::isfinite(norm) && std::isfinite(s.critic_loss);
    ++p_.critic_steps;
    return s;
  }

  /// Actor level `level` (>= 1) against `others`, the level-(k−1) actor parameters (not read at
  /// level 1, where the others' actions are the buffer's (MADDPG) or the current ones (FACMAC)).
  /// One clipped Adam step on −(weighted mean of Q) + action_reg · mean(μ²).
  /// @throws remarl::Error when level < 1 or `others` has the wrong size.
  OffPolicyActorStats update(const Policies& others, int level) {
    const ReplayBatch& b = checked_batch("update");
    REMARL_CHECK(level >= 1, "remarl::OffPolicyLearner::update: level is ", level, ", expected >= 1");
    REMARL_CHECK(level == 1 || others.size() == p_.actor.size(), "remarl::OffPolicyLearner::update: the level-",
                 level - 1, " policies hold ", others.size(), " parameters vs expected ", p_.actor.size());
    const Index N = cfg_.num_agents, A = cfg_.action_width(), B = cfg_.batch_size;
    const bool centralised = level == 1 && cfg_.style == OffPolicyStyle::kFacmac;
    // FACMAC's loss is a mean over transitions (each transition's Q_tot carries all N actions),
    // MADDPG's over the N·B per-agent terms.
    const Scalar weight = cfg_.style == OffPolicyStyle::kFacmac ? Scalar(1) / static_cast<Scalar>(B)
                                                                : Scalar(1) / static_cast<Scalar>(B * N);
    const double action_reg = cfg_.discrete() ? 0.0 : cfg_.action_reg;
    const Scalar reg = static_cast<Scalar>(2.0 * action_reg / static_cast<double>(B * N * A));
    // A level below the last under LevelStep::kGradient: plain gradient steps (eq. 2).
    const bool look = levels_.look(cfg_.level_step, level);
    // Level 1 keeps its gradient and the others' actions for the diagnostics of levels k >= 2.
    const bool keep = levels_.keep(level);
    levels_.begin(level);
    bool store = keep;  // the others' actions of level 1's first step (at θ) only
    // Every level of an iteration starts from the same θ_μ (Recursion restores it), sees the same
    // batch and draws the same Gumbel noise, so μ(o) and its caches are level 1's: reuse them when
    // θ_μ is bit for bit the one level 1 ran at (any other change of θ_μ recomputes them).
    bool reuse_own = level >= 2 && own_valid_ &&
                     std::memcmp(own_theta_.data(), p_.actor.data(),
                                 static_cast<std::size_t>(p_.actor.size()) * sizeof(Scalar)) == 0;
    if (level == 1) {
      own_valid_ = false;  // until this level's passes are complete
      own_theta_ = p_.actor;
    }
    const auto chunk_gradient = [&](Index c, Vector& g) {
      Chunk& w = chunks_[static_cast<std::size_t>(c)];
      const Index b0 = chunk_begin(static_cast<int>(c)), n = chunk_end(static_cast<int>(c)) - b0;
      const auto obs = b.observations.middleCols(b0 * N, n * N);
      const auto states = b.states.middleCols(b0, n);
      // Discrete: every level draws the same Gumbel noise (one stream per iteration and chunk).
      const auto masks = masks_of(b.action_masks, b0, n);
      Rng noise = gumbel_stream(c);
      if (!reuse_own) w.own.forward(actor_, p_.actor, obs, masks, &noise);
      double q_sum = 0.0, others_sq = 0.0;
      if (centralised) {
        const JointActionBatch<Scalar> joint{states, obs, joint_view(w.own.y), 1};
        const Vector& q = critic_.q(p_.critic, joint, w.critic);
        q_sum = q.sum();
        w.dq.setConstant(n, -weight);
        critic_action_gradient(critic_, p_.critic, w.critic, w.dq, w.dq_da, w.scratch);
        w.da = Eigen::Map<const Matrix>(w.dq_da.data(), A, n * N);
        if (store) w.others1 = w.own.y;
      } else {
        if (level == 1) {
          if (cfg_.maddpg_others == MaddpgOthers::kPolicy) {
            w.djc->evaluate(p_.critic, states, obs, w.own.y, w.own.y);
            if (store) w.others1 = w.own.y;
          } else {
            const auto buffer = buffer_actions(b, b0, n, w);
            w.djc->evaluate(p_.critic, states, obs, w.own.y, buffer);
            if (store) w.others1 = buffer;
          }
        } else {
          Rng same = gumbel_stream(c);
          w.prev.forward(actor_, others, obs, masks, &same);
          w.djc->evaluate(p_.critic, states, obs, w.own.y, w.prev.y);
          if (levels_.valid()) others_sq = squared_distance(w.prev.y, w.others1);
        }
        q_sum = w.djc->q().sum();
        w.da = -weight * w.djc->action_gradient();
      }
      if (!cfg_.discrete()) w.da += reg * w.own.y;
      chunk_stats_[static_cast<std::size_t>(c)] = {-static_cast<double>(weight) * q_sum, q_sum, w.own.y.squaredNorm(),
                                                   others_sq};
      w.own.backward(actor_, p_.actor, w.da, g);
    };
    double norm = 0.0;
    if (look) {
      // θ ← θ − η_look ∇L, level_inner_steps times (each at the new θ, against the same others).
      norm = OffPolicyLevels::plain_steps(
          p_.actor_step, pool(), chunk_gradient, p_.actor, cfg_.level_lr, cfg_.level_inner_steps,
          [&](const Vector& g) {
            p_.actor_step.share(chunk_stats_);  // the statistics of the step at θ
            levels_.record(g, level, keep);
            if (cfg_.level_inner_steps > 1) stats_ws_ = chunk_stats_;
          },
          [&] {
            reuse_own = false;  // θ moved: the next inner step runs the actors afresh
            store = false;
          });
      if (cfg_.level_inner_steps > 1) {
        chunk_stats_ = stats_ws_;
        own_valid_ = false;  // the `own` passes are no longer at own_theta_
      } else if (level == 1) {
        own_valid_ = true;
      }
    } else {
      norm = levels_.optimizer_step(p_.actor_step, pool(), chunk_gradient, p_.actor, p_.actor_adam, static_cast<Scalar>(cfg_.lr),
                                    cfg_.max_grad_norm, level, keep);
      if (level == 1) own_valid_ = true;
      p_.actor_step.share(chunk_stats_);
    }
    OffPolicyActorStats s;
    double q_sum = 0.0, mu_sq = 0.0, others_sq = 0.0;
    for (const auto& st : chunk_stats_) {
      s.actor_loss += st[0];
      q_sum += st[1];
      mu_sq += st[2];
      others_sq += st[3];
    }
    s.actor_loss += action_reg * mu_sq / static_cast<double>(B * N * A);
    s.mean_q = q_sum / static_cast<double>(centralised ? B : B * N);
    s.grad_norm = norm;
    levels_.report(s, level, others_sq, static_cast<double>(B * N * A));
    s.finite = std::isfinite(norm) && std::isfinite(s.actor_loss);
    levels_.end(keep);
    ++p_.actor_steps;
    return s;
  }

  /// After the last level: Polyak averaging of the target actor and critic, θ' ← (1 − τ)θ' + τθ.
  void end_update() {
    p_.polyak(cfg_.tau);
    own_valid_ = false;
    ++p_.iterations;
  }

  // ---- acting (train/off_policy_runner.hpp) -------------------------------------------------
  /// Noise-free actions μ(o) (action_dim × columns, in [-1, 1]): test episodes and evaluation.
  void act_greedy(const Matrix& obs, Matrix& actions) { actions = actor_.forward(p_.actor, obs); }
  /// Exploration: μ(o) + N(0, noise²) per entry, clamped to [-1, 1] (FACMAC's cqmix controller).
  void act(const Matrix& obs, Rng& rng, Matrix& actions) {
    actions = actor_.forward(p_.actor, obs);
    const double sigma = cfg_.noise;
    for (Index c = 0; c < actions.cols(); ++c)
      for (Index r = 0; r < actions.rows(); ++r)
        actions(r, c) = std::clamp(actions(r, c) + static_cast<Scalar>(sigma * rng.normal()), Scalar(-1), Scalar(1));
  }
  /// Discrete behaviour: with probability ε a uniform available action, otherwise a sample of
  /// the masked softmax of the logits (FACMAC's ε-mixed softmax sampling on SMAC).
  void act(const Matrix& obs, const FlagMatrix& masks, double epsilon, Rng& rng, VectorI& actions) {
    cat_.compute(actor_.forward(p_.actor, obs), masks);
    actions.resize(obs.cols());
    cat_.sample(rng, actions);
    for (Index c = 0; c < actions.size(); ++c)
      if (rng.uniform() < epsilon) actions(c) = static_cast<int>(uniform_available(masks, c, rng));
  }
  /// Discrete evaluation: the masked argmax of the logits (an unavailable action is never chosen).
  void act_greedy(const Matrix& obs, const FlagMatrix& masks, VectorI& actions) {
    cat_.compute(actor_.forward(p_.actor, obs), masks);
    actions.resize(obs.cols());
    cat_.greedy(actions);
  }
  /// Discrete: a uniform available action per column.
  void act_uniform(const FlagMatrix& masks, Rng& rng, VectorI& actions) const {
    actions.resize(masks.cols());
    for (Index c = 0; c < masks.cols(); ++c) actions(c) = static_cast<int>(uniform_available(masks, c, rng));
  }
  /// Uniform random actions in [-1, 1] (the first start_steps env steps); `columns` agent columns.
  void act_uniform(Index columns, Rng& rng, Matrix& actions) const {
    actions.resize(cfg_.action_dim, columns);
    for (Index c = 0; c < columns; ++c)
      for (Index r = 0; r < cfg_.action_dim; ++r) actions(r, c) = static_cast<Scalar>(rng.uniform(-1.0, 1.0));
  }

  /// Discrete actions: the stream chunk c's Gumbel noise is drawn from in the next actor level
  /// (entry by entry, column-major over its n_actions × chunk-columns logits, nn::GumbelSoftmax):
  /// the same for every level of an iteration (levels restore the actor, not this stream),
  /// different across iterations.
  [[nodiscard]] Rng gumbel_stream(Index c) const { return p_.gumbel_stream(c); }

  // ---- cost ------------------------------------------------------------------------------------
  /// Dense-layer FLOPs of one iteration with `levels` actor levels (nn/flops.hpp's rule): the
  /// critic step (target actor forward, target critic forward, critic forward + backward), each
  /// level's critic action-gradient pass (N·B joint samples, or B for FACMAC's level 1), level
  /// 1's actor forward + backward, and for levels k >= 2 the level-(k−1) actor forward and the
  /// actor backward (their own forward is level 1's, reused: θ_μ is restored between levels);
  /// with LevelStep::kGradient each level below the last counts its level_inner_steps passes.
  [[nodiscard]] double iteration_flops(int levels) const {
    const double B = static_cast<double>(cfg_.batch_size), N = static_cast<double>(cfg_.num_agents);
    // (The Gumbel-softmax and one-hot work of discrete actions is O(n_actions) per column: not counted.)
    const Net& net = actor_.network();
    const double actor_fwd = detail::forward_flops(net) * B * N;
    const double actor_train = detail::forward_backward_flops(net) * B * N;
    const double R = static_cast<double>(td_replicas());
    double total = actor_fwd + critic_.forward_flops() * B * R + critic_.train_flops() * B * R;
    for (int k = 1; k <= levels; ++k) {
      const bool centralised = k == 1 && cfg_.style == OffPolicyStyle::kFacmac;
      // k >= 2: the level-(k−1) forward replaces the reused own forward, so the actor costs the same.
      double level = actor_train + critic_.action_gradient_flops() * (centralised ? B : B * N);
      // LevelStep::kGradient: a level below the last runs level_inner_steps passes, each after
      // the first with its own actor forward (θ moved).
      if (cfg_.level_step == LevelStep::kGradient && k < levels)
        level += static_cast<double>(cfg_.level_inner_steps - 1) * (level + actor_fwd);
      total += level;
    }
    return total;
  }

  // ---- checkpoints ---------------------------------------------------------------------------
  /// Writes everything an iteration depends on under `prefix`: actor and critic with their Adam
  /// states, both targets, the counters. `Writer` as PpoLearner::save's (use save_learner).
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    p_.save(w, prefix);
  }

  /// Reads what `save` wrote (every key, shape, float and counter is checked before the learner
  /// changes: OffPolicyParameters::load).
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    p_.load(r, prefix);
    own_valid_ = false;  // a loaded iteration count draws other Gumbel noise: no level-1 forward to reuse
  }

 private:
  using Pass = ActorPass<Net>;
  /// Per-chunk workspaces (chunk c handles transitions chunk_begin(c) … chunk_end(c) − 1).
  struct Chunk {
    Pass own, prev, target;
    typename Critic::Workspace critic;
    std::optional<DeterministicJointCritic<Critic>> djc;
    Vector y, dq, scratch;
    Matrix dq_da, da;
    Matrix one_hot;  ///< discrete: the buffer's actions as one-hot columns
    Matrix next_joint, now_joint;  ///< the TD step's joint actions, replicated per critic (td_replicas > 1)
    Matrix others1;  ///< the others' actions level 1 responded to (diagnostics of levels k >= 2)
  };

  static nn::Mlp default_actor(const OffPolicyConfig& c) {
    c.validate();
    return nn::Mlp(nn::layer_sizes(actor_input(c), c.actor_hidden, c.action_width()), nn::Activation::kRelu,
                   c.discrete() ? nn::Activation::kIdentity : nn::Activation::kTanh);
  }
  /// Σ (a − b)² in double (no temporaries).
  static double squared_distance(const Matrix& a, const Matrix& b) {
    double sq = 0.0;
    for (Index j = 0; j < a.size(); ++j) {
      const double d = static_cast<double>(a.data()[j]) - static_cast<double>(b.data()[j]);
      sq += d * d;
    }
    return sq;
  }
  static MultiAgentActorSpec actor_spec(const OffPolicyConfig& c) {
    return {.num_agents = c.num_agents, .obs_dim = c.obs_dim, .hidden = c.actor_hidden, .n_actions = c.n_actions,
            .action_dim = c.action_dim, .shared = c.shared_actor, .agent_id = c.agent_id, .log_std = false};
  }
  static Index actor_input(const OffPolicyConfig& c) {
    return c.obs_dim + (c.shared_actor && c.agent_id ? c.num_agents : 0);
  }
  [[nodiscard]] ThreadPool* pool() noexcept { return cfg_.num_threads > 1 ? &pool_ : nullptr; }
  [[nodiscard]] Index chunk_begin(int c) const noexcept { return cfg_.batch_size * c / cfg_.gradient_chunks; }
  [[nodiscard]] Index chunk_end(int c) const noexcept { return cfg_.batch_size * (c + 1) / cfg_.gradient_chunks; }

  const ReplayBatch& checked_batch(const char* where) const {
    REMARL_CHECK(batch_ != nullptr, "remarl::OffPolicyLearner::", where,
                 ": no batch; call set_batch(batch) with a ReplayBatch sampled from the replay buffer first");
    return *batch_;
  }

  /// An action_width × n·N agent-column matrix read as the N·action_width × n joint actions.
  template <class M>
  [[nodiscard]] Eigen::Map<const Matrix> joint_view(const M& agent_columns) const {
    return detail::joint_view(agent_columns, cfg_.num_agents, cfg_.action_width());
  }
  [[nodiscard]] Index td_replicas() const { return detail::td_replicas(critic_); }

  /// The buffer's actions of transitions b0 … b0+n−1 as the critic reads them: the continuous
  /// columns, or one-hot columns of the discrete actions (written into w.one_hot).
  Eigen::Map<const Matrix> buffer_actions(const ReplayBatch& b, Index b0, Index n, Chunk& w) const {
    const Index N = cfg_.num_agents, A = cfg_.action_width();
    if (!cfg_.discrete()) return {b.continuous_actions.data() + b0 * N * A, A, n * N};
    w.one_hot.setZero(A, n * N);
    for (Index c = 0; c < n * N; ++c) w.one_hot(b.actions(b0 * N + c), c) = Scalar(1);
    return {w.one_hot.data(), A, n * N};
  }

  /// The action masks of transitions b0 … b0+n−1 (discrete), or null.
  std::optional<Eigen::Ref<const FlagMatrix>> masks_of(const FlagMatrix& m, Index b0, Index n) const {
    if (!cfg_.discrete()) return std::nullopt;
    return Eigen::Ref<const FlagMatrix>(m.middleCols(b0 * cfg_.num_agents, n * cfg_.num_agents));
  }

  OffPolicyConfig cfg_;
  Actor actor_;
  Critic critic_;
  ThreadPool pool_;
  std::vector<std::array<double, 4>> chunk_stats_;  ///< per chunk: the loss terms of the last step (shared over ranks)
  std::vector<std::array<double, 4>> stats_ws_;     ///< a look level's first-step statistics (inner steps > 1)
  OffPolicyParameters p_;  ///< θ_μ, θ_Q, targets, Adam states, gradient steps, counters
  std::vector<Chunk> chunks_;
  const ReplayBatch* batch_ = nullptr;
  nn::Categorical cat_;  ///< discrete acting
  Vector own_theta_;        ///< θ_μ of this iteration's level-1 actor forward (the chunks' `own` passes)
  bool own_valid_ = false;  ///< those passes are this iteration's and batch's
  OffPolicyLevels levels_;  ///< the coming update's last level, level 1's gradient (diagnostics of levels k >= 2)
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_OFF_POLICY_LEARNER_HPP
