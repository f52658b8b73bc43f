// remarl-train: the off-policy session (MADDPG, ReMADDPG, FACMAC, ReFACMAC = Recursion<K, OffPolicyLearner>)
// over any env family, its settings and its registration; the family plug-ins supply OffPolicyEnvTraits<Env>.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_OFFPOLICY_SESSION_HPP
#define REMARL_EXAMPLES_TRAIN_OFFPOLICY_SESSION_HPP
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <sstream>
#include <string>
#include <limits>
#include <vector>

#include "config_fields.hpp"
#include "registry.hpp"
#include "remarl/train/memory_budget.hpp"
#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/train/evaluate.hpp"
#include "remarl/train/off_policy_runner.hpp"
#include "remarl/train/sharded_env.hpp"

namespace remarl_train {

/// What the off-policy session needs of an env family (specialised by each plug-in):
/// @code
/// template <> struct OffPolicyEnvTraits<MyEnv> {
///   // copies [first_copy, first_copy + copies) of a batch split over ranks (their RNG streams)
///   static std::unique_ptr<MyEnv> make(const std::string& task, Index copies, remarl::ThreadPool* pool,
///                                      Index first_copy = 0);
///   static void sizes(const MyEnv& env, remarl::OffPolicyConfig& c);   // agents, obs, state, actions
///   static remarl::EvalReport evaluate(MyEnv& env, Policy& learner, std::int64_t episodes, std::uint64_t seed);
///   static void record(const std::string& task, Policy& learner, const std::filesystem::path& file, std::uint64_t seed);
/// };
/// @endcode
template <class Env>
struct OffPolicyEnvTraits;

namespace offpolicy_detail {

using remarl::Index;

/// "400,300" -> {400, 300}; errors name the setting.
inline std::vector<Index> parse_layers(const std::string& key, const std::string& text) {
  std::vector<Index> out;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) {
    char* end = nullptr;
    const long v = std::strtol(part.c_str(), &end, 10);
    REMARL_CHECK(!part.empty() && end != nullptr && *end == '\0' && v >= 1 && v <= 65536, "remarl-train: '", key,
                 "' = \"", text, "\" is invalid; expected comma-separated layer widths in [1, 65536], e.g. \"400,300\"");
    out.push_back(static_cast<Index>(v));
  }
  REMARL_CHECK(!out.empty(), "remarl-train: '", key, "' is empty; expected layer widths such as \"400,300\"");
  return out;
}

/// The off-policy family's metrics.csv columns beyond the base ones; with K >= 2 levels, per
/// level k >= 2 `level_grad_change_k`, `level_others_change_k` and `level_effect_k`
/// (OffPolicyActorStats: grad_change, others_change, effect).
inline std::vector<remarl::MetricSpec> offpolicy_metrics(int levels) {
  using Kind = remarl::MetricSpec::Kind;
  std::vector<remarl::MetricSpec> m{{"critic_loss", Kind::kMean, true},
                                    {"mean_q", Kind::kMean, true},
                                    {"actor_loss", Kind::kMean, true},
                                    {"iterations", Kind::kTotal, false},
                                    {"update_flops", Kind::kTotal, false}};
  for (int k = 2; k <= levels; ++k) {
    m.push_back({"level_grad_change_" + std::to_string(k), Kind::kMean, false});
    m.push_back({"level_others_change_" + std::to_string(k), Kind::kMean, false});
    m.push_back({"level_effect_" + std::to_string(k), Kind::kMean, false});
  }
  return m;
}

/// The float32 resolution of `theta`: the RMS over its entries of the spacing of floats at each
/// (std::nextafter away from zero), the smallest per-parameter change a step can make on average.
inline double float_resolution(const remarl::Vector& theta) {
  double sq = 0.0;
  for (Index j = 0; j < theta.size(); ++j) {
    const float a = std::abs(theta(j));
    const double ulp = static_cast<double>(std::nextafter(a, std::numeric_limits<float>::infinity()) - a);
    sq += ulp * ulp;
  }
  return theta.size() > 0 ? std::sqrt(sq / static_cast<double>(theta.size())) : 0.0;
}

/// The level settings of the off-policy family (docs/algorithms/refacmac.md#level-step) into `c`.
inline void apply_level_settings(const Settings& s, remarl::OffPolicyConfig& c) {
  c.level_step = s.get_string("level_step") == "gradient" ? remarl::LevelStep::kGradient : remarl::LevelStep::kOptimizer;
  c.level_lr = s.get_float("level_lr");
  c.level_inner_steps = static_cast<int>(s.get_int("level_inner_steps"));
  c.maddpg_others = s.get_string("maddpg_others") == "policy" ? remarl::MaddpgOthers::kPolicy
                                                               : remarl::MaddpgOthers::kBuffer;
}

/// Says once per level (on stderr, rank 0) when its step ||θ^(k) − θ^(k−1)|| spread over the
/// actor's P parameters, ||·||/√P, is below the float32 resolution of those parameters: the
/// level then moves the actor by rounding noise only (docs/algorithms/refacmac.md#levels).
class InertLevelWarning {
 public:
  void check(const std::vector<double>& steps, const remarl::Vector& theta, bool speak) {
    if (warned_.size() != steps.size()) warned_.assign(steps.size(), false);
    if (std::all_of(warned_.begin(), warned_.end(), [](bool w) { return w; })) return;
    const double res = float_resolution(theta), root_p = std::sqrt(static_cast<double>(theta.size()));
    for (std::size_t k = 0; k < steps.size(); ++k) {
      const double per = steps[k] / root_p;
      if (warned_[k] || !(per < res)) continue;
      warned_[k] = true;
      if (speak)
        std::fprintf(stderr,
                     "remarl-train: level %zu's step is %.3g per actor parameter (level_step_%zu = %.3g over %lld "
                     "parameters), %.3g of their float32 resolution %.3g: below rounding, the level is inert\n",
                     k + 1, per, k + 1, steps[k], static_cast<long long>(theta.size()), per / res, res);
    }
  }

