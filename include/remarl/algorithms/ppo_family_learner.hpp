// remarl/algorithms/ppo_family_learner.hpp — PpoFamilyLearner: a PpoPipeline and an actor update rule, as a Learner.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_FAMILY_LEARNER_HPP
#define REMARL_ALGORITHMS_PPO_FAMILY_LEARNER_HPP

#include <concepts>
#include <cstdint>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/algorithms/minibatch_layout.hpp"
#include "remarl/algorithms/ppo_config.hpp"
#include "remarl/algorithms/ppo_critic_update.hpp"
#include "remarl/algorithms/ppo_pipeline.hpp"
#include "remarl/buffers/rollout.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The settings of an update rule that has none (PPO's, HAPPO's).
struct NoPpoRuleSettings {};

namespace detail {
template <class Rule>
struct PpoRuleSettings {
  using type = NoPpoRuleSettings;
};
template <class Rule>
  requires requires { typename Rule::Settings; }
struct PpoRuleSettings<Rule> {
  using type = typename Rule::Settings;
};
}  // namespace detail

/// A network the PPO family can build from a PpoConfig: constructible from its hidden layer
/// sizes (as nn::Mlp), or with a static `ppo_actor(inputs, hidden, outputs)` factory (as
/// nn::DenseGruDense, H = PpoConfig::gru_hidden).
template <class Net>
concept PpoBuildableActor = std::constructible_from<Net, std::vector<Index>> ||
                            requires(Index n) { { Net::ppo_actor(n, n, n) } -> std::same_as<Net>; };

/// A PPO-family learner (remarl::Learner): a PpoPipeline (ppo_pipeline.hpp: data, critic,
/// acting, checkpoints, cost) composed with an actor update rule `Rule<Pipeline>`, the part that
/// says what one recursion level does to the actors: PpoUpdate (algorithms/ppo_learner.hpp: every
/// agent's PPO epochs on eq. 8's joint ratio or the self-clip variant), HappoUpdate
/// (algorithms/happo.hpp: sequential per-agent epochs weighted by the predecessors' ratios),
/// PolaUpdate (algorithms/pola.hpp: POLA-PG's outer steps). A rule provides
///
///     using State; using Stats; [using Settings;]  static constexpr bool kContinuousActions;
///     static const PpoConfig& checked(const PpoConfig&, const Settings&);   // before the pipeline is built
///     Rule(Pipeline&, const Settings&);
///     void save_state(const Pipeline&, State&) const;  void restore(Pipeline&, const State&);
///     Stats update(Pipeline&, const Vector& respond_to, int level);
///     double update_flops(const Pipeline&, int levels) const;
///     save(const Pipeline&, Writer&, prefix) const;  load(Pipeline&, const Reader&, prefix);
///     [void on_set_batch();  void on_begin_update(Pipeline&);]
///
/// and reads or writes the pipeline's public members; nothing is inherited. Everything else a
/// learner offers (rollout policy, accessors, critic, checkpoints of the pipeline) is written
/// here once for the whole family. `PpoLearner`, `HappoLearner` and `PolaLearner` are aliases.
template <class ActorNet, class CriticNet, template <class> class Rule>
class PpoFamilyLearner {
 public:
  using Pipeline = PpoPipeline<ActorNet, CriticNet>;
  using UpdateRule = Rule<Pipeline>;
  using Settings = typename detail::PpoRuleSettings<UpdateRule>::type;
  using State = typename UpdateRule::State;
  using Policies = Vector;
  using Actor = typename Pipeline::Actor;
  using Critic = typename Pipeline::Critic;
  /// True for a recurrent (SequenceNetwork) actor.
  static constexpr bool kRecurrent = Pipeline::kRecurrent;

  // Capability flags (BenchMARL-style), for runners that dispatch on them.
  static constexpr bool kOnPolicy = true;                                     ///< trains on fresh rollouts
  static constexpr bool kDiscreteActions = true;                              ///< masked categorical
  static constexpr bool kContinuousActions = UpdateRule::kContinuousActions;  ///< diagonal Gaussian

  /// Actor and critic networks built from the config (`config.hidden`; a recurrent actor's
  /// `ppo_actor` factory with H = config.gru_hidden).
  explicit PpoFamilyLearner(const PpoConfig& config, const Settings& settings = {})
    requires(PpoBuildableActor<ActorNet> && std::constructible_from<CriticNet, std::vector<Index>>);
  /// User-supplied networks (`config.hidden` is not read). Their sizes are checked against the
  /// config (remarl::Error naming the expected sizes).
  PpoFamilyLearner(const PpoConfig& config, ActorNet actor_net, CriticNet critic_net)
      : PpoFamilyLearner(config, Settings{}, std::move(actor_net), std::move(critic_net)) {}
  PpoFamilyLearner(const PpoConfig& config, const Settings& settings, ActorNet actor_net, CriticNet critic_net);

