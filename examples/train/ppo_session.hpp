// remarl-train: the PPO family's session (MAPPO, ReMAPPO, IPPO, HAPPO, POLA over Recursion<K, ...>)
// over any env family with discrete actions, its settings and metrics; a family plug-in supplies
// PpoEnvTraits<Env> (ppo_smax_plugin.cpp for SMAX; python/src for an env written in Python).
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_PPO_SESSION_HPP
#define REMARL_EXAMPLES_TRAIN_PPO_SESSION_HPP
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "config_fields.hpp"
#include "registry.hpp"
#include "sampled_actions.hpp"
#include "remarl/algorithms/happo.hpp"
#include "remarl/algorithms/pola.hpp"
#include "remarl/algorithms/re.hpp"
#include "remarl/envs/state_with_observations.hpp"
#include "remarl/train/memory_budget.hpp"
#include "remarl/train/evaluate.hpp"
#include "remarl/train/on_policy_runner.hpp"
#include "remarl/train/sharded_env.hpp"

namespace remarl_train {

/// What the PPO session needs of an env family (specialised by each plug-in):
/// @code
/// template <> struct PpoEnvTraits<MyEnv> {
///   // copies [first_copy, first_copy + copies) of a batch split over ranks, reset from seed
///   static std::unique_ptr<MyEnv> make(const std::string& task, Index copies, Index first_copy,
///                                      std::uint64_t seed, remarl::ThreadPool* pool);
///   static remarl::EvalReport evaluate(MyEnv& env, Policy& learner, std::int64_t episodes, std::uint64_t seed);
///   static void record(const std::string& task, Policy& learner, const std::filesystem::path& file, std::uint64_t seed);
/// };
/// @endcode
template <class Env>
struct PpoEnvTraits;


namespace ppo_detail {

using remarl::Index;

using remarl::PpoConfig;
inline constexpr ConfigField<PpoConfig> kPpoFields[] = {
    field<&PpoConfig::num_steps>("rollout_length"), field<&PpoConfig::lr>("lr"),
    field<&PpoConfig::critic_lr>("critic_lr"),       field<&PpoConfig::anneal_lr>("anneal_lr"),
    field<&PpoConfig::num_epochs>("epochs"),         field<&PpoConfig::num_minibatches>("minibatches"),
    field<&PpoConfig::clip_eps>("clip_eps"),         field<&PpoConfig::factor_clip>("factor_clip"),
    field<&PpoConfig::ent_coef>("ent_coef"),         field<&PpoConfig::vf_coef>("vf_coef"),
    field<&PpoConfig::max_grad_norm>("max_grad_norm"), field<&PpoConfig::gamma>("gamma"),
    field<&PpoConfig::gae_lambda>("gae_lambda"),     field<&PpoConfig::value_norm>("value_norm"),
    field<&PpoConfig::gru_hidden>("gru_hidden"),     field<&PpoConfig::sequence_length>("sequence_length"),
};

/// The PPO family's metrics.csv columns beyond the base ones: those it always had, in their
/// order, then the joint ratio's health (issue 15 item 2), for a run of K levels:
/// clip_frac_1..K (live samples with |r' − 1| > ε), no_grad_frac_1..K (the min took the clipped
/// branch), max_abs_log_factor_2..K (the largest |log Π_{j≠i} π^(k−1)_j/π_j| of any update since
/// the previous row), nonfinite (non-finite log factors and joint log-ratios, run total) and
/// clamped_log_ratios (|log r'| beyond ImportanceRatio::kMaxLogRatio, run total).
inline std::vector<remarl::MetricSpec> ppo_metrics(int levels) {
  using Kind = remarl::MetricSpec::Kind;
  std::vector<remarl::MetricSpec> m = {{"actor_loss", Kind::kMean, true},
                                       {"critic_loss", Kind::kMean, true},
                                       {"entropy", Kind::kMean, true},
                                       {"approx_kl", Kind::kMean, true},
                                       {"update_flops", Kind::kTotal, false}};
  for (int k = 1; k <= levels; ++k) m.push_back({"clip_frac_" + std::to_string(k), Kind::kMean, false});
  for (int k = 1; k <= levels; ++k) m.push_back({"no_grad_frac_" + std::to_string(k), Kind::kMean, false});
  for (int k = 2; k <= levels; ++k) m.push_back({"max_abs_log_factor_" + std::to_string(k), Kind::kMax, false});
  m.push_back({"nonfinite", Kind::kTotal, false});
  m.push_back({"clamped_log_ratios", Kind::kTotal, false});
  return m;
}

/// One seed of a PPO-family learner on batched copies of an env family (PpoEnvTraits<Env>): `Inner` is PpoLearner (MAPPO, ReMAPPO,
/// IPPO), HappoLearner (HAPPO: per-agent actors updated in a random sequence) or PolaLearner (POLA:
/// per-agent actors, each shaped against the others' one-step lookahead).
///
/// Resume: SMAX does not expose its copies' internal state, and OnPolicyRunner's per-copy
/// episode tracker has no reset, so this session re-seeds at update boundaries instead:
/// `reseed(s)` rebuilds the training env and the runner from seed `s` (the Experiment calls it
/// at every checkpoint boundary in uninterrupted and resumed runs alike). The checkpoint holds
/// the learner's whole state (remarl::save_learner).
///
/// Data-parallel (a communicator of P > 1 ranks, docs/distributed.md): this rank steps copies
/// [r·E/P, (r+1)·E/P) of the E = num_envs copies (PpoEnvTraits::make's first_copy), ShardedEnv
/// gathers every rank's outputs each step so the runner sees the whole batch, and the learner
/// spreads its gradient chunks over the ranks; every rank then holds the same learner, bit for
/// bit the one-process learner, so the checkpoint rank 0 writes is the whole run's state (the
/// env copies and the sampler are functions of the segment seed, as in one process). MAPPO,
/// ReMAPPO and IPPO only (HAPPO and POLA are registered without data_parallel).
///
/// Recurrent actors (`recurrent` = true; mappo, remappo, ippo): `Inner` is RecurrentPpoLearner
/// (JaxMARL's Dense-GRU-Dense actor, the MLP critic). The runner owns the hidden state in
/// flight; `reseed` rebuilds it with the env at every checkpoint boundary, so the state a
/// segment starts from is zero in uninterrupted and resumed runs alike and the checkpoint needs
/// nothing beyond the learner (docs/algorithms/remappo.md#recurrent).
template <class Inner, class Env>
class PpoSession final : public remarl::TrainingSession, public SampledActions {
  using Traits = PpoEnvTraits<Env>;
  /// The training copies: this rank's copies seen as the whole batch (a pass-through in one process).
  using TrainEnv = remarl::ShardedEnv<Env>;
  /// The env whose state also carries every ally's observation (--critic-state state+obs).
  using ObsStateEnv = remarl::StateWithObservations<TrainEnv>;
  static constexpr bool kHappo = std::is_same_v<Inner, remarl::HappoLearner>;
  static constexpr bool kPola = std::is_same_v<Inner, remarl::PolaLearner>;
  static constexpr bool kRecurrent = std::is_same_v<Inner, remarl::RecurrentPpoLearner>;