 private:
  std::vector<bool> warned_;  ///< per level: the line was written
};

/// The training copies: this rank's copies seen as the whole batch (a pass-through in one process).
template <class Env>
using TrainEnvOf = remarl::ShardedEnv<Env>;
template <class Env>
using RunnerOf = remarl::OffPolicyRunner<TrainEnvOf<Env>>;

/// The off-policy family's settings that set an OffPolicyConfig field as they are.
using remarl::OffPolicyConfig;
inline constexpr ConfigField<OffPolicyConfig> kOffPolicyFields[] = {
    field<&OffPolicyConfig::shared_actor>("shared_actor"),
    field<&OffPolicyConfig::agent_id>("agent_id"),
    field<&OffPolicyConfig::batch_size>("batch_size"),
    field<&OffPolicyConfig::gamma>("gamma"),
    field<&OffPolicyConfig::tau>("tau"),
    field<&OffPolicyConfig::lr>("lr"),
    field<&OffPolicyConfig::critic_lr>("critic_lr"),
    field<&OffPolicyConfig::adam_eps>("adam_eps"),
    field<&OffPolicyConfig::max_grad_norm>("max_grad_norm"),
    field<&OffPolicyConfig::action_reg>("action_reg"),
    field<&OffPolicyConfig::start_steps>("start_steps"),
    field<&OffPolicyConfig::epsilon_start>("epsilon_start"),
    field<&OffPolicyConfig::epsilon_end>("epsilon_end"),
    field<&OffPolicyConfig::epsilon_anneal_steps>("epsilon_anneal_steps"),
    field<&OffPolicyConfig::noise>("noise"),
    field<&OffPolicyConfig::learning_starts>("learning_starts"),
    field<&OffPolicyConfig::buffer_capacity>("buffer_size"),
};

/// Type-erased over the algorithm (its critic and mixer types) so one session serves them all.
template <class Env>
class OffPolicyAlgo {
 public:
  virtual ~OffPolicyAlgo() = default;
  virtual remarl::OffPolicyRunStats run(RunnerOf<Env>& runner, std::int64_t steps, double ratio) = 0;
  virtual remarl::EvalReport evaluate(Env& env, std::int64_t episodes, std::uint64_t seed) = 0;
  virtual void record(const std::string& task, const std::filesystem::path& file, std::uint64_t seed) = 0;
  virtual void act_greedy(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::VectorI& actions) = 0;
  virtual void act_greedy(const remarl::Matrix& obs, remarl::Matrix& actions) = 0;
  [[nodiscard]] virtual double iteration_flops() const = 0;
  [[nodiscard]] virtual const remarl::Vector& actor_parameters() const = 0;
  virtual std::unique_ptr<RunnerOf<Env>> make_runner(TrainEnvOf<Env>& env, std::uint64_t seed) = 0;
  /// Spreads the learner's gradient chunks over `comm`'s ranks (nullptr: one process).
  virtual void set_communicator(remarl::Communicator* comm) = 0;
  virtual void save(remarl::CheckpointWriter& w, std::string_view prefix) const = 0;
  virtual void load(const remarl::CheckpointReader& r, std::string_view prefix) = 0;
};

template <class Env, class Rec>
class OffPolicyAlgoOf final : public OffPolicyAlgo<Env> {
 public:
  template <class... Args>
  explicit OffPolicyAlgoOf(Args&&... args) : rec_(std::forward<Args>(args)...) {}
  remarl::OffPolicyRunStats run(RunnerOf<Env>& runner, std::int64_t steps, double ratio) override {
    return runner.run(rec_, remarl::BatchedSteps{steps}, ratio);
  }
  remarl::EvalReport evaluate(Env& env, std::int64_t episodes, std::uint64_t seed) override {
    return OffPolicyEnvTraits<Env>::evaluate(env, rec_.learner(), episodes, seed);
  }
  void record(const std::string& task, const std::filesystem::path& file, std::uint64_t seed) override {
    OffPolicyEnvTraits<Env>::record(task, rec_.learner(), file, seed);
  }
  void act_greedy(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::VectorI& actions) override {
    rec_.learner().act_greedy(obs, masks, actions);
  }
  void act_greedy(const remarl::Matrix& obs, remarl::Matrix& actions) override { rec_.learner().act_greedy(obs, actions); }
  [[nodiscard]] double iteration_flops() const override { return rec_.learner().iteration_flops(rec_.levels()); }
  [[nodiscard]] const remarl::Vector& actor_parameters() const override { return rec_.learner().actor_parameters(); }
  std::unique_ptr<RunnerOf<Env>> make_runner(TrainEnvOf<Env>& env, std::uint64_t seed) override {
    return std::make_unique<RunnerOf<Env>>(env, rec_.learner(), seed);
  }
  void set_communicator(remarl::Communicator* comm) override { rec_.learner().set_communicator(comm); }
  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override {
    remarl::save_learner(w, prefix, rec_);
  }
  void load(const remarl::CheckpointReader& r, std::string_view prefix) override {
    remarl::load_learner(r, prefix, rec_);
  }