  PpoFamilyLearner(PpoFamilyLearner&&) = default;
  PpoFamilyLearner& operator=(PpoFamilyLearner&&) = default;

  [[nodiscard]] const PpoConfig& config() const noexcept { return pipe_.cfg_; }
  /// The update rule's settings (POLA's PolaSettings).
  [[nodiscard]] const Settings& settings() const noexcept
    requires(!std::same_as<Settings, NoPpoRuleSettings>)
  {
    return rule_.settings();
  }
  /// The buffer layout this learner trains on (RolloutBuffer(learner.rollout_spec())); for a
  /// recurrent actor with its hidden size and sequence length (the hidden states to store).
  [[nodiscard]] RolloutSpec rollout_spec() const { return pipe_.rollout_spec(); }
  /// Rows of the recurrent actor's hidden state (0 for a feed-forward actor).
  [[nodiscard]] Index hidden_size() const noexcept { return pipe_.hidden_size(); }
  /// L, steps per training sequence of a recurrent actor (0 for a feed-forward actor).
  [[nodiscard]] Index sequence_length() const noexcept { return pipe_.path_.sequence_length(); }

  // ---- Learner contract ------------------------------------------------------------------

  /// The snapshot Recursion restores before each level (the rule's State).
  [[nodiscard]] const State& state() const {
    save_state(snapshot_);
    return snapshot_;
  }
  /// The snapshot written into `out` (same-size vectors: copied into its existing storage), so
  /// that Recursion's level-0 snapshot costs one copy of θ and the moments, not two.
  void save_state(State& out) const { rule_.save_state(pipe_, out); }
  void restore(const State& s) { rule_.restore(pipe_, s); }
  /// The actor's flat parameters (what the other agents respond to).
  [[nodiscard]] const Policies& policies() const noexcept { return pipe_.theta_; }

  /// Hands the learner one iteration of data (kept by pointer until the next set_batch).
  void set_batch(const RolloutBuffer& buffer) {
    pipe_.set_batch(buffer);
    if constexpr (requires { rule_.on_set_batch(); }) rule_.on_set_batch();
  }
  /// Once per iteration, before level 1: GAE with the stored (old-critic) values, the epochs'
  /// minibatch permutations, and the batch laid out in minibatch order.
  PpoBatchStats begin_update();
  /// Recursion level `level` (>= 1) of the rule's actor update, against `respond_to`, the
  /// level-(k−1) actors. @throws remarl::Error without data, when `level < 1` or `respond_to`
  /// has the wrong size.
  typename UpdateRule::Stats update(const Policies& respond_to, int level);
  /// Once per iteration, after the last level: the critic's epochs × minibatches.
  PpoCriticStats end_update();

  /// Data-parallel updates (docs/distributed.md): with `comm` of P > 1 ranks, every rank holds
  /// the whole batch (the same set_batch) and computes only its block of each minibatch's
  /// gradient chunks; the chunks are gathered and summed in chunk order, so parameters and
  /// statistics are bit-identical to one process. nullptr (the default) is one process.
  /// Not owned; must outlive the learner's updates.
  /// @throws remarl::Error when the rank count does not divide gradient_chunks.
  void set_communicator(Communicator* comm) { pipe_.set_communicator(comm); }

  // ---- Whole state (checkpoints) ----------------------------------------------------------

