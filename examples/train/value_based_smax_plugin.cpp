// remarl-train plug-in: IQL, VDN and QMIX (recurrent agents, episode replay; paper §5.1) on SMAX maps.
// SPDX-License-Identifier: MIT
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "../common/smax_env.hpp"
#include "../common/smax_replay.hpp"
#include "config_fields.hpp"
#include "registry.hpp"
#include "remarl/train/memory_budget.hpp"
#include "remarl/algorithms/value_based.hpp"
#include "remarl/envs/smax.hpp"
#include "remarl/train/episode_runner.hpp"
#include "remarl/train/evaluate.hpp"
#include "remarl/train/sharded_env.hpp"

namespace remarl_train {
namespace {

using remarl::Index;
using remarl::envs::Smax;

/// The value-based family's settings that set a ValueBasedConfig field as they are.
using remarl::ValueBasedConfig;
constexpr ConfigField<ValueBasedConfig> kValueBasedFields[] = {
    field<&ValueBasedConfig::hidden>("hidden"),
    field<&ValueBasedConfig::agent_id>("agent_id"),
    field<&ValueBasedConfig::mixer_embed>("mixer_embed"),
    field<&ValueBasedConfig::mixer_hidden>("mixer_hidden"),
    field<&ValueBasedConfig::mixer_init_scale>("mixer_init_scale"),
    field<&ValueBasedConfig::gamma>("gamma"),
    field<&ValueBasedConfig::lr>("lr"),
    field<&ValueBasedConfig::adam_eps>("adam_eps"),
    field<&ValueBasedConfig::max_grad_norm>("max_grad_norm"),
    field<&ValueBasedConfig::reward_scale>("reward_scale"),
    field<&ValueBasedConfig::target_update_interval>("target_update_interval"),
    field<&ValueBasedConfig::double_q>("double_q"),
    field<&ValueBasedConfig::buffer_capacity>("buffer_episodes"),
    field<&ValueBasedConfig::batch_size>("batch_episodes"),
    field<&ValueBasedConfig::epochs>("epochs"),
    field<&ValueBasedConfig::epsilon_start>("epsilon_start"),
    field<&ValueBasedConfig::epsilon_end>("epsilon_end"),
    field<&ValueBasedConfig::learning_starts>("ql_learning_starts"),
};
using remarl_examples::SmaxEnvFactory;
/// The training copies: this rank's SMAX copies seen as the whole batch (a pass-through in one process).
using TrainSmax = remarl::ShardedEnv<Smax>;

/// One seed of IQL / VDN / QMIX on a SMAX map. A session update is JaxMARL's: `rollout_length`
/// steps of every copy into the episode buffer, then (after the ε decay, or `ql_learning_starts`)
/// `epochs` gradient steps on fresh batches of `batch_episodes` episodes and one tick of the hard
/// target schedule. Resume: the checkpoint holds the learner (θ, θ⁻, Adam, counters), the runner's
/// counters and RNG streams, and the episode buffer unless --checkpoint-buffer false; the open
/// episodes are dropped at every checkpoint boundary, where the Experiment reseeds the copies in
/// the killed and the resumed run alike.
///
/// Data-parallel (a communicator of P > 1 ranks, docs/distributed.md#value-based), as the
/// off-policy family: this rank steps copies [r·E/P, (r+1)·E/P) of the E = num_envs copies
/// (SmaxOptions::first_copy), ShardedEnv gathers every rank's outputs each step, so every rank's
/// runner acts on the whole batch from the same exploration stream and commits the same episodes
/// to its own replica of the episode buffer; every rank samples the same batches, and the
/// learner spreads its `gradient_chunks` over the ranks (ChunkedGradient). Every rank then holds
/// the one-process learner and buffer bit for bit, so rank 0's checkpoint is the whole run's state.
class ValueBasedSmaxSession final : public remarl::TrainingSession {
 public:
  ValueBasedSmaxSession(const Settings& s, const std::string& map, std::uint64_t seed, int threads,
                        remarl::ValueMixing mixing, remarl::Communicator* comm)
      : pool_(threads), map_(map), comm_(comm != nullptr && comm->size() > 1 ? comm : nullptr) {
    const CopyShard shard = shard_copies(s.get_int("num_envs"), comm_);
    const Index copies = shard.copies;
    remarl::envs::SmaxOptions options;
    options.first_copy = shard.first_copy;
    env_ = SmaxEnvFactory::make({.task = map, .copies = copies, .options = options, .seed = seed, .pool = &pool_});
    train_env_ = std::make_unique<TrainSmax>(*env_, comm_ != nullptr ? *comm_ : single_);
    remarl::ValueBasedConfig c;
    c.mixing = mixing;
    c.num_agents = env_->num_agents();
    c.obs_dim = env_->obs_dim();
    c.state_dim = env_->state_dim();
    c.n_actions = env_->n_actions();
    c.max_episode_steps = env_->options().max_steps;
    apply_fields(s, kValueBasedFields, c);
    c.epsilon_decay_steps =
        static_cast<std::int64_t>(std::llround(s.get_float("epsilon_decay_fraction") * static_cast<double>(s.get_int("steps"))));
    // Whole episodes per chunk: at most batch_episodes chunks (as the PPO family caps its chunks).
    c.gradient_chunks = static_cast<int>(std::min<std::int64_t>(s.get_int("gradient_chunks"), c.batch_size));
    c.num_threads = threads;
    c.seed = seed;
    // Combinations that can never train, and sizes that cannot fit, before anything large is allocated.
    REMARL_CHECK(c.batch_size <= c.buffer_capacity, "remarl-train: 'batch_episodes' = ", c.batch_size,
                 " is larger than 'buffer_episodes' = ", c.buffer_capacity, ": the buffer can never hold one batch, so "
                 "the learner would never train; expected batch_episodes <= buffer_episodes");
    {
      const double N = static_cast<double>(c.num_agents), T = static_cast<double>(c.max_episode_steps),
                   f = sizeof(remarl::Scalar);
      // One stored episode: T + 1 observations, masks and states, T actions, rewards and flags.
      const double episode = (T + 1) * (N * static_cast<double>(c.obs_dim) * f + N * static_cast<double>(c.n_actions) +
                                        static_cast<double>(c.state_dim) * f) + T * (N * 4 + f + 2);
      // The networks, each with its target, gradient and Adam's two moments (and a gradient per
      // chunk): the shared recurrent agent network and QMIX's hypernetworks (about two state ->
      // mixer_hidden layers and mixer_hidden -> embed x (N + 1) heads).
      const double state = static_cast<double>(c.state_dim), embed = static_cast<double>(c.mixer_embed),
                   mh = static_cast<double>(c.mixer_hidden);
      const double agent = remarl::dense_gru_dense_parameters(static_cast<double>(c.input_size()),
                                                              static_cast<double>(c.hidden),
                                                              static_cast<double>(c.n_actions));
      const double mixer = c.mixing == remarl::ValueMixing::kQmix
                               ? 2.0 * (state + 1.0) * mh + (mh + 1.0) * embed * (N + 1.0) + (state + 1.0) * embed
                               : 0.0;
      remarl::MemoryEstimate mem;
      mem.add("hidden", agent + mixer, (5.0 + static_cast<double>(c.gradient_chunks)) * f);
      mem.add("buffer_episodes", static_cast<double>(c.buffer_capacity + copies), episode);
      // The sampled batch, and the recurrent network's and mixer's per-step workspaces over it.
      mem.add("batch_episodes", static_cast<double>(c.batch_size),
              episode + (T + 1) * N * static_cast<double>(c.hidden) * f * 8);
      mem.check_fits("remarl-train");
    }
    make_learner(c);
    runner_ = std::make_unique<remarl::EpisodeRunner<TrainSmax>>(*train_env_, *learner_, seed);
    rollout_ = s.get_int("rollout_length");
    with_buffer_ = s.get_bool("checkpoint_buffer");
    const Index eval_envs = std::min<Index>(s.get_int("eval_episodes"), 64);
    eval_env_ = SmaxEnvFactory::make({.task = map, .copies = eval_envs, .seed = seed, .pool = &pool_});
  }