 private:
  Rec rec_;
};

/// What one session update trained (OffPolicySession::update reports it): the episodes that
/// ended, the iterations and their dense-layer FLOPs, the mean losses, and per level its mean
/// step and (levels k >= 2) the mean grad_change / others_change / effect (empty when none ran).
struct OffPolicyTrained {
  remarl::EpisodeStats episodes;
  std::int64_t iterations = 0;
  double critic_loss = 0.0, mean_q = 0.0, actor_loss = 0.0, flops = 0.0;
  bool finite = true;
  std::vector<double> level_steps, grad_changes, others_changes, effects;
};

/// OffPolicySession's feed-forward actors (its default `Actors` part; the GRU actors on SMAX are
/// recurrent_offpolicy_smax_plugin.cpp's): the env family's copies (OffPolicyEnvTraits), the
/// OffPolicyConfig from the settings, the learner behind OffPolicyAlgo, its OffPolicyRunner, and
/// one session update: `collect_steps` env steps (one transition per copy per step) with
/// `train_ratio` iterations per transition once the buffer holds `learning_starts` transitions.
template <class Env>
class FeedForwardActors {
  using Traits = OffPolicyEnvTraits<Env>;

 public:
  using Algo = OffPolicyAlgo<Env>;
  using Runner = RunnerOf<Env>;
  static constexpr const char* kUpdate = "off-policy";

  /// The training copies (`pool` used when `threads` > 1).
  static std::unique_ptr<Env> make_env(const std::string& task, const CopyShard& shard, std::uint64_t /*seed*/,
                                       remarl::ThreadPool& pool, int threads) {
    return Traits::make(task, shard.copies, threads > 1 ? &pool : nullptr, shard.first_copy);
  }
  /// A family whose evaluation env is not built like its training copies (a Python env) has make_eval.
  static std::unique_ptr<Env> make_eval_env(const std::string& task, Index copies, std::uint64_t /*seed*/,
                                            remarl::ThreadPool& pool, int threads) {
    if constexpr (requires { Traits::make_eval(task, copies); }) return Traits::make_eval(task, copies);
    else return Traits::make(task, copies, threads > 1 ? &pool : nullptr);
  }

