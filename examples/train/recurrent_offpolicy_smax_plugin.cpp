// remarl-train plug-in: FACMAC, ReFACMAC, MADDPG and ReMADDPG with recurrent (GRU) actors on SMAX
// (--recurrent true; episode replay, the paper's SMAC settings §5.2; docs/algorithms/refacmac.md#recurrent-agents).
// SPDX-License-Identifier: MIT
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "../common/smax_env.hpp"
#include "../common/smax_replay.hpp"
#include "offpolicy_session.hpp"
#include "recurrent_offpolicy.hpp"
#include "registry.hpp"
#include "remarl/algorithms/facmac.hpp"
#include "remarl/algorithms/maddpg.hpp"
#include "remarl/algorithms/recurrent_off_policy_learner.hpp"
#include "remarl/envs/smax.hpp"
#include "remarl/recursion/recursion.hpp"
#include "remarl/train/episode_runner.hpp"
#include "remarl/train/evaluate.hpp"
#include "remarl/train/sharded_env.hpp"

namespace remarl_train {
namespace {

using remarl::Index;
using remarl::envs::Smax;
using remarl_examples::SmaxEnvFactory;
using TrainSmax = remarl::ShardedEnv<Smax>;

/// What one recurrent iteration reports to EpisodeRunner (its `update` stats).
struct IterationStats {
  double loss = 0.0, mean_q = 0.0, grad_norm = 0.0, flops = 0.0;
  bool finite = true;
};

/// EpisodeRunner's learner contract over Recursion<K, RecurrentOffPolicyLearner>: one runner
/// "gradient step" is one whole iteration (critic TD step, K actor levels, target schedule), so
/// the runner's collection, ε schedule, episode buffer, sampling streams and checkpoints serve
/// the recurrent off-policy family unchanged. It also sums the actor losses and level steps.
template <class Rec>
class RecurrentIterations {
 public:
  template <class... Args>
  explicit RecurrentIterations(Args&&... args) : rec_(std::forward<Args>(args)...) {}
  [[nodiscard]] Rec& recursion() noexcept { return rec_; }
  [[nodiscard]] const Rec& recursion() const noexcept { return rec_; }
  [[nodiscard]] auto& learner() noexcept { return rec_.learner(); }
  [[nodiscard]] const remarl::RecurrentOffPolicyConfig& config() const { return rec_.learner().config(); }
  [[nodiscard]] remarl::EpisodeSpec episode_spec(Index E) const { return rec_.learner().episode_spec(E); }
  void act(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, double eps, remarl::Rng& rng,
           remarl::Matrix& memory, remarl::VectorI& actions) {
    rec_.learner().act(obs, masks, eps, rng, memory, actions);
  }
  void set_batch(const remarl::EpisodeBatch& b) { rec_.learner().set_batch(b); }
  [[nodiscard]] const remarl::Vector& policies() const { return rec_.learner().policies(); }
  IterationStats update(const remarl::Vector& /*current*/, int /*level*/) {
    const auto& rep = rec_.update();
    IterationStats s{rep.begin_stats.critic_loss, rep.begin_stats.mean_q, rep.begin_stats.grad_norm,
                     rec_.learner().last_flops(), rep.begin_stats.finite};
    for (const auto& l : rep.stats) s.finite = s.finite && l.finite;
    actor_loss_ += rep.stats.back().actor_loss;
    if (level_steps_.size() != rep.step_sizes.size()) level_steps_.assign(rep.step_sizes.size(), 0.0);
    for (std::size_t k = 0; k < rep.step_sizes.size(); ++k) level_steps_[k] += rep.step_sizes[k];
    if (grad_changes_.size() != rep.stats.size()) grad_changes_.assign(rep.stats.size(), 0.0);
    if (others_changes_.size() != rep.stats.size()) others_changes_.assign(rep.stats.size(), 0.0);
    if (effects_.size() != rep.stats.size()) effects_.assign(rep.stats.size(), 0.0);
    for (std::size_t k = 0; k < rep.stats.size(); ++k) {
      grad_changes_[k] += rep.stats[k].grad_change;
      others_changes_[k] += rep.stats[k].others_change;
      effects_[k] += rep.stats[k].effect;
    }
    ++count_;
    return s;
  }
  void finish_update() {}
  /// The mean actor loss, level steps and level diagnostics (`diag`: per level k its
  /// grad_change, its others_change, then its effect) since the last call (NaN / empty when none ran).
  double take(std::vector<double>& level_steps, std::vector<double>& diag) {
    const double n = static_cast<double>(count_);
    const double loss = count_ > 0 ? actor_loss_ / n : std::numeric_limits<double>::quiet_NaN();
    level_steps = level_steps_;
    for (double& v : level_steps) v /= std::max(1.0, n);
    diag.clear();
    for (std::size_t k = 0; k < grad_changes_.size(); ++k) {
      diag.push_back(grad_changes_[k] / std::max(1.0, n));
      diag.push_back(others_changes_[k] / std::max(1.0, n));
      diag.push_back(effects_[k] / std::max(1.0, n));
    }
    actor_loss_ = 0.0;
    level_steps_.clear();
    grad_changes_.clear();
    others_changes_.clear();
    effects_.clear();
    count_ = 0;
    return loss;
  }