 public:
  PpoSession(const Settings& s, const std::string& map, std::uint64_t seed, int threads, bool ippo,
                 remarl::Communicator* comm)
      : pool_(threads), map_(map), comm_(comm != nullptr && comm->size() > 1 ? comm : nullptr) {
    const Index total_envs = s.get_int("num_envs");
    const CopyShard shard = shard_copies(total_envs, comm_);
    const Index copies = shard.copies;
    // Reset here from the run's seed; the runner resets it again from each segment's (reseed).
    env_ = Traits::make(map, copies, shard.first_copy, seed, &pool_);
    train_env_ = std::make_unique<TrainEnv>(*env_, comm_ != nullptr ? *comm_ : single_);
    if (s.get_string("critic_state") == "state+obs") {
      REMARL_CHECK(!ippo, "remarl-train: 'critic_state' = \"state+obs\" is invalid for algorithm 'ippo' (its critic "
                   "V(o_i) sees observations, not the state); expected \"state\" or --algo mappo / remappo");
      env_obs_ = std::make_unique<ObsStateEnv>(*train_env_);
    }
    remarl::PpoConfig c;
    c.num_agents = env_->num_agents();
    c.obs_dim = env_->obs_dim();
    c.state_dim = env_obs_ ? env_obs_->state_dim() : env_->state_dim();
    c.n_actions = env_->n_actions();
    c.num_envs = total_envs;
    apply_fields(s, kPpoFields, c);
    c.hidden.assign(static_cast<std::size_t>(s.get_int("hidden_layers")), s.get_int("hidden"));
    const std::int64_t per_update = c.num_envs * c.num_steps;
    c.total_iterations = std::max<std::int64_t>(1, (s.get_int("steps") + per_update - 1) / per_update);
    c.ratio_clip = s.get_string("ratio_clip") == "self" ? remarl::RatioClip::kSelfWeighted : remarl::RatioClip::kJoint;
    // A chunk holds whole samples, or for a recurrent actor whole sequences.
    std::int64_t units = per_update;
    if constexpr (kRecurrent) {
      REMARL_CHECK(c.sequence_length >= 0 && c.sequence_length <= c.num_steps &&
                       (c.sequence_length == 0 || c.num_steps % c.sequence_length == 0),
                   "remarl-train: 'sequence_length' = ", c.sequence_length, " with 'rollout_length' = ", c.num_steps,
                   ", expected 0 (the whole rollout) or a divisor of rollout_length");
      units = c.num_envs * (c.sequence_length > 0 ? c.num_steps / c.sequence_length : 1);
    }
    c.gradient_chunks = static_cast<int>(std::min<std::int64_t>(s.get_int("gradient_chunks"),
                                                                units / std::max<std::int64_t>(1, c.num_minibatches)));
    c.num_threads = threads;
    c.seed = seed;
    if (ippo) c = remarl::ippo_config(c);
    if constexpr (kHappo || kPola) c.share_actor = false;  // HAPPO's and POLA's per-agent actors
    levels_ = static_cast<int>(s.get_int("k"));
    {  // Refuse a rollout that cannot fit before the learner and the buffer allocate it.
      const double N = static_cast<double>(c.num_agents), f = sizeof(remarl::Scalar), samples =
          static_cast<double>(c.num_steps) * static_cast<double>(c.num_envs);
      double hidden = 0;
      for (const auto h : c.hidden) hidden += static_cast<double>(h);
      const double obs = static_cast<double>(c.obs_dim), state = static_cast<double>(c.state_dim);
      // Per env step of one copy: the rollout (observations, state, actions, log-probs, rewards,
      // values); the learner's minibatch layout of it, one per epoch (actor inputs with the agent
      // id, masks, actions, log-probs, factors, advantages; critic inputs, returns, old values);
      // the forward caches of a minibatch (pre- and post-activations, actor and critic, two
      // per gradient chunk).
      const double rollout = N * (obs * f + 5 * f) + state * f + 2;
      const double layout = N * ((obs + N) * f + static_cast<double>(c.n_actions) + 5 * f + 2) +
                            (state + (ippo ? obs : 0.0)) * f * (ippo ? N : 1.0) + 3 * f;
      // These parts are a lower bound (max RSS measured: +4.0 kB per step of a copy on smax:3m,
      // 2 epochs, 2 minibatches, hidden 16); x 1.5 for the workspaces not counted here.
      constexpr double kUncounted = 1.5;
      // The networks: actor (per agent for HAPPO and POLA) and critic, each with its gradient and
      // Adam's two moments, the actor once more per level (θ^(k)) and per gradient chunk.
      const double actor_in = obs + (c.share_actor ? N : 0.0), n_act = static_cast<double>(c.n_actions);
      const double actor = (c.share_actor ? 1.0 : N) *
                           (kRecurrent ? remarl::dense_gru_dense_parameters(actor_in, static_cast<double>(c.gru_hidden), n_act)
                                       : remarl::mlp_parameters(actor_in, c.hidden, n_act));
      const double critic = remarl::mlp_parameters(ippo ? obs + N : state, c.hidden, 1.0);
      const double chunks = static_cast<double>(c.gradient_chunks);
      remarl::MemoryEstimate mem;
      mem.add("hidden", actor, (4.0 + static_cast<double>(levels_) + chunks) * f);
      mem.add("hidden", critic, (4.0 + chunks) * f);
      mem.add("rollout_length", samples, kUncounted * rollout);
      mem.add("rollout_length", samples * static_cast<double>(c.num_epochs), kUncounted * layout);
      mem.add("rollout_length", 2 * samples / std::max(1, c.num_minibatches), kUncounted * (N + 1) * hidden * 2 * f);
      mem.check_fits("remarl-train");
    }
    if constexpr (kPola) {
      const remarl::PolaSettings pola{.lr_in = s.get_float("lr_in"), .beta_out = s.get_float("beta_out"),
                                      .jvp_step = s.get_float("jvp_step"),
                                      .inner_steps = static_cast<int>(s.get_int("inner_steps")),
                                      .beta_in = s.get_float("beta_in")};
      learner_ = std::make_unique<Learner>(levels_, c, pola);
    } else {
      learner_ = std::make_unique<Learner>(levels_, c);
    }
    buffer_ = std::make_unique<remarl::RolloutBuffer>(learner_->learner().rollout_spec());
    // HAPPO and POLA are registered without data_parallel, so the harness never passes them a
    // communicator of more than one rank (comm_ is null for them).
    if constexpr (!kHappo && !kPola) learner_->learner().set_communicator(comm_);
    const Index eval_envs = std::min<Index>(s.get_int("eval_episodes"), 64);
    // evaluate_episodes resets it from each evaluation's seed.
    // A family whose evaluation env is not built like its training copies (a Python env) has make_eval.
    if constexpr (requires { Traits::make_eval(map, eval_envs); }) eval_env_ = Traits::make_eval(map, eval_envs);
    else eval_env_ = Traits::make(map, eval_envs, 0, seed, &pool_);
    epochs_ = c.num_epochs;
    minibatches_ = c.num_minibatches;
    agents_ = c.num_agents;
  }