  FeedForwardActors(const Settings& s, const Env& env, Index train_envs, std::uint64_t seed, int threads, bool maddpg,
                    int levels)
      : levels_(levels) {
    remarl::OffPolicyConfig c;
    Traits::sizes(env, c);
    c.actor_hidden = parse_layers("actor_hidden", s.get_string("actor_hidden"));
    c.critic_hidden = parse_layers("critic_hidden", s.get_string("critic_hidden"));
    apply_fields(s, kOffPolicyFields, c);
    REMARL_CHECK(s.get_float("td_lambda") == 0.0, "remarl-train: 'td_lambda' = ", s.get_float("td_lambda"),
                 ": TD(lambda) targets need whole episodes, which only the recurrent learner replays; expected "
                 "td_lambda = 0 here, or --recurrent true on a smax map");
    c.gradient_chunks = static_cast<int>(std::min<std::int64_t>(s.get_int("gradient_chunks"), c.batch_size));
    apply_level_settings(s, c);
    c.num_threads = threads;
    c.seed = seed;
    gradient_chunks_ = c.gradient_chunks;
    // Combinations that can never train, and sizes that cannot fit, before anything large is allocated.
    REMARL_CHECK(c.batch_size <= c.buffer_capacity, "remarl-train: 'batch_size' = ", c.batch_size,
                 " is larger than 'buffer_size' = ", c.buffer_capacity,
                 ": a batch would repeat stored transitions; expected batch_size <= buffer_size");
    REMARL_CHECK(c.learning_starts < c.buffer_capacity, "remarl-train: 'learning_starts' = ", c.learning_starts,
                 " with 'buffer_size' = ", c.buffer_capacity, ": training starts once the buffer holds more than "
                 "learning_starts transitions, which it never will; expected learning_starts < buffer_size");
    {
      const double N = static_cast<double>(c.num_agents), f = sizeof(remarl::Scalar);
      const double actions = c.n_actions > 0 ? N * (4 + 2 * static_cast<double>(c.n_actions))
                                             : N * static_cast<double>(c.action_dim) * f;
      const double transition = 2 * (N * static_cast<double>(c.obs_dim) + static_cast<double>(c.state_dim)) * f +
                                actions + f + 2;
      // The networks, each with its target, gradient and Adam's two moments (the actor once more
      // per level and per gradient chunk): the actor (per agent unless shared), the critic (an
      // upper count over MADDPG's Q(s, a) and FACMAC's per-agent utility) and FACMAC's mixer
      // (about (state + 1) x embed x (N + 3) for QMIX's hypernetworks).
      const double act = static_cast<double>(c.n_actions > 0 ? c.n_actions : c.action_dim);
      const double obs = static_cast<double>(c.obs_dim), state = static_cast<double>(c.state_dim);
      const double actor = (c.shared_actor ? 1.0 : N) *
                           remarl::mlp_parameters(obs + (c.shared_actor && c.agent_id ? N : 0.0), c.actor_hidden, act);
      const double critic = remarl::mlp_parameters(state + obs + N * act, c.critic_hidden, 1.0) +
                            (maddpg ? 0.0 : (state + 1.0) * static_cast<double>(s.get_int("mixer_embed")) * (N + 3.0));
      const double chunks = static_cast<double>(c.gradient_chunks);
      remarl::MemoryEstimate mem;
      mem.add("actor_hidden", actor, (5.0 + static_cast<double>(levels_) + chunks) * f);
      mem.add("critic_hidden", critic, (5.0 + chunks) * f);
      mem.add("buffer_size", static_cast<double>(c.buffer_capacity), transition);
      // The sampled batch and the learner's per-level passes over it.
      mem.add("batch_size", static_cast<double>(c.batch_size), transition * 8);
      mem.check_fits("remarl-train");
    }
    collect_steps_ = std::max<std::int64_t>(1, s.get_int("collect_steps") / train_envs);
    train_ratio_ = s.get_float("train_ratio");
    if (maddpg && s.get_string("maddpg_critic") == "per-agent") {
      algo_ = std::make_unique<OffPolicyAlgoOf<Env, remarl::Recursion<remarl::Dynamic, remarl::PerAgentMaddpgLearner>>>(
          levels_, remarl::maddpg_config(c), remarl::make_maddpg_per_agent_critic(c));
    } else if (maddpg) {
      algo_ = std::make_unique<OffPolicyAlgoOf<Env, remarl::Recursion<remarl::Dynamic, remarl::MaddpgLearner>>>(
          levels_, remarl::maddpg_config(c), remarl::make_maddpg_critic(c));
    } else {
      const std::string mixer = s.get_string("mixer");
      const Index embed = s.get_int("mixer_embed");
      const remarl::OffPolicyConfig f = remarl::facmac_config(c);
      if (mixer == "qmix" || mixer == "qmix-nonmonotonic") {
        algo_ = std::make_unique<OffPolicyAlgoOf<Env, remarl::Recursion<remarl::Dynamic, remarl::FacmacLearner<>>>>(
            levels_, f, remarl::make_facmac_critic(f, embed, 64, mixer == "qmix"));
      } else if (mixer == "vdn") {
        using M = remarl::VdnMixer<remarl::Scalar>;
        algo_ = std::make_unique<OffPolicyAlgoOf<Env, remarl::Recursion<remarl::Dynamic, remarl::FacmacLearner<M>>>>(
            levels_, f, remarl::make_facmac_critic(f, M{}));
      } else {
        using M = remarl::VdnStateMixer<remarl::Scalar>;
        algo_ = std::make_unique<OffPolicyAlgoOf<Env, remarl::Recursion<remarl::Dynamic, remarl::FacmacLearner<M>>>>(
            levels_, f, remarl::make_facmac_critic(f, M(c.num_agents, c.state_dim, embed)));
      }
    }
  }