 private:
  Rec rec_;
  double actor_loss_ = 0.0;
  std::vector<double> level_steps_, grad_changes_, others_changes_, effects_;
  std::int64_t count_ = 0;
};

/// Type-erased over the critic (MADDPG's central Q, FACMAC's QMIX-mixed utilities).
class RecurrentAlgo {
 public:
  virtual ~RecurrentAlgo() = default;
  virtual remarl::EpisodeRunStats run(remarl::EpisodeRunner<TrainSmax>& runner, std::int64_t steps) = 0;
  virtual double take(std::vector<double>& level_steps, std::vector<double>& diag) = 0;
  [[nodiscard]] virtual const remarl::Vector& actor_parameters() const = 0;
  virtual std::unique_ptr<remarl::EpisodeRunner<TrainSmax>> make_runner(TrainSmax& env, std::uint64_t seed) = 0;
  virtual remarl::EvalReport evaluate(Smax& env, std::int64_t episodes, std::uint64_t seed) = 0;
  virtual void record(const std::string& map, const std::filesystem::path& file, std::uint64_t seed) = 0;
  virtual void set_communicator(remarl::Communicator* comm) = 0;
  virtual void save(remarl::CheckpointWriter& w, std::string_view prefix) const = 0;
  virtual void load(const remarl::CheckpointReader& r, std::string_view prefix) = 0;
};

template <class Learner>
class RecurrentAlgoOf final : public RecurrentAlgo {
  using Rec = remarl::Recursion<remarl::Dynamic, Learner>;

 public:
  template <class... Args>
  explicit RecurrentAlgoOf(Args&&... args) : it_(std::forward<Args>(args)...) {}
  remarl::EpisodeRunStats run(remarl::EpisodeRunner<TrainSmax>& runner, std::int64_t steps) override {
    return runner.run(it_, remarl::BatchedSteps{steps});
  }
  double take(std::vector<double>& level_steps, std::vector<double>& diag) override {
    return it_.take(level_steps, diag);
  }
  [[nodiscard]] const remarl::Vector& actor_parameters() const override { return it_.recursion().learner().actor_parameters(); }
  std::unique_ptr<remarl::EpisodeRunner<TrainSmax>> make_runner(TrainSmax& env, std::uint64_t seed) override {
    return std::make_unique<remarl::EpisodeRunner<TrainSmax>>(env, it_, seed);
  }
  remarl::EvalReport evaluate(Smax& env, std::int64_t episodes, std::uint64_t seed) override {
    return remarl::evaluate_episodes(env, it_.learner(), episodes, seed, remarl_examples::SmaxLost{});
  }
  void record(const std::string& map, const std::filesystem::path& file, std::uint64_t seed) override {
    remarl_examples::write_smax_episode(map, it_.learner(), file, seed);
  }
  void set_communicator(remarl::Communicator* comm) override { it_.learner().set_communicator(comm); }
  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override {
    remarl::save_learner(w, prefix, it_.recursion());
  }
  void load(const remarl::CheckpointReader& r, std::string_view prefix) override {
    remarl::load_learner(r, prefix, it_.recursion());
  }

 private:
  RecurrentIterations<Rec> it_;
};

/// OffPolicySession's part for recurrent FACMAC / ReFACMAC / MADDPG / ReMADDPG on a SMAX map
/// (offpolicy_session.hpp: the session, its evaluation, checkpoints and metrics are the
/// feed-forward family's). A session update collects `rollout_length` steps of every copy into
/// the episode buffer (whole episodes), then, once `learning_starts` env steps are done and the
/// buffer holds `batch_episodes` episodes, runs `epochs` iterations (each on a fresh batch of
/// whole episodes). Resume and data-parallel runs as the value-based plug-in's
/// (value_based_smax_plugin.cpp): the checkpoint holds the learner, the runner's counters and
/// RNG streams and the episode buffer unless --checkpoint-buffer false; open episodes are
/// dropped at checkpoint boundaries in the killed and the resumed run alike. update_flops counts
/// each iteration's actual unrolled length (RecurrentOffPolicyLearner::last_flops).
class RecurrentSmaxActors {
 public:
  using Algo = RecurrentAlgo;
  using Runner = remarl::EpisodeRunner<TrainSmax>;
  static constexpr const char* kUpdate = "recurrent off-policy";

  static std::unique_ptr<Smax> make_env(const std::string& map, const CopyShard& shard, std::uint64_t seed,
                                        remarl::ThreadPool& pool, int /*threads*/) {
    remarl::envs::SmaxOptions options;
    options.first_copy = shard.first_copy;
    return SmaxEnvFactory::make({.task = map, .copies = shard.copies, .options = options, .seed = seed, .pool = &pool});
  }
  static std::unique_ptr<Smax> make_eval_env(const std::string& map, Index copies, std::uint64_t seed,
                                             remarl::ThreadPool& pool, int /*threads*/) {
    return SmaxEnvFactory::make({.task = map, .copies = copies, .seed = seed, .pool = &pool});
  }