  /// Writes everything the learner's future updates depend on under `prefix` (PpoPipeline::save's
  /// keys, then the rule's). `Writer` is train/checkpoint.hpp's CheckpointWriter (`save_learner`).
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    rule_.save(pipe_, w, prefix);
  }
  /// Reads what `save` wrote under `prefix` into a learner built with the same config; nothing
  /// changes unless every key was read and checked. `Reader`: CheckpointReader (`load_learner`).
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    rule_.load(pipe_, r, prefix);
  }

  // ---- Rollout policy (train/rollout_policy.hpp) -------------------------------------------

  /// True for IPPO's V(o_i) (one value per agent column), false for MAPPO's V(s).
  [[nodiscard]] bool per_agent_values() const noexcept { return pipe_.per_agent_values(); }
  /// The critic's values of a batch: `state` (state_dim × E) for V(s), or `obs` (obs_dim × E·N).
  void values(const Matrix& obs, const Matrix& state, Vector& out);

  /// Samples discrete actions for a batch of agent columns (obs_dim × E·N), with their log-probs.
  void act(const Matrix& obs, const FlagMatrix& masks, Rng& rng, VectorI& actions, Vector& log_probs);
  /// Recurrent actor: samples discrete actions from the agents' hidden state `hidden`
  /// (hidden_size() × columns, zero at an episode start), which advances one step.
  void act(const Matrix& obs, const FlagMatrix& masks, Rng& rng, Matrix& hidden, VectorI& actions,
           Vector& log_probs)
    requires kRecurrent
  {
    pipe_.actor_.sample(pipe_.theta_, obs, masks, hidden, rng, actions, log_probs);
  }
  /// Greedy discrete actions: the most probable available action. A recurrent actor keeps its
  /// own evaluation memory (zero after `reset_memory`, zeroed per copy by `observe_episode_ends`:
  /// the hooks evaluate_greedy / evaluate_episodes call), separate from the rollout's.
  void act_greedy(const Matrix& obs, const FlagMatrix& masks, VectorI& actions);
  /// Recurrent actor: forgets the evaluation memory (every copy starts an episode).
  void reset_memory()
    requires kRecurrent
  {
    eval_hidden_.resize(0, 0);
  }
  /// Recurrent actor: zeroes the evaluation memory of copies whose episode ended (they auto-reset).
  void observe_episode_ends(const Flags& terminated, const Flags& truncated)
    requires kRecurrent
  {
    if (eval_hidden_.cols() == 0) return;
    const Index N = pipe_.N_;
    for (Index e = 0; e < terminated.size(); ++e)
      if (terminated(e) != 0 || truncated(e) != 0) eval_hidden_.middleCols(e * N, N).setZero();
  }
  /// Samples raw Gaussian actions (action_dim × E·N, before clipping to [-1, 1]) and log-probs.
  void act(const Matrix& obs, Rng& rng, Matrix& actions, Vector& log_probs);
  /// Greedy continuous actions: the Gaussian mean.
  void act_greedy(const Matrix& obs, Matrix& actions);

  // ---- Cost --------------------------------------------------------------------------------

  /// Dense-layer FLOPs of one update with `levels` recursion levels (a compute-fair axis; the
  /// rule's count, PpoPipeline::update_flops for PPO). @throws remarl::Error when `levels < 1`.
  [[nodiscard]] double update_flops(int levels) const { return rule_.update_flops(pipe_, levels); }
  /// HAPPO: actor optimiser steps per level (each on one agent's columns).
  [[nodiscard]] std::int64_t actor_steps_per_level() const noexcept
    requires requires(const UpdateRule& r, const Pipeline& p) { r.actor_steps_per_level(p); }
  {
    return rule_.actor_steps_per_level(pipe_);
  }
  /// POLA: actor gradient evaluations per level, in passes over the batch's agent columns.
  [[nodiscard]] std::int64_t gradient_evaluations_per_level() const noexcept
    requires requires(const UpdateRule& r, const Pipeline& p) { r.gradient_evaluations_per_level(p); }
  {
    return rule_.gradient_evaluations_per_level(pipe_);
  }

  // ---- Access ---------------------------------------------------------------------------

  [[nodiscard]] const Actor& actor() const noexcept { return pipe_.actor_; }
  [[nodiscard]] const Critic& critic() const noexcept { return pipe_.critic_; }
  [[nodiscard]] const ActorNet& actor_network() const noexcept { return pipe_.actor_.network(); }
  [[nodiscard]] const CriticNet& critic_network() const noexcept { return pipe_.critic_.network(); }
  /// Actor parameters (writable, e.g. to load a checkpoint; Policies = this vector).
  [[nodiscard]] Vector& actor_parameters() noexcept { return pipe_.theta_; }
  [[nodiscard]] const Vector& actor_parameters() const noexcept { return pipe_.theta_; }
  [[nodiscard]] Vector& critic_parameters() noexcept { return pipe_.critic_theta_; }
  [[nodiscard]] const Vector& critic_parameters() const noexcept { return pipe_.critic_theta_; }
  [[nodiscard]] nn::Adam& critic_optimizer() noexcept { return pipe_.critic_adam_; }
  [[nodiscard]] const nn::Adam& critic_optimizer() const noexcept { return pipe_.critic_adam_; }
  /// HAPPO, POLA: agent i's optimiser (its Adam over network i's parameters, then its log σ).
  [[nodiscard]] const nn::Adam& agent_optimizer(Index i) const
    requires requires(const UpdateRule& r) { r.agent_optimizer(i); }
  {
    return rule_.agent_optimizer(i);
  }
  /// HAPPO: the agent order of the last `update` (i_1..i_N).
  [[nodiscard]] const std::vector<Index>& last_order() const noexcept
    requires requires(const UpdateRule& r) { r.last_order(); }
  {
    return rule_.last_order();
  }
  /// Number of actor parameter blocks: 1 when shared, num_agents otherwise.
  [[nodiscard]] Index num_actor_networks() const noexcept { return pipe_.actor_.num_networks(); }
  /// Iterations completed (actor updates; restored per level).
  [[nodiscard]] std::int64_t iteration() const noexcept { return pipe_.iteration_; }
  /// Critic updates completed (one per `end_update`); drives the critic's lr annealing. Not part
  /// of `State` (a recursion level never touches the critic); `save` / `load` carry it, and
  /// `set_critic_iteration` sets it by hand.
  [[nodiscard]] std::int64_t critic_iteration() const noexcept { return pipe_.critic_iteration_; }
  void set_critic_iteration(std::int64_t n) { pipe_.set_critic_iteration(n); }
  /// The running return statistics of PpoConfig::value_norm (unused when it is off). Not part
  /// of `State` (levels never touch the critic); `save` / `load` carry them.
  [[nodiscard]] const ValueNormStats& value_norm_stats() const noexcept { return pipe_.value_norm_.stats(); }
  void set_value_norm_stats(const ValueNormStats& s) { pipe_.set_value_norm_stats(s); }
  /// The minibatch layout of the current iteration (valid after begin_update).
  [[nodiscard]] const MinibatchLayout& layout() const noexcept { return pipe_.layout_; }
  /// The sample permutation of epoch `ep` of the current iteration (valid after begin_update):
  /// minibatch mb holds samples perm[mb·M, (mb+1)·M), sample s = t·num_envs + e.
  [[nodiscard]] const std::vector<Index>& permutation(int ep) const { return pipe_.layout_.permutation(ep); }
  /// The non-self log factor `log Π_{j≠i} π^(k−1)_j/π_j` the last level ≥ 2 used, per layout agent
  /// column of epoch `ep` (`layout().source(ep)[j]` is column j's buffer agent column; for a
  /// recurrent actor `actor_source(ep)[j]`). All zeros before the first level ≥ 2; level 1 does
  /// not touch it.
  [[nodiscard]] const Vector& log_factor(int ep) const { return pipe_.log_factor_.at(static_cast<std::size_t>(ep)); }
  /// Recurrent actor: epoch ep's map from actor layout column to buffer agent column (valid
  /// after begin_update), and the sequence layout (a "sample" is a sequence, q·E + e).
  [[nodiscard]] const std::vector<Index>& actor_source(int ep) const
    requires kRecurrent
  {
    return pipe_.path_.source(ep);
  }
  [[nodiscard]] const MinibatchLayout& sequence_layout() const noexcept
    requires kRecurrent
  {
    return pipe_.path_.sequence_layout();
  }
  /// GAE advantages / returns of the current batch (value_columns × T; valid after begin_update).
  [[nodiscard]] const Matrix& advantages() const noexcept { return pipe_.adv_; }
  [[nodiscard]] const Matrix& returns() const noexcept { return pipe_.ret_; }

 private:
  static Actor make_actor(const PpoConfig& config) {
    if constexpr (requires(Index n) { ActorNet::ppo_actor(n, n, n); }) {
      const Index in = config.obs_dim + (config.share_actor ? config.num_agents : 0);
      const Index out = config.n_actions > 0 ? config.n_actions : config.action_dim;
      return Actor(Pipeline::actor_spec(config), ActorNet::ppo_actor(in, config.gru_hidden, out));
    } else {
      return Actor(Pipeline::actor_spec(config));
    }
  }

  Pipeline pipe_;
  UpdateRule rule_;
  mutable State snapshot_;
  Matrix eval_hidden_;  ///< a recurrent actor's evaluation memory (act_greedy)
};