  [[nodiscard]] Algo& algo() noexcept { return *algo_; }
  [[nodiscard]] const Algo& algo() const noexcept { return *algo_; }
  [[nodiscard]] int gradient_chunks() const noexcept { return gradient_chunks_; }

  OffPolicyTrained train(Runner& runner) {
    remarl::OffPolicyRunStats st = algo_->run(runner, collect_steps_, train_ratio_);
    return {.episodes = st.episodes, .iterations = st.iterations, .critic_loss = st.critic_loss, .mean_q = st.mean_q,
            .actor_loss = st.actor_loss, .flops = static_cast<double>(st.iterations) * algo_->iteration_flops(),
            .finite = st.finite, .level_steps = std::move(st.level_steps),
            .grad_changes = std::move(st.level_grad_changes), .others_changes = std::move(st.level_others_changes),
            .effects = std::move(st.level_effects)};
  }
  /// The replay buffer at full capacity, when checkpointed (ReplaySpec::bytes_per_transition each).
  static remarl::CheckpointGrowth checkpoint_growth(const Runner& runner, bool with_buffer) {
    const remarl::ReplaySpec& b = runner.buffer().spec();
    return {with_buffer ? static_cast<double>(b.capacity) * static_cast<double>(b.bytes_per_transition()) : 0.0,
            "buffer_size"};
  }
  void act_greedy(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::VectorI& actions) {
    algo_->act_greedy(obs, masks, actions);
  }
  void act_greedy(const remarl::Matrix& obs, remarl::Matrix& actions) { algo_->act_greedy(obs, actions); }

 private:
  std::unique_ptr<Algo> algo_;
  int levels_ = 1, gradient_chunks_ = 1;
  std::int64_t collect_steps_ = 1000;
  double train_ratio_ = 1.0;
};

/// One seed of an off-policy learner on an env family's copies; `Actors` is what differs between
/// the feed-forward actors (FeedForwardActors, the default) and the GRU actors over episode
/// replay on SMAX (recurrent_offpolicy_smax_plugin.cpp): the env factories, the config and
/// learner behind its `Algo`, its `Runner`, and `train(runner)`, one session update's training.
/// The session (settings, env copies over ranks, evaluation, checkpoints, metrics) is this one.
///
/// Resume: the checkpoint holds the learner's whole state (remarl::save_learner), the runner's
/// counters and RNG streams, and the replay buffer unless --checkpoint-buffer false. The
/// Experiment re-seeds the env copies at checkpoint boundaries (the buffer's transitions stay
/// valid: each stores its own next observation), in the killed and the resumed run alike.
///
/// Data-parallel (a communicator of P > 1 ranks, docs/distributed.md#off-policy): this rank
/// steps copies [r·E/P, (r+1)·E/P) of the E = num_envs copies, ShardedEnv gathers every rank's
/// outputs each step, so every rank's runner sees the whole batch, acts on it from the same RNG
/// streams and appends the same transitions to its replay buffer (a replica, not a shard); the
/// learner samples the same minibatch on every rank and spreads its gradient chunks over the
/// ranks (ChunkedGradient). Every rank then holds the one-process learner and buffer bit for
/// bit, so the checkpoint rank 0 writes is the whole run's state.
template <class Env, class Actors = FeedForwardActors<Env>>
class OffPolicySession final : public remarl::TrainingSession {
 public:
  OffPolicySession(const Settings& s, const std::string& task, std::uint64_t seed, int threads, bool maddpg,
                   remarl::Communicator* comm)
      : pool_(threads), task_(task), comm_(comm != nullptr && comm->size() > 1 ? comm : nullptr) {
    const CopyShard shard = shard_copies(s.get_int("num_envs"), comm_);
    env_ = Actors::make_env(task, shard, seed, pool_, threads);
    train_env_ = std::make_unique<TrainEnvOf<Env>>(*env_, comm_ != nullptr ? *comm_ : single_);
    levels_ = static_cast<int>(s.get_int("k"));
    actors_ = std::make_unique<Actors>(s, *env_, train_env_->num_envs(), seed, threads, maddpg, levels_);
    with_buffer_ = s.get_bool("checkpoint_buffer");
    if (comm_ != nullptr) {
      const int chunks = actors_->gradient_chunks();
      REMARL_CHECK(chunks % comm_->size() == 0, "remarl-train: gradient_chunks = ", chunks, " over ", comm_->size(),
                   " ranks, expected the rank count to divide gradient_chunks");
      actors_->algo().set_communicator(comm_);
    }
    runner_ = actors_->algo().make_runner(*train_env_, seed);
    const Index eval_envs = std::min<Index>(s.get_int("eval_episodes"), 64);
    eval_env_ = Actors::make_eval_env(task, eval_envs, seed, pool_, threads);
  }