  [[nodiscard]] int recursion_levels() const override { return 0; }
  /// Means over the updates since the last evaluation of the TD loss (mean squared error of the
  /// filled steps), the trained value's mean (Q_tot, or Q_i for IQL), the pre-clip gradient norm
  /// and ε; the run's gradient steps and their dense-layer FLOPs (online forward and backward,
  /// target forward, the mixer's passes; nn/flops.hpp's rule).
  [[nodiscard]] std::vector<remarl::MetricSpec> metrics() const override {
    using Kind = remarl::MetricSpec::Kind;
    return {{"td_loss", Kind::kMean, true},   {"mean_q", Kind::kMean, true},      {"grad_norm", Kind::kMean, true},
            {"epsilon", Kind::kMean, true},   {"iterations", Kind::kTotal, false}, {"update_flops", Kind::kTotal, false}};
  }

  remarl::UpdateReport update() override {
    const remarl::EpisodeRunStats st = runner_->run(*learner_, remarl::BatchedSteps{rollout_});
    REMARL_CHECK(st.finite, "remarl-train: the ", remarl::mixing_name(learner_->config().mixing),
                 " update diverged (TD loss ", st.loss, "); try a smaller --lr or --reward-scale");
    remarl::UpdateReport u;
    u.env_steps = st.episodes.env_steps;
    u.gradient_evaluations = st.gradient_steps;  // one loss gradient (agent network + mixer) per step
    u.train_episodes = st.episodes.episodes;
    u.train_return_sum = st.episodes.mean_return * static_cast<double>(st.episodes.episodes);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const bool trained = st.gradient_steps > 0;
    u.metrics = {trained ? st.loss : nan, trained ? st.mean_q : nan, trained ? st.grad_norm : nan, st.epsilon,
                 static_cast<double>(st.gradient_steps), st.flops};
    return u;
  }