// ---- Out-of-line members --------------------------------------------------------------------
// Defined after the class (templates, not inline) so that a compiled-mode translation unit,
// which sees their `extern template` declarations (algorithms/ppo_learner.hpp), compiles none of
// what they call (docs/architecture.md#compiled-mode). Header-only use is unchanged.

template <class ActorNet, class CriticNet, template <class> class Rule>
PpoFamilyLearner<ActorNet, CriticNet, Rule>::PpoFamilyLearner(const PpoConfig& config, const Settings& settings)
  requires(PpoBuildableActor<ActorNet> && std::constructible_from<CriticNet, std::vector<Index>>)
    : pipe_(UpdateRule::checked(config, settings), [&] { return make_actor(config); },
            [&] { return Critic(Pipeline::critic_spec(config)); }),
      rule_(pipe_, settings) {}

template <class ActorNet, class CriticNet, template <class> class Rule>
PpoFamilyLearner<ActorNet, CriticNet, Rule>::PpoFamilyLearner(const PpoConfig& config, const Settings& settings, ActorNet actor_net,
                                                      CriticNet critic_net)
    : pipe_(UpdateRule::checked(config, settings),
            [&] { return Actor(Pipeline::actor_spec(config), std::move(actor_net)); },
            [&] { return Critic(Pipeline::critic_spec(config), std::move(critic_net)); }),
      rule_(pipe_, settings) {}