  [[nodiscard]] int recursion_levels() const override { return levels_ > 1 ? levels_ : 0; }
  /// The critic's TD loss and mean Q of the buffer's actions, the last level's actor loss
  /// (means over the iterations since the last evaluation), the training iterations run and
  /// their dense-layer FLOPs (the learner's iteration_flops: critic step, all K actor levels,
  /// the level-(k−1) forward passes; the recurrent learner's count of each iteration's
  /// unrolled length), a compute-fair x axis.
  /// With K >= 2: each level's gradient change and others' action change (offpolicy_metrics).
  [[nodiscard]] std::vector<remarl::MetricSpec> metrics() const override { return offpolicy_metrics(levels_); }

  remarl::UpdateReport update() override {
    const OffPolicyTrained st = actors_->train(*runner_);
    REMARL_CHECK(st.finite, "remarl-train: the ", Actors::kUpdate, " update diverged (critic loss ", st.critic_loss,
                 ", actor loss ", st.actor_loss, "); try a smaller --lr or --critic-lr");
    remarl::UpdateReport u;
    u.env_steps = st.episodes.env_steps;
    // Per iteration: one critic step and K actor steps.
    u.gradient_evaluations = st.iterations * (levels_ + 1);
    if (levels_ > 1) {
      u.level_steps = st.level_steps;
      if (u.level_steps.empty()) u.level_steps.assign(static_cast<std::size_t>(levels_), std::numeric_limits<double>::quiet_NaN());
    }
    u.train_episodes = st.episodes.episodes;
    u.train_return_sum = st.episodes.mean_return * static_cast<double>(st.episodes.episodes);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const bool trained = st.iterations > 0;
    u.metrics = {trained ? st.critic_loss : nan, trained ? st.mean_q : nan, trained ? st.actor_loss : nan,
                 static_cast<double>(st.iterations), st.flops};
    for (int k = 2; k <= levels_; ++k) {
      const auto at = [&](const std::vector<double>& v) { return v.size() >= std::size_t(k) ? v[std::size_t(k - 1)] : nan; };
      u.metrics.push_back(at(st.grad_changes));
      u.metrics.push_back(at(st.others_changes));
      u.metrics.push_back(at(st.effects));
    }
    if (levels_ > 1 && trained)
      inert_.check(st.level_steps, actors_->algo().actor_parameters(), comm_ == nullptr || comm_->rank() == 0);
    return u;
  }

  /// Greedy actions on separate copies, exactly one episode per copy (remarl::evaluate_episodes).
  remarl::EvalReport evaluate(std::int64_t episodes, std::uint64_t seed) override {
    return actors_->algo().evaluate(*eval_env_, episodes, seed);
  }
  void act_greedy(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::VectorI& actions) override {
    if constexpr (requires { actors_->act_greedy(obs, masks, actions); }) actors_->act_greedy(obs, masks, actions);
    else remarl::TrainingSession::act_greedy(obs, masks, actions);
  }
  void act_greedy(const remarl::Matrix& obs, remarl::Matrix& actions) override {
    if constexpr (requires { actors_->act_greedy(obs, actions); }) actors_->act_greedy(obs, actions);
    else remarl::TrainingSession::act_greedy(obs, actions);
  }

  /// One greedy episode on a single copy in the family's replay format.
  void record_episode(const std::filesystem::path& file, std::uint64_t seed) override {
    actors_->algo().record(task_, file, seed);
  }