  /// Greedy (masked argmax) recurrent agents on separate copies, one episode per copy.
  remarl::EvalReport evaluate(std::int64_t episodes, std::uint64_t seed) override {
    return remarl::evaluate_episodes(*eval_env_, *learner_, episodes, seed, remarl_examples::SmaxLost{});
  }
  void record_episode(const std::filesystem::path& file, std::uint64_t seed) override {
    remarl_examples::write_smax_episode(map_, *learner_, file, seed);
  }
  void reseed(std::uint64_t seed) override { runner_->reseed(seed); }
  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override {
    w.put(std::string(prefix) + "gradient_chunks", static_cast<std::int64_t>(learner_->config().gradient_chunks));
    remarl::save_learner(w, std::string(prefix) + "learner/", *learner_);
    runner_->save(w, std::string(prefix) + "runner/", with_buffer_);
  }
  void load(const remarl::CheckpointReader& r, std::string_view prefix) override {
    // A checkpoint without the key was written before the TD step had chunks: that run's
    // config.json holds the PPO family's gradient_chunks (4), which its one-pass steps ignored.
    // It continues with the one-pass step it was trained with (gradient_chunks 1), bit for bit.
    if (!r.has(std::string(prefix) + "gradient_chunks") && learner_->config().gradient_chunks != 1) {
      REMARL_CHECK(comm_ == nullptr, "remarl-train: this ", remarl::mixing_name(learner_->config().mixing),
                   " run was checkpointed before the value-based step had gradient chunks; it continues with its "
                   "one-pass step, which one rank computes: resume it without mpirun (or with -np 1)");
      remarl::ValueBasedConfig c = learner_->config();
      c.gradient_chunks = 1;
      make_learner(c);
    }
    remarl::load_learner(r, std::string(prefix) + "learner/", *learner_);
    runner_->load(r, std::string(prefix) + "runner/", with_buffer_);
  }
  /// The episode buffer at full capacity, when checkpointed (EpisodeSpec::bytes_per_episode each).
  [[nodiscard]] remarl::CheckpointGrowth checkpoint_growth() const override {
    const remarl::EpisodeSpec& b = runner_->buffer().spec();
    return {with_buffer_ ? static_cast<double>(b.capacity) * static_cast<double>(b.bytes_per_episode()) : 0.0,
            "buffer_episodes"};
  }
  void check_loaded(std::int64_t updates, std::int64_t env_steps) const override {
    (void)updates;
    REMARL_CHECK(runner_->env_steps() == env_steps, "remarl-train: checkpoint entry 'session/runner/env_steps' is ",
                 runner_->env_steps(), ", expected the checkpoint's ", env_steps, " env steps");
  }