template <class ActorNet, class CriticNet, template <class> class Rule>
PpoBatchStats PpoFamilyLearner<ActorNet, CriticNet, Rule>::begin_update() {
  PpoBatchStats s = pipe_.begin_update();
  if constexpr (requires { rule_.on_begin_update(pipe_); }) rule_.on_begin_update(pipe_);
  return s;
}

template <class ActorNet, class CriticNet, template <class> class Rule>
auto PpoFamilyLearner<ActorNet, CriticNet, Rule>::update(const Policies& respond_to, int level) -> typename UpdateRule::Stats {
  return rule_.update(pipe_, respond_to, level);
}

template <class ActorNet, class CriticNet, template <class> class Rule>
PpoCriticStats PpoFamilyLearner<ActorNet, CriticNet, Rule>::end_update() {
  return ppo_critic_update(pipe_);
}

template <class ActorNet, class CriticNet, template <class> class Rule>
void PpoFamilyLearner<ActorNet, CriticNet, Rule>::values(const Matrix& obs, const Matrix& state, Vector& out) {
  pipe_.values(obs, state, out);
}

template <class ActorNet, class CriticNet, template <class> class Rule>
void PpoFamilyLearner<ActorNet, CriticNet, Rule>::act(const Matrix& obs, const FlagMatrix& masks, Rng& rng, VectorI& actions, Vector& log_probs) {
  REMARL_CHECK(pipe_.discrete_, "remarl::PpoLearner::act: this learner has continuous actions; call "
               "act(obs, rng, actions, log_probs)");
  if constexpr (kRecurrent) {
    (void)obs, (void)masks, (void)rng, (void)actions, (void)log_probs;
    REMARL_CHECK(false, "remarl::PpoLearner::act: the actor is recurrent; call act(obs, masks, rng, hidden, "
                 "actions, log_probs) with the agents' hidden state (OnPolicyRunner does, for a buffer built "
                 "with RolloutBuffer(learner.rollout_spec()))");
  } else {
    pipe_.actor_.sample(pipe_.theta_, obs, masks, rng, actions, log_probs);
  }
}

template <class ActorNet, class CriticNet, template <class> class Rule>
void PpoFamilyLearner<ActorNet, CriticNet, Rule>::act_greedy(const Matrix& obs, const FlagMatrix& masks, VectorI& actions) {
  REMARL_CHECK(pipe_.discrete_, "remarl::PpoLearner::act_greedy: this learner has continuous actions");
  if constexpr (kRecurrent) {
    if (eval_hidden_.rows() != hidden_size() || eval_hidden_.cols() != obs.cols())
      eval_hidden_.setZero(hidden_size(), obs.cols());
    pipe_.actor_.greedy(pipe_.theta_, obs, masks, eval_hidden_, actions);
  } else {
    pipe_.actor_.greedy(pipe_.theta_, obs, masks, actions);
  }
}

template <class ActorNet, class CriticNet, template <class> class Rule>
void PpoFamilyLearner<ActorNet, CriticNet, Rule>::act(const Matrix& obs, Rng& rng, Matrix& actions, Vector& log_probs) {
  REMARL_CHECK(!pipe_.discrete_, "remarl::PpoLearner::act: this learner has discrete actions; pass the action masks");
  if constexpr (!kRecurrent) pipe_.actor_.sample(pipe_.theta_, obs, rng, actions, log_probs);
}

template <class ActorNet, class CriticNet, template <class> class Rule>
void PpoFamilyLearner<ActorNet, CriticNet, Rule>::act_greedy(const Matrix& obs, Matrix& actions) {
  REMARL_CHECK(!pipe_.discrete_, "remarl::PpoLearner::act_greedy: this learner has discrete actions; pass the masks");
  if constexpr (!kRecurrent) pipe_.actor_.greedy(pipe_.theta_, obs, actions);
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_FAMILY_LEARNER_HPP