  void reseed(std::uint64_t seed) override { runner_->reseed(seed); }

  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override {
    actors_->algo().save(w, std::string(prefix) + "learner/");
    runner_->save(w, std::string(prefix) + "runner/", with_buffer_);
  }
  /// The buffer at full capacity, when checkpointed (Actors::checkpoint_growth).
  [[nodiscard]] remarl::CheckpointGrowth checkpoint_growth() const override {
    return Actors::checkpoint_growth(*runner_, with_buffer_);
  }
  void load(const remarl::CheckpointReader& r, std::string_view prefix) override {
    actors_->algo().load(r, std::string(prefix) + "learner/");
    runner_->load(r, std::string(prefix) + "runner/", with_buffer_);
  }
  void check_loaded(std::int64_t updates, std::int64_t env_steps) const override {
    (void)updates;
    REMARL_CHECK(runner_->env_steps() == env_steps, "remarl-train: checkpoint entry 'session/runner/env_steps' is ",
                 runner_->env_steps(), ", expected the checkpoint's ", env_steps, " env steps");
  }

 private:
  remarl::ThreadPool pool_;
  std::string task_;
  remarl::Communicator* comm_ = nullptr;  // null: one process
  remarl::SingleProcessCommunicator single_;
  std::unique_ptr<Env> env_, eval_env_;
  std::unique_ptr<TrainEnvOf<Env>> train_env_;
  std::unique_ptr<Actors> actors_;
  std::unique_ptr<typename Actors::Runner> runner_;
  int levels_ = 1;
  bool with_buffer_ = true;
  InertLevelWarning inert_;
};

inline std::vector<SettingSpec> offpolicy_settings() {
  const std::string g = "offpolicy";
  return {
      make_spec("actor_hidden", Kind::kString, std::string("400,300"), "actor hidden layers (ReLU), tanh output", {}, -1,
                1, g),
      make_spec("critic_hidden", Kind::kString, std::string("400,300"),
                "critic (MADDPG) or per-agent utility (FACMAC) hidden layers", {}, -1, 1, g),
      make_spec("mixer", Kind::kChoice, std::string("qmix"), "FACMAC's mixer of the per-agent utilities",
                {"qmix", "qmix-nonmonotonic", "vdn", "vdn-s"}, -1, 1, g),
      make_spec("maddpg_critic", Kind::kChoice, std::string("shared"),
                "MADDPG's critic: one team Q(s, a) (FACMAC's baseline) or one Q_i(s, a) per agent (Lowe et al.)",
                {"shared", "per-agent"}, -1, 1, g),
      make_spec("maddpg_others", Kind::kChoice, std::string("buffer"),
                "MADDPG's level-1 others' actions: the buffer's (as published) or their current policy's",
                {"buffer", "policy"}, -1, 1, g),
      make_spec("level_step", Kind::kChoice, std::string("optimizer"),
                "levels below K: the training optimiser's step (optimizer) or eq. 2's plain gradient step of "
                "size level_lr (gradient); level K always takes the optimiser's step",
                {"optimizer", "gradient"}, -1, 1, g),
      make_spec("level_lr", Kind::kFloat, 1e-3, "eta_look of --level-step gradient", {}, 1e-12, 1e6, g),
      make_spec("td_lambda", Kind::kFloat, 0.0,
                "with --recurrent true: lambda of the critic's TD(lambda) targets over each episode (FACMAC's SMAC "
                "setting: 0.8; 0: one-step targets)",
                {}, 0, 1, g),
      make_spec("level_inner_steps", Kind::kInt, std::int64_t{1}, "plain gradient steps per level below K (gradient)",
                {}, 1, 1000, g),
      make_spec("mixer_embed", Kind::kInt, std::int64_t{64}, "QMIX / VDN-S embedding width", {}, 1, 4096, g),
      make_spec("shared_actor", Kind::kChoice, std::string("true"), "one actor network for all agents",
                {"true", "false"}, -1, 1, g),
      make_spec("agent_id", Kind::kChoice, std::string("false"), "a shared actor also sees the agent-id one-hot",
                {"true", "false"}, -1, 1, g),
      make_spec("batch_size", Kind::kInt, std::int64_t{100}, "transitions per training iteration", {}, 1, 1e6, g),
      make_spec("buffer_size", Kind::kInt, std::int64_t{1'000'000}, "replay buffer capacity (transitions)", {}, 1, 1e9,
                g),
      make_spec("tau", Kind::kFloat, 0.001, "Polyak rate of the target networks per iteration", {}, 1e-9, 1, g),
      make_spec("adam_eps", Kind::kFloat, 0.01, "Adam's eps (FACMAC: 0.01)", {}, 1e-12, 1, g),
      make_spec("action_reg", Kind::kFloat, 1e-3, "actor loss += action_reg * mean(mu^2)", {}, 0, 100, g),
      make_spec("start_steps", Kind::kInt, std::int64_t{10000}, "uniform random actions for the first env steps", {}, 0,
                1e12, g),
      make_spec("epsilon_start", Kind::kFloat, 0.5, "discrete actions: epsilon-mixed softmax sampling, start epsilon",
                {}, 0, 1, g),
      make_spec("epsilon_end", Kind::kFloat, 0.05, "discrete actions: final epsilon", {}, 0, 1, g),
      make_spec("epsilon_anneal_steps", Kind::kInt, std::int64_t{50000}, "discrete actions: env steps of the linear decay",
                {}, 0, 1e12, g),
      make_spec("noise", Kind::kFloat, 0.1, "Gaussian exploration noise sigma (clamped to [-1, 1])", {}, 0, 10, g),
      make_spec("learning_starts", Kind::kInt, std::int64_t{1000}, "train once the buffer holds more transitions", {},
                0, 1e12, g),
      make_spec("train_ratio", Kind::kFloat, 1.0, "training iterations per transition collected", {}, 1e-6, 1e3, g),
      make_spec("collect_steps", Kind::kInt, std::int64_t{1000},
                "env steps per session update (the unit of metrics rows and checkpoint_every)", {}, 1, 1e9, g),
      make_spec("checkpoint_buffer", Kind::kChoice, std::string("true"),
                "store the replay buffer in checkpoints (false: smaller files, a resume refills an empty buffer)",
                {"true", "false"}, -1, 1, g),
  };
}

/// Shared settings whose FACMAC default differs from the PPO family's (specs/offpolicy.md).
inline std::vector<std::pair<std::string, Value>> offpolicy_defaults() {
  return {{"lr", 1e-3}, {"critic_lr", 1e-3}, {"num_envs", std::int64_t{1}}, {"gradient_chunks", std::int64_t{1}},
          {"eval_episodes", std::int64_t{10}}, {"anneal_lr", std::string("false")}};
}

/// Registers the four off-policy algorithms (idempotent: every family plug-in calls it) and their
/// factories on `family`.
template <class Env>
void register_offpolicy(Registry& reg, const remarl_examples::EnvFamily& family) {
  const auto add = [&](const std::string& name, const std::string& what, int def_k, int max_k) {
    AlgorithmInfo a{name, what, def_k, 1, max_k, offpolicy_settings(), {}};
    a.defaults = offpolicy_defaults();
    a.recurrent = true;  // GRU actors on SMAX (Traits::make_recurrent; docs/algorithms/refacmac.md#recurrent-agents)
    a.data_parallel = true;  // replicated replay, gradient chunks over the ranks (docs/distributed.md#off-policy)
    reg.add_algorithm(std::move(a));
  };
  add("facmac", "FACMAC: factored QMIX critic, centralised policy gradient (paper eq. 10)", 1, 1);
  add("refacmac", "ReFACMAC: K levels of recursive reasoning over FACMAC (paper eq. 12)", 2, 16);
  add("maddpg", "MADDPG: one centralised critic Q(s, a), others' actions from the buffer (paper eq. 9)", 1, 1);
  add("remaddpg", "ReMADDPG: K levels of recursive reasoning over MADDPG (paper eq. 11)", 2, 16);
  reg.add_family(family);
  for (const char* algo : {"facmac", "refacmac", "maddpg", "remaddpg"}) {
    const bool maddpg = std::string(algo).find("maddpg") != std::string::npos;
    reg.add_factory(algo, family.prefix, [maddpg](const SessionRequest& r) -> std::unique_ptr<remarl::TrainingSession> {
      if (r.settings.has("recurrent") && r.settings.get_bool("recurrent")) {
        if constexpr (requires { OffPolicyEnvTraits<Env>::make_recurrent(r, maddpg); }) {
          return OffPolicyEnvTraits<Env>::make_recurrent(r, maddpg);
        } else {
          remarl::detail::fail("remarl-train: 'recurrent' = true: the off-policy family has recurrent actors on smax "
                               "only, not on '", r.task, "'. Drop --recurrent");
        }
      }
      return std::make_unique<OffPolicySession<Env>>(r.settings, r.task, r.seed, r.threads, maddpg, r.comm);
    });
  }
}

}  // namespace offpolicy_detail

using offpolicy_detail::register_offpolicy;

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_OFFPOLICY_SESSION_HPP