 private:
  void make_learner(const remarl::ValueBasedConfig& c) {
    learner_ = std::make_unique<remarl::ValueBasedLearner>(c);
    if (comm_ == nullptr) return;
    REMARL_CHECK(c.gradient_chunks % comm_->size() == 0, "remarl-train: gradient_chunks = ", c.gradient_chunks,
                 " over ", comm_->size(), " ranks, expected the rank count to divide gradient_chunks (",
                 remarl::mixing_name(c.mixing), ": at most batch_episodes = ", c.batch_size, " chunks)");
    learner_->set_communicator(comm_);
  }

  remarl::ThreadPool pool_;
  std::string map_;
  remarl::Communicator* comm_ = nullptr;  // null: one process
  remarl::SingleProcessCommunicator single_;
  std::unique_ptr<Smax> env_, eval_env_;
  std::unique_ptr<TrainSmax> train_env_;
  std::unique_ptr<remarl::ValueBasedLearner> learner_;
  std::unique_ptr<remarl::EpisodeRunner<TrainSmax>> runner_;
  std::int64_t rollout_ = 128;
  bool with_buffer_ = true;
};

std::vector<SettingSpec> value_based_settings() {
  const std::string g = "value-based";
  return {
      make_spec("rollout_length", Kind::kInt, std::int64_t{128}, "env steps per copy per update", {}, 1, 1e6, g),
      make_spec("hidden", Kind::kInt, std::int64_t{128}, "units per hidden layer (actor and critic)", {}, 1, 4096, g),
      make_spec("epochs", Kind::kInt, std::int64_t{2}, "PPO epochs per update (per level)", {}, 1, 100, g),
      make_spec("buffer_episodes", Kind::kInt, std::int64_t{5000}, "value-based: episode buffer capacity (episodes)",
                {}, 1, 1e7, g),
      make_spec("batch_episodes", Kind::kInt, std::int64_t{32}, "value-based: episodes per gradient step", {}, 1, 1e5,
                g),
      make_spec("target_update_interval", Kind::kInt, std::int64_t{10},
                "value-based: hard target-network copy every this many updates", {}, 1, 1e9, g),
      make_spec("reward_scale", Kind::kFloat, 10.0, "value-based: TD targets use reward_scale * r (SMAC's scale)", {},
                -1e9, 1e9, g),
      make_spec("double_q", Kind::kChoice, std::string("false"),
                "value-based: targets take the online network's masked argmax (double Q-learning)", {"true", "false"},
                -1, 1, g),
      make_spec("epsilon_decay_fraction", Kind::kFloat, 0.1,
                "value-based: epsilon decays linearly over this fraction of --steps", {}, 0, 1, g),
      make_spec("ql_learning_starts", Kind::kInt, std::int64_t{-1},
                "value-based: env steps before learning (-1: when epsilon has decayed, paper 5.1)", {}, -1, 1e12, g),
      make_spec("lr", Kind::kFloat, 4e-3, "actor learning rate (Adam)", {}, 0, 1, g),
      make_spec("gamma", Kind::kFloat, 0.99, "discount", {}, 0, 1, g),
      make_spec("max_grad_norm", Kind::kFloat, 0.5, "global gradient-norm clip per network", {}, 1e-9, 1e9, g),
      make_spec("adam_eps", Kind::kFloat, 0.01, "Adam's eps (FACMAC: 0.01)", {}, 1e-12, 1, g),
      make_spec("agent_id", Kind::kChoice, std::string("false"), "a shared actor also sees the agent-id one-hot",
                {"true", "false"}, -1, 1, g),
      make_spec("epsilon_start", Kind::kFloat, 0.5, "discrete actions: epsilon-mixed softmax sampling, start epsilon",
                {}, 0, 1, g),
      make_spec("epsilon_end", Kind::kFloat, 0.05, "discrete actions: final epsilon", {}, 0, 1, g),
      make_spec("mixer_embed", Kind::kInt, std::int64_t{64}, "QMIX / VDN-S embedding width", {}, 1, 4096, g),
      make_spec("checkpoint_buffer", Kind::kChoice, std::string("true"),
                "store the replay buffer in checkpoints (false: smaller files, a resume refills an empty buffer)",
                {"true", "false"}, -1, 1, g),
      make_spec("mixer_hidden", Kind::kInt, std::int64_t{256}, "QMIX: hypernetwork hidden width", {}, 1, 65536, g),
      make_spec("mixer_init_scale", Kind::kFloat, 1e-3, "QMIX: orthogonal gain of the hypernetworks' kernels", {},
                1e-12, 100, g),
  };
}

/// Shared settings whose value-based default differs (paper §5.1, JaxMARL's ql_rnn_smax.yaml).
std::vector<std::pair<std::string, Value>> value_based_defaults() {
  return {{"lr", 5e-5},
          {"num_envs", std::int64_t{16}},
          {"hidden", std::int64_t{512}},
          {"epochs", std::int64_t{8}},
          {"max_grad_norm", 10.0},
          {"gamma", 0.99},
          {"rollout_length", std::int64_t{128}},
          {"epsilon_start", 1.0},
          {"epsilon_end", 0.05},
          {"agent_id", std::string("true")},
          {"adam_eps", 1e-8},
          {"mixer_embed", std::int64_t{64}},
          {"gradient_chunks", std::int64_t{1}},  // the one-pass step; data-parallel runs give P or more
          {"checkpoint_buffer", std::string("true")}};
}

struct Registrar {
  Registrar() {
    Registry& reg = Registry::global();
    const auto add = [&](const char* name, const char* what, remarl::ValueMixing m) {
      AlgorithmInfo a{name, what, 1, 1, 1, value_based_settings(), {}};
      a.defaults = value_based_defaults();
      a.data_parallel = true;  // replicated episode buffer, gradient chunks over the ranks (docs/distributed.md)
      reg.add_algorithm(std::move(a));
      reg.add_factory(name, "smax", [m](const SessionRequest& r) -> std::unique_ptr<remarl::TrainingSession> {
        return std::make_unique<ValueBasedSmaxSession>(r.settings, r.task, r.seed, r.threads, m, r.comm);
      });
    };
    reg.add_family(SmaxEnvFactory::family());
    add("iql", "IQL: independent recurrent Q-learners, shared parameters (paper 5.1 baseline)", remarl::ValueMixing::kIql);
    add("vdn", "VDN: Q_tot = sum of recurrent agent Qs (paper 5.1 baseline)", remarl::ValueMixing::kVdn);
    add("qmix", "QMIX: monotonic hypernetwork mixer over recurrent agent Qs (paper 5.1 baseline)",
        remarl::ValueMixing::kQmix);
  }
};
const Registrar registrar;

}  // namespace
}  // namespace remarl_train