  [[nodiscard]] int recursion_levels() const override { return levels_ > 1 ? levels_ : 0; }
  /// The PPO family's statistics, averaged between evaluations (logged before the level steps):
  /// the last level's surrogate loss, entropy and approximate KL, the critic's value loss; then
  /// update_flops, the run's total dense-layer FLOPs of the updates (PpoLearner::update_flops:
  /// all levels, the level-(k-1) factor forward passes, the critic), a compute-fair x axis.
  /// Then the joint ratio's health per level (ppo_metrics).
  [[nodiscard]] std::vector<remarl::MetricSpec> metrics() const override { return ppo_metrics(levels_); }

  remarl::UpdateReport update() override {
    auto& ppo = learner_->learner();
    const remarl::EpisodeStats ep = runner_ ? runner_->collect(ppo, *buffer_) : runner_obs_->collect(ppo, *buffer_);
    ppo.set_batch(*buffer_);
    const auto& r = learner_->update();
    remarl::UpdateReport u;
    u.env_steps = ep.env_steps;
    // Actor: every level runs epochs x minibatches gradient steps (HAPPO: that many per agent, each
    // on one agent's columns); critic: once per iteration.
    // POLA: every agent's step makes (N - 1)(3n - 1) + 1 gradient passes over one agent's columns
    // (2N - 1 for one inner step: its lookahead's two and its own; with n inner steps also the
    // Hessian-vector products; PolaLearner::gradient_evaluations_per_level).
    std::int64_t actor_steps = kHappo ? agents_ * epochs_ * minibatches_ : epochs_ * minibatches_;
    if constexpr (kPola) actor_steps = ppo.gradient_evaluations_per_level();
    u.gradient_evaluations = levels_ * actor_steps + static_cast<std::int64_t>(epochs_) * minibatches_;
    const remarl::PpoStats& last = r.stats.back();
    if (levels_ > 1) u.level_steps = r.step_sizes;
    u.metrics = {last.policy_loss, r.end_stats.value_loss, last.entropy, last.approx_kl, ppo.update_flops(levels_)};
    double nonfinite = 0.0, clamped = 0.0;
    for (const remarl::PpoStats& st : r.stats) u.metrics.push_back(st.clip_fraction);
    for (const remarl::PpoStats& st : r.stats) u.metrics.push_back(st.no_grad_fraction);
    for (std::size_t k = 1; k < r.stats.size(); ++k) u.metrics.push_back(r.stats[k].max_abs_log_factor);
    for (const remarl::PpoStats& st : r.stats) {
      nonfinite += static_cast<double>(st.nonfinite);
      clamped += static_cast<double>(st.clamped_log_ratios);
    }
    u.metrics.push_back(nonfinite);
    u.metrics.push_back(clamped);
    u.train_episodes = ep.episodes;
    u.train_return_sum = ep.mean_return * static_cast<double>(ep.episodes);
    REMARL_CHECK(last.finite && r.end_stats.finite, "remarl-train: the PPO update diverged (policy loss ",
                 last.policy_loss, ", value loss ", r.end_stats.value_loss, ", ", nonfinite,
                 " non-finite joint log-ratios or log factors in this update); try a smaller --lr");
    return u;
  }