  RecurrentSmaxActors(const Settings& s, const Smax& env, Index /*train_envs*/, std::uint64_t seed, int threads,
                      bool maddpg, int levels) {
    remarl::RecurrentOffPolicyConfig c;
    c.num_agents = env.num_agents();
    c.obs_dim = env.obs_dim();
    c.state_dim = env.state_dim();
    c.n_actions = env.n_actions();
    c.max_episode_steps = env.options().max_steps;
    c.hidden = s.get_int("gru_hidden");
    c.critic_hidden = offpolicy_detail::parse_layers("critic_hidden", s.get_string("critic_hidden"));
    c.agent_id = true;  // parameter sharing: the shared actor sees the agent one-hot (paper §5.2)
    c.batch_size = s.get_int("batch_episodes");
    c.buffer_capacity = s.get_int("buffer_episodes");
    c.target_update_interval = s.get_int("target_update_interval");
    c.epochs = s.get_int("epochs");
    c.gamma = s.get_float("gamma");
    c.td_lambda = s.get_float("td_lambda");
    c.tau = s.get_float("tau");
    c.lr = s.get_float("lr");
    c.critic_lr = s.get_float("critic_lr");
    c.adam_eps = s.get_float("adam_eps");
    c.max_grad_norm = s.get_float("max_grad_norm");
    c.epsilon_start = s.get_float("epsilon_start");
    c.epsilon_end = s.get_float("epsilon_end");
    c.epsilon_anneal_steps = s.get_int("epsilon_anneal_steps");
    c.learning_starts = s.get_int("learning_starts");
    c.gradient_chunks = static_cast<int>(std::min<std::int64_t>(s.get_int("gradient_chunks"), c.batch_size));
    offpolicy_detail::apply_level_settings(s, c);
    c.num_threads = threads;
    c.seed = seed;
    gradient_chunks_ = c.gradient_chunks;
    if (maddpg) {
      c.style = remarl::OffPolicyStyle::kMaddpg;
      algo_ = std::make_unique<RecurrentAlgoOf<remarl::RecurrentOffPolicyLearner<remarl::CentralQCritic<remarl::Scalar>>>>(
          levels, c, remarl::make_maddpg_critic(c));
    } else {
      REMARL_CHECK(s.get_string("mixer") == "qmix", "remarl-train: with --recurrent, FACMAC's mixer is 'qmix' "
                   "(the paper's SMAC setting); 'mixer' = \"", s.get_string("mixer"), "\" is not implemented there");
      c.style = remarl::OffPolicyStyle::kFacmac;
      algo_ = std::make_unique<
          RecurrentAlgoOf<remarl::RecurrentOffPolicyLearner<remarl::FactoredQCritic<remarl::QmixMixer<remarl::Scalar>>>>>(
          levels, c, remarl::make_facmac_critic(c, s.get_int("mixer_embed"), 64, true));
    }
    rollout_ = s.get_int("rollout_length");
  }

  [[nodiscard]] Algo& algo() noexcept { return *algo_; }
  [[nodiscard]] const Algo& algo() const noexcept { return *algo_; }
  [[nodiscard]] int gradient_chunks() const noexcept { return gradient_chunks_; }

  offpolicy_detail::OffPolicyTrained train(Runner& runner) {
    const remarl::EpisodeRunStats st = algo_->run(runner, rollout_);
    offpolicy_detail::OffPolicyTrained t;
    t.episodes = st.episodes;
    t.iterations = st.gradient_steps;
    t.critic_loss = st.loss;
    t.mean_q = st.mean_q;
    t.flops = st.flops;
    t.finite = st.finite;
    std::vector<double> diag;  // per level: grad_change, others_change, effect
    t.actor_loss = algo_->take(t.level_steps, diag);
    for (std::size_t k = 0; k + 2 < diag.size(); k += 3) {
      t.grad_changes.push_back(diag[k]);
      t.others_changes.push_back(diag[k + 1]);
      t.effects.push_back(diag[k + 2]);
    }
    return t;
  }
  /// The episode buffer at full capacity, when checkpointed (EpisodeSpec::bytes_per_episode each).
  static remarl::CheckpointGrowth checkpoint_growth(const Runner& runner, bool with_buffer) {
    const remarl::EpisodeSpec& b = runner.buffer().spec();
    return {with_buffer ? static_cast<double>(b.capacity) * static_cast<double>(b.bytes_per_episode()) : 0.0,
            "buffer_episodes"};
  }

 private:
  std::unique_ptr<Algo> algo_;
  int gradient_chunks_ = 1;
  std::int64_t rollout_ = 64;
};

}  // namespace

std::unique_ptr<remarl::TrainingSession> make_recurrent_offpolicy_smax(const SessionRequest& r, bool maddpg) {
  return std::make_unique<offpolicy_detail::OffPolicySession<Smax, RecurrentSmaxActors>>(r.settings, r.task, r.seed,
                                                                                         r.threads, maddpg, r.comm);
}

}  // namespace remarl_train