  // Greedy decentralised actions, scored by the family (PpoEnvTraits::evaluate).
  remarl::EvalReport evaluate(std::int64_t episodes, std::uint64_t seed) override {
    return Traits::evaluate(*eval_env_, learner_->learner(), episodes, seed);
  }
  void act_greedy(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::VectorI& actions) override {
    learner_->learner().act_greedy(obs, masks, actions);
  }
  void act_sampled(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::Rng& rng,
                   remarl::VectorI& actions) override {
    if constexpr (kRecurrent) {
      (void)obs, (void)masks, (void)rng, (void)actions;
      remarl::detail::fail("remarl: sampled actions of a recurrent actor need its hidden state across calls, which "
                           "policy.act does not keep yet; use greedy=True");
    } else {
      remarl::Vector log_probs;
      learner_->learner().act(obs, masks, rng, actions, log_probs);
    }
  }

  // One greedy episode in the family's replay format (PpoEnvTraits::record).
  void record_episode(const std::filesystem::path& file, std::uint64_t seed) override {
    Traits::record(map_, learner_->learner(), file, seed);
  }

  void reseed(std::uint64_t seed) override {
    runner_.reset();
    runner_obs_.reset();
    const Index T = learner_->learner().config().num_steps;
    if (env_obs_)
      runner_obs_ = std::make_unique<remarl::OnPolicyRunner<ObsStateEnv>>(*env_obs_, T, seed);
    else
      runner_ = std::make_unique<remarl::OnPolicyRunner<TrainEnv>>(*train_env_, T, seed);
  }

  // The learner's whole state (actor, critic, both Adams, counters, shuffle RNG, ValueNorm) is
  // one library call; the keys are PpoLearner::save's.
  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override {
    remarl::save_learner(w, prefix, *learner_);
  }

  void load(const remarl::CheckpointReader& r, std::string_view prefix) override {
    remarl::load_learner(r, prefix, *learner_);
  }
  // Nothing grows: the rollout is collected anew after every checkpoint boundary and never saved.
  [[nodiscard]] remarl::CheckpointGrowth checkpoint_growth() const override { return {}; }
  // One critic iteration per update (Recursion's end_update), so the two counters agree.
  void check_loaded(std::int64_t updates, std::int64_t env_steps) const override {
    (void)env_steps;
    const std::int64_t it = learner_->learner().critic_iteration();
    REMARL_CHECK(it == updates, "remarl-train: checkpoint entry 'session/critic_iteration' is ", it,
                 ", expected the checkpoint's ", updates, " updates (one critic iteration per update)");
  }

 private:
  using Learner = remarl::Recursion<remarl::Dynamic, Inner>;

  remarl::ThreadPool pool_;
  std::string map_;
  std::unique_ptr<Env> env_, eval_env_;
  std::unique_ptr<Learner> learner_;
  std::unique_ptr<remarl::RolloutBuffer> buffer_;
  remarl::Communicator* comm_ = nullptr;  // null: one process
  remarl::SingleProcessCommunicator single_;
  std::unique_ptr<TrainEnv> train_env_;
  std::unique_ptr<remarl::OnPolicyRunner<TrainEnv>> runner_;
  std::unique_ptr<ObsStateEnv> env_obs_;
  std::unique_ptr<remarl::OnPolicyRunner<ObsStateEnv>> runner_obs_;
  int levels_ = 1, epochs_ = 1, minibatches_ = 1;
  std::int64_t agents_ = 1;
};

inline std::vector<SettingSpec> ppo_settings() {
  const std::string g = "ppo";
  return {
      make_spec("rollout_length", Kind::kInt, std::int64_t{128}, "env steps per copy per update", {}, 1, 1e6, g),
      make_spec("hidden", Kind::kInt, std::int64_t{128}, "units per hidden layer (actor and critic)", {}, 1, 4096, g),
      make_spec("hidden_layers", Kind::kInt, std::int64_t{2}, "hidden layers (ReLU)", {}, 1, 8, g),
      make_spec("lr", Kind::kFloat, 4e-3, "actor learning rate (Adam)", {}, 0, 1, g),
      make_spec("critic_lr", Kind::kFloat, 4e-3, "critic learning rate (Adam)", {}, 0, 1, g),
      make_spec("anneal_lr", Kind::kChoice, std::string("true"), "anneal both learning rates linearly to 0",
                {"true", "false"}, -1, 1, g),
      make_spec("epochs", Kind::kInt, std::int64_t{2}, "PPO epochs per update (per level)", {}, 1, 100, g),
      make_spec("minibatches", Kind::kInt, std::int64_t{2}, "minibatches per epoch (must divide num_envs x rollout_length)",
                {}, 1, 1e6, g),
      make_spec("clip_eps", Kind::kFloat, 0.2, "PPO clip on the (joint) ratio", {}, 1e-6, 10, g),
      make_spec("ratio_clip", Kind::kChoice, std::string("joint"),
                "what the clip acts on at levels k >= 2: joint (the paper's eq. 8) or self (our variant: the self "
                "ratio, times the non-self factor truncated to [1 - factor_clip, 1 + factor_clip])",
                {"joint", "self"}, -1, 1, g),
      make_spec("factor_clip", Kind::kFloat, 0.2, "with ratio_clip self: the truncation of the non-self weight", {},
                0, 10, g),
      make_spec("ent_coef", Kind::kFloat, 0.0, "entropy bonus coefficient", {}, 0, 10, g),
      make_spec("vf_coef", Kind::kFloat, 0.5, "value loss coefficient", {}, 0, 100, g),
      make_spec("max_grad_norm", Kind::kFloat, 0.5, "global gradient-norm clip per network", {}, 1e-9, 1e9, g),
      make_spec("gamma", Kind::kFloat, 0.99, "discount", {}, 0, 1, g),
      make_spec("gae_lambda", Kind::kFloat, 0.95, "GAE lambda", {}, 0, 1, g),
      make_spec("critic_state", Kind::kChoice, std::string("state"),
                "what MAPPO's critic V(s) sees: the env state, or state+obs (the state and every agent's observation)",
                {"state", "state+obs"}, -1, 1, g),
      make_spec("value_norm", Kind::kChoice, std::string("false"),
                "critic learns returns standardised by running statistics (MAPPO's ValueNorm)", {"true", "false"}, -1,
                1, g),
      make_spec("gradient_chunks", Kind::kInt, std::int64_t{4},
                "gradient chunks per step (fixed, so results never depend on --threads or the ranks): PPO column chunks "
                "per minibatch; off-policy transition chunks, value-based episode chunks per batch (default 1)",
                {}, 1, 4096, g),
      make_spec("recurrent", Kind::kChoice, std::string("false"),
                "recurrent actor (JaxMARL's Dense-GRU-Dense layout) trained on whole sequences: mappo, remappo, ippo "
                "(the critic stays the MLP, docs/algorithms/remappo.md#recurrent) and, on smax, the off-policy "
                "family (episode replay, docs/algorithms/refacmac.md#recurrent-agents)",
                {"true", "false"}, -1, 1, g),
      make_spec("gru_hidden", Kind::kInt, std::int64_t{128},
                "with recurrent: the GRU's hidden size, also the width of the dense layers before and after it", {}, 1,
                4096, g),
      make_spec("sequence_length", Kind::kInt, std::int64_t{0},
                "with recurrent: steps per training sequence (0 = the whole rollout; a divisor of rollout_length); "
                "minibatches must divide num_envs x rollout_length / sequence_length sequences",
                {}, 0, 1e6, g),
  };
}

}  // namespace ppo_detail

using ppo_detail::ppo_metrics;
using ppo_detail::ppo_settings;
using ppo_detail::PpoSession;

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_PPO_SESSION_HPP
