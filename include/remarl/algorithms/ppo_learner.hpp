// remarl/algorithms/ppo_learner.hpp — PpoLearner and PpoConfig: the learner behind MAPPO, IPPO, ReMAPPO (§4.1).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_LEARNER_HPP
#define REMARL_ALGORITHMS_PPO_LEARNER_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/algorithms/chunked_gradient.hpp"
#include "remarl/algorithms/minibatch_layout.hpp"
#include "remarl/algorithms/multi_agent_actor.hpp"
#include "remarl/algorithms/value_critic.hpp"
#include "remarl/buffers/rollout.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/dense_gru_dense.hpp"
#include "remarl/nn/gaussian.hpp"
#include "remarl/nn/linear_schedule.hpp"
#include "remarl/nn/flops.hpp"
#include "remarl/nn/mlp.hpp"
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

namespace detail {
/// (r − 1) − log r for r = e^x, i.e. expm1(x) − x: the per-sample term of approx_kl. For
/// |x| <= 1/4 (nearly every sample) its Taylor series to x^9, whose remainder is below
/// |x|^10 / 10! <= 3e-13 (a relative 1e-11 of the result), in a few FMAs; std::expm1 beyond.
/// The libm call per sample was 1 % of a PPO update.
[[nodiscard]] inline double expm1_minus_x(double x) noexcept {
  if (!(std::abs(x) <= 0.25)) return std::expm1(x) - x;  // also NaN
  double p = 1.0 / 362880.0;
  p = p * x + 1.0 / 40320.0;
  p = p * x + 1.0 / 5040.0;
  p = p * x + 1.0 / 720.0;
  p = p * x + 1.0 / 120.0;
  p = p * x + 1.0 / 24.0;
  p = p * x + 1.0 / 6.0;
  p = p * x + 0.5;
  return x * x * p;
}
}  // namespace detail

/// What ReMAPPO's PPO clip acts on at levels k >= 2 (PpoConfig::ratio_clip).
enum class RatioClip {
  kJoint,         ///< the joint ratio r'_i = ρ_i · Π_{j≠i} π^(k−1)_j/π_j (paper eq. 8)
  kSelfWeighted,  ///< the self ratio ρ_i, times the truncated non-self weight (our variant)
};

/// Settings of PpoLearner. Defaults are the paper's on-policy settings (section 5.1): Adam with
/// lr 4e-3 annealed linearly to 0, hidden 128 ReLU (two layers), 2 minibatches, 2 epochs, max
/// grad norm 0.5, GAE λ 0.95, clip 0.2, value coefficient 0.5, no entropy bonus, γ 0.99,
/// 64 envs x 128 steps. Build with designated initializers:
/// `PpoConfig{.num_agents = 3, .obs_dim = 32, .state_dim = 64, .n_actions = 9}`.
struct PpoConfig {
  // ---- problem (no defaults that could be right: set them from the environment) ----
  Index num_agents = 1;   ///< N agents per copy
  Index obs_dim = 1;      ///< rows of an agent's observation
  Index state_dim = 1;    ///< rows of the global state (the MAPPO critic's input)
  Index n_actions = 0;    ///< discrete actions (masked categorical); 0 for continuous
  Index action_dim = 0;   ///< continuous action size (diagonal Gaussian); 0 for discrete
  // ---- data ----
  Index num_envs = 64;    ///< copies per rollout
  Index num_steps = 128;  ///< steps per copy per iteration
  // ---- architecture ----
  std::vector<Index> hidden = {128, 128};  ///< hidden layer sizes of actor and critic (ReLU)
  bool share_actor = true;  ///< one actor on [o_i ; one-hot i] for all agents, or one per agent
  CriticInput critic_input = CriticInput::kState;  ///< kState: MAPPO; kObservation: IPPO
  double init_log_std = 0.0;  ///< initial state-independent log σ (continuous actions)
  /// Recurrent actor (RecurrentPpoLearner only; docs/algorithms/remappo.md#recurrent): H of its
  /// Dense(H)-ReLU → GRU(H) → Dense(H)-ReLU → logits layout (JaxMARL's GRU_HIDDEN_DIM, 128).
  Index gru_hidden = 128;
  /// Recurrent actor: L, steps per training sequence (must divide num_steps; 0 = num_steps, the
  /// whole rollout as JaxMARL trains). Minibatches hold whole sequences: E · num_steps / L of
  /// them per epoch, num_minibatches must divide that count.
  Index sequence_length = 0;
  // ---- optimisation ----
  double lr = 4e-3;          ///< actor learning rate (Adam)
  double critic_lr = 4e-3;   ///< critic learning rate (its own Adam)
  bool anneal_lr = true;     ///< lr · (1 − iteration / total_iterations), to 0 at the end
  std::int64_t total_iterations = 1220;  ///< 1e7 env steps / (64 · 128), paper §5.1
  double adam_eps = 1e-5;    ///< Adam ε (as JaxMARL / CleanRL PPO)
  int num_epochs = 2;        ///< passes over the batch per update
  int num_minibatches = 2;   ///< minibatches per epoch; must divide num_envs · num_steps
  double clip_eps = 0.2;     ///< PPO clip ε on the (joint) ratio, eq. 5 / 8
  /// What the clip acts on at levels k >= 2: the joint ratio (kJoint, the paper's eq. 8, the
  /// default) or the self ratio, with the non-self factor as a weight truncated to
  /// [1 − factor_clip, 1 + factor_clip] (kSelfWeighted, our variant; docs/algorithms/remappo.md#self-clip).
  RatioClip ratio_clip = RatioClip::kJoint;
  double factor_clip = 0.2;  ///< δ of kSelfWeighted (>= 0; 0 gives MAPPO's update at every level)
  double value_clip_eps = 0.2;  ///< MAPPO's value clip; 0 disables it
  /// MAPPO's ValueNorm (Yu et al. 2022, §4 "value normalisation"): the critic learns returns
  /// standardised by running statistics, and `values()` returns them de-standardised. The
  /// statistics are a debiased exponential moving average over iterations (value_norm_beta).
  bool value_norm = false;
  double value_norm_beta = 0.99999;  ///< EMA factor per iteration (MAPPO's default; ~ a running mean)
  double vf_coef = 0.5;      ///< value-loss coefficient
  double ent_coef = 0.0;     ///< entropy bonus coefficient
  double max_grad_norm = 0.5;  ///< global grad-norm clip, per network (actor; critic)
  double gamma = 0.99;       ///< discount
  double gae_lambda = 0.95;  ///< GAE λ
  // ---- execution ----
  int gradient_chunks = 4;   ///< fixed column chunks per minibatch (results never depend on threads)
  int num_threads = 1;       ///< threads for the chunked gradients (1 = the calling thread only)
  std::uint64_t seed = 0;    ///< initialisation and minibatch shuffling

  /// The rollout this config trains on: its problem and data sizes, and the critic's value
  /// columns. These fields are validated by RolloutSpec::validate (one set of checks).
  [[nodiscard]] RolloutSpec rollout_spec() const {
    return {.num_steps = num_steps, .num_envs = num_envs, .num_agents = num_agents, .obs_dim = obs_dim,
            .state_dim = state_dim, .n_actions = n_actions, .action_dim = action_dim,
            .per_agent_values = critic_input == CriticInput::kObservation};
  }

  /// Throws remarl::Error naming the first invalid setting, its value and what is expected.
  void validate() const {
    constexpr const char* w = "remarl::PpoConfig: ";
    rollout_spec().validate("remarl::PpoConfig");
    REMARL_CHECK(n_actions != 1, w, "n_actions is 1, expected >= 2 (a single action leaves nothing to learn)");
    REMARL_CHECK(!hidden.empty(), w, "hidden is empty, expected at least one hidden layer size");
    for (std::size_t l = 0; l < hidden.size(); ++l)
      REMARL_CHECK(hidden[l] >= 1, w, "hidden[", l, "] is ", hidden[l], ", expected >= 1");
    REMARL_CHECK(gru_hidden >= 1, w, "gru_hidden is ", gru_hidden, ", expected >= 1");
    REMARL_CHECK(sequence_length >= 0 && sequence_length <= num_steps &&
                     (sequence_length == 0 || num_steps % sequence_length == 0),
                 w, "sequence_length is ", sequence_length, " for num_steps ", num_steps,
                 ", expected 0 (the whole rollout) or a divisor of num_steps");
    REMARL_CHECK(std::isfinite(init_log_std), w, "init_log_std is ", init_log_std, ", expected finite");
    REMARL_CHECK(std::isfinite(lr) && lr >= 0, w, "lr is ", lr, ", expected a finite value >= 0");
    REMARL_CHECK(std::isfinite(critic_lr) && critic_lr >= 0, w, "critic_lr is ", critic_lr,
                 ", expected a finite value >= 0");
    REMARL_CHECK(total_iterations >= 1, w, "total_iterations is ", total_iterations,
                 ", expected >= 1 (the learning rate anneals to 0 over it)");
    REMARL_CHECK(std::isfinite(adam_eps) && adam_eps > 0, w, "adam_eps is ", adam_eps, ", expected > 0");
    REMARL_CHECK(num_epochs >= 1, w, "num_epochs is ", num_epochs, ", expected >= 1");
    REMARL_CHECK(num_minibatches >= 1, w, "num_minibatches is ", num_minibatches, ", expected >= 1");
    REMARL_CHECK((num_envs * num_steps) % num_minibatches == 0, w, "num_minibatches (", num_minibatches,
                 ") does not divide the batch of num_envs * num_steps = ", num_envs * num_steps,
                 " samples. Choose a divisor so every minibatch has the same size");
    REMARL_CHECK(std::isfinite(clip_eps) && clip_eps > 0, w, "clip_eps is ", clip_eps, ", expected > 0");
    REMARL_CHECK(std::isfinite(factor_clip) && factor_clip >= 0, w, "factor_clip is ", factor_clip,
                 ", expected a finite value >= 0");
    REMARL_CHECK(std::isfinite(value_clip_eps) && value_clip_eps >= 0, w, "value_clip_eps is ", value_clip_eps,
                 ", expected >= 0 (0 disables value clipping)");
    REMARL_CHECK(value_norm_beta > 0 && value_norm_beta < 1, w, "value_norm_beta is ", value_norm_beta,
                 ", expected in (0, 1)");
    REMARL_CHECK(std::isfinite(vf_coef) && vf_coef >= 0, w, "vf_coef is ", vf_coef, ", expected >= 0");
    REMARL_CHECK(std::isfinite(ent_coef) && ent_coef >= 0, w, "ent_coef is ", ent_coef, ", expected >= 0");
    REMARL_CHECK(std::isfinite(max_grad_norm) && max_grad_norm > 0, w, "max_grad_norm is ", max_grad_norm,
                 ", expected > 0");
    REMARL_CHECK(gamma >= 0 && gamma <= 1, w, "gamma is ", gamma, ", expected in [0, 1]");
    REMARL_CHECK(gae_lambda >= 0 && gae_lambda <= 1, w, "gae_lambda is ", gae_lambda, ", expected in [0, 1]");
    REMARL_CHECK(gradient_chunks >= 1 && gradient_chunks <= num_envs * num_steps / num_minibatches, w,
                 "gradient_chunks is ", gradient_chunks, ", expected in [1, samples per minibatch = ",
                 num_envs * num_steps / num_minibatches, "]");
    REMARL_CHECK(num_threads >= 1, w, "num_threads is ", num_threads, ", expected >= 1");
  }
};

/// What one level's actor update did (averages over all minibatch steps).
struct PpoStats {
  double policy_loss = 0.0;     ///< mean clipped-surrogate loss (eq. 5 / 8, as a loss)
  double entropy = 0.0;         ///< mean policy entropy
  double approx_kl = 0.0;       ///< mean (r − 1) − log r of the self ratio
  double clip_fraction = 0.0;   ///< fraction of live columns with |r − 1| > ε, r the ratio the clip acts on (joint r' by default)
  double grad_norm = 0.0;       ///< mean pre-clip actor gradient norm
  double max_abs_log_factor = 0.0;  ///< max |log Π_{j≠i} π^(k−1)_j/π_j| over finite entries (0 at level 1)
  /// Fraction of live columns where the min of eq. 5 / 8 took the clipped branch (the sample gave
  /// no gradient): r' > 1+ε with A > 0, or r' < 1−ε with A < 0. Averaged like clip_fraction.
  double no_grad_fraction = 0.0;
  /// Non-finite values met: entries of the non-self log factor (each live column once per level)
  /// plus joint log-ratios log π' − log π + log factor (each live column once per epoch).
  std::int64_t nonfinite = 0;
  /// Joint log-ratios beyond ±ImportanceRatio::kMaxLogRatio (clamped before the exp), counted
  /// like the log-ratios in `nonfinite`.
  std::int64_t clamped_log_ratios = 0;
  bool finite = true;           ///< false when a loss or gradient was not finite (divergence)
};

/// What `begin_update()` prepared for this iteration (reaches Recursion's `report.begin_stats`).
struct PpoBatchStats {
  Index live_columns = 0;         ///< live agent columns of the batch (the actor loss's samples)
  Index critic_columns = 0;       ///< live value columns (the critic loss's samples)
  double value_norm_mu = 0.0;     ///< ValueNorm's μ after this batch (0 when value_norm is off)
  double value_norm_sigma = 1.0;  ///< ValueNorm's σ after this batch (1 when value_norm is off)
};

/// What the once-per-iteration critic update did.
struct PpoCriticStats {
  double value_loss = 0.0;  ///< mean (clipped) value loss, before vf_coef (in standardised units with value_norm)
  double grad_norm = 0.0;   ///< mean pre-clip critic gradient norm
  bool finite = true;
};

/// PPO learner for N agents (MAPPO with a centralised V(s), IPPO with V(o_i)), satisfying
/// remarl::Learner so that `Recursion<K, PpoLearner>` is ReMAPPO (algorithms/re.hpp).
///
/// A composition of the toolkit's pieces: the agents' actors (MultiAgentActor, shared or per
/// agent), the value critic and ValueNorm (value_critic.hpp), the epochs' minibatch layout
/// (MinibatchLayout) and the deterministic chunked gradient step (ChunkedGradient), once for the
/// actor and once for the critic. What is PPO's own lives here: GAE, the gather of the batch into
/// the layout, the clipped surrogate with ImportanceRatio's joint ratio, and the clipped value loss.
///
/// **Data.** `set_batch(buffer)` hands it one iteration of on-policy data (collected with the
/// current actor by OnPolicyRunner; the learner is a DiscreteRolloutPolicy /
/// ContinuousRolloutPolicy). `begin_update()` then computes GAE once with the old critic's
/// stored values, draws the epochs' minibatch permutations, and lays the batch out in
/// minibatch order (once per iteration; all levels reuse it).
///
/// **One level = `update(respond_to, level)`.** Every agent i takes num_epochs × num_minibatches
/// Adam steps on the clipped surrogate of eq. 8, with ImportanceRatio's joint ratio
/// r'_i = π'_i/π_i · Π_{j≠i} π^(k−1)_j/π_j, where π^(k−1) is the actor `respond_to` (one forward
/// pass over the batch per level, held constant). At level 1 the others play the policy that
/// collected the data, π^(0) = π, so the factor is exactly 1: no forward pass is made and the loss
/// is MAPPO's eq. 5 bit for bit (`respond_to` is not read). Entropy bonus, per-minibatch
/// advantage normalisation, global grad-norm clip, linear lr annealing as configured.
///
/// **Critic.** Trained once per iteration in `end_update()` (after the last level), on the same
/// minibatches, with MAPPO's clipped value loss and its own Adam. This is the only asymmetry
/// between levels; since the actor's loss does not depend on the critic's parameters (the
/// advantages are computed before any step), training it after the actor epochs gives exactly
/// the parameters of the interleaved actor/critic minibatch loop of plain MAPPO.
///
/// **State** (what a level restores) = actor parameters + actor Adam moments + iteration counter
/// + shuffle RNG; **Policies** = the actor's flat parameter vector (all agents' actors when not
/// shared; the Gaussian's log σ at the end for continuous actions). The whole learner (State plus
/// the critic, its Adam, its counter and the ValueNorm statistics) saves and loads with
/// `save(writer, prefix)` / `load(reader, prefix)` (train/checkpoint.hpp: `save_learner`).
///
/// **Threads.** Each minibatch is split into `gradient_chunks` column chunks (a number fixed by
/// the config, never by the thread count); each chunk's gradient goes to its own buffer
/// (parallel over a ThreadPool) and the buffers are summed in chunk order. Results are
/// therefore bit-identical for any `num_threads`.
///
/// **Allocation.** All workspaces are sized by the constructor and `set_batch`; `update()` and
/// `end_update()` allocate nothing (as long as the networks' forward / backward do not).
///
/// **Networks.** `PpoLearner` is `BasicPpoLearner<nn::Mlp>`: actor and critic MLPs built from
/// `config.hidden`. Any remarl::Network (concepts/network.hpp) can take their place:
/// `BasicPpoLearner<MyNet>(config, actor_net, critic_net)`, with the actor network mapping
/// obs_dim (+ N for the shared actor's one-hot) to n_actions or action_dim and the critic network
/// mapping state_dim (V(s)) or obs_dim + N (V(o_i)) to 1 (docs/algorithms/remappo.md#networks).
///
/// **Recurrent actors** (docs/algorithms/remappo.md#recurrent). ActorNet may be a
/// SequenceNetwork (concepts/sequence_network.hpp): `RecurrentPpoLearner` =
/// `BasicPpoLearner<nn::DenseGruDense, nn::Mlp>`, JaxMARL's Dense(H)-ReLU → GRU(H) →
/// Dense(H)-ReLU → logits actor (H = PpoConfig::gru_hidden) with the feed-forward MLP critic.
/// Its rollout stores the actors' hidden state at the start of every sequence of
/// L = sequence_length steps (RolloutSpec::hidden_size; OnPolicyRunner owns the state in
/// flight); each epoch shuffles whole sequences (copy e, sequence q, all N agents) into the
/// minibatches, and the surrogate's log π' and a level k >= 2's log π^(k−1) are recomputed by
/// running the actor over each sequence from its stored state, with the GRU's reset mask at the
/// episode starts inside it; the gradient is backpropagation through the whole sequence. The
/// critic stays feed-forward on the usual sample minibatches. Discrete actions only.
///
/// @tparam ActorNet  each agent's policy network (a Network, or a SequenceNetwork for a recurrent actor)
/// @tparam CriticNet the value network (defaults to ActorNet)
template <class ActorNet = nn::Mlp, Network CriticNet = ActorNet>
  requires(Network<ActorNet> || SequenceNetwork<ActorNet>)
class BasicPpoLearner {
 public:
  /// True for a recurrent (SequenceNetwork) actor.
  static constexpr bool kRecurrent = SequenceNetwork<ActorNet>;
  using Policies = Vector;
  /// The snapshot Recursion restores before each level.
  struct State {
    Vector actor;
    nn::Adam::State adam;
    std::int64_t iteration = 0;
    Rng::State rng{};
    std::uint64_t rng_seed = 0;
  };

  // Capability flags (BenchMARL-style), for runners that dispatch on them.
  static constexpr bool kOnPolicy = true;           ///< trains on fresh rollouts (RolloutBuffer)
  static constexpr bool kDiscreteActions = true;    ///< masked categorical (n_actions > 0)
  static constexpr bool kContinuousActions = true;  ///< diagonal Gaussian (action_dim > 0)

  /// The actor pieces this learner is built from (their networks are ActorNet / CriticNet).
  using Actor = BasicMultiAgentActor<ActorNet>;
  using Critic = BasicValueCritic<CriticNet>;

  /// Actor and critic networks built from `config.hidden` (networks constructible from their
  /// layer sizes, as nn::Mlp is).
  explicit BasicPpoLearner(const PpoConfig& config)
    requires(std::constructible_from<ActorNet, std::vector<Index>> &&
             std::constructible_from<CriticNet, std::vector<Index>>)
      : BasicPpoLearner(FromPieces{}, config, [&] { return Actor(actor_spec(config)); },
                        [&] { return Critic(critic_spec(config)); }) {}

  /// The recurrent actor (nn::DenseGruDense::ppo_actor, H = config.gru_hidden) and the critic
  /// MLP built from `config.hidden`.
  explicit BasicPpoLearner(const PpoConfig& config)
    requires(std::same_as<ActorNet, nn::DenseGruDense> && std::constructible_from<CriticNet, std::vector<Index>>)
      : BasicPpoLearner(FromPieces{}, config,
                        [&] {
                          const Index in = config.obs_dim + (config.share_actor ? config.num_agents : 0);
                          const Index out = config.n_actions > 0 ? config.n_actions : config.action_dim;
                          return Actor(actor_spec(config), nn::DenseGruDense::ppo_actor(in, config.gru_hidden, out));
                        },
                        [&] { return Critic(critic_spec(config)); }) {}

  /// User-supplied networks (`config.hidden` is not read). Their sizes are checked against the
  /// config (remarl::Error naming the expected sizes).
  BasicPpoLearner(const PpoConfig& config, ActorNet actor_net, CriticNet critic_net)
      : BasicPpoLearner(FromPieces{}, config, [&] { return Actor(actor_spec(config), std::move(actor_net)); },
                        [&] { return Critic(critic_spec(config), std::move(critic_net)); }) {}

  BasicPpoLearner(BasicPpoLearner&&) = default;
  BasicPpoLearner& operator=(BasicPpoLearner&&) = default;

  [[nodiscard]] const PpoConfig& config() const noexcept { return cfg_; }
  /// The buffer layout this learner trains on (RolloutBuffer(learner.rollout_spec())).
  /// For a recurrent actor with its hidden size and sequence length (the hidden states to store).
  [[nodiscard]] RolloutSpec rollout_spec() const {
    RolloutSpec s = cfg_.rollout_spec();
    if constexpr (kRecurrent) {
      s.hidden_size = actor_.network().hidden_size();
      s.sequence_length = seq_len_;
    }
    return s;
  }
  /// Rows of the recurrent actor's hidden state (0 for a feed-forward actor).
  [[nodiscard]] Index hidden_size() const noexcept {
    if constexpr (kRecurrent) {
      return actor_.network().hidden_size();
    } else {
      return 0;
    }
  }
  /// L, steps per training sequence of a recurrent actor (0 for a feed-forward actor).
  [[nodiscard]] Index sequence_length() const noexcept { return seq_len_; }

  // ---- Learner contract ------------------------------------------------------------------

  /// Snapshot: actor parameters, actor Adam state, iteration counter, shuffle RNG.
  [[nodiscard]] const State& state() const {
    save_state(snapshot_);
    return snapshot_;
  }
  /// The snapshot written into `out` (same-size vectors: copied into its existing storage), so
  /// that Recursion's level-0 snapshot costs one copy of θ and the moments, not two.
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
  /// The actor's flat parameters (what the other agents respond to).
  [[nodiscard]] const Policies& policies() const noexcept { return theta_; }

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

  /// Recursion level `level` (>= 1): the actor's epochs × minibatches against `respond_to`,
  /// the level-(k−1) actor (see the class comment; at level 1 the factor is exactly 1).
  /// @throws remarl::Error without data, when `level < 1` or `respond_to` has the wrong size.
  PpoStats update(const Policies& respond_to, int level) {
    REMARL_CHECK(batch_ != nullptr, "remarl::PpoLearner::update: no data. Call set_batch(buffer) first");
    REMARL_CHECK(level >= 1, "remarl::PpoLearner::update: level is ", level,
                 ", expected >= 1 (1 = plain MAPPO, k >= 2 responds to the level-(k-1) actor)");
    check_shape(respond_to, theta_.size(), 1, "remarl::PpoLearner::update", "respond_to",
                "the actor's parameter count");
    if (!prepared_) prepare();
    PpoStats stats;
    // Non-self factor Π_{j≠i} π^(k−1)_j / π_j, once per level (eq. 7-8). At level 1 π^(0) = π.
    factor_is_one_ = (level == 1);
    if (!factor_is_one_) stats.max_abs_log_factor = compute_log_factor(respond_to, stats.nonfinite);
    const auto lr = static_cast<Scalar>(schedule(cfg_.lr, iteration_));
    run_actor_epochs(stats, live_columns_, [&](int ep, int mb) {
      return actor_step_.step(
          pool_.get(), [&](Index c, Vector& g) { actor_chunk(ep, mb, c, g); }, theta_, adam_, lr, cfg_.max_grad_norm);
    });
    ++iteration_;
    return stats;
  }

  /// Once per iteration, after the last level: the critic's epochs × minibatches.
  PpoCriticStats end_update() {
    REMARL_CHECK(batch_ != nullptr && prepared_, "remarl::PpoLearner::end_update: no prepared batch. Call "
                 "set_batch(buffer) and begin_update() (Recursion::update does) first");
    PpoCriticStats stats;
    const auto lr = static_cast<Scalar>(schedule(cfg_.critic_lr, critic_iteration_));
    critic_step_.run_epochs(
        pool_.get(), cfg_.num_epochs, cfg_.num_minibatches,
        [&](int ep, int mb, Index c, Vector& g) { critic_chunk(ep, mb, c, g); }, critic_theta_, critic_adam_, lr,
        cfg_.max_grad_norm, [&](double norm) {
          critic_step_.share(chunk_stats_);
          stats.finite &= std::isfinite(norm);
          stats.grad_norm += norm;
          for (const ChunkStats& cs : chunk_stats_) stats.value_loss += cs.loss;
        });
    const double steps = static_cast<double>(cfg_.num_epochs) * cfg_.num_minibatches;
    stats.grad_norm /= steps;
    stats.value_loss /= std::max<double>(1.0, static_cast<double>(critic_live_) * cfg_.num_epochs);
    stats.finite &= std::isfinite(stats.value_loss);
    ++critic_iteration_;
    prepared_ = false;
    return stats;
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

  // ---- Whole state (checkpoints) ----------------------------------------------------------

  /// Writes everything the learner's future updates depend on under `prefix`: the actor, its
  /// Adam moments and step, the iteration counter, the shuffle RNG, the critic, its Adam moments
  /// and step, the critic's update counter and (with value_norm) the ValueNorm statistics.
  /// `Writer` is duck-typed: `put(key, Vector)`, `put(key, std::int64_t)`, `put(key, double)`,
  /// `put(key, const Rng&)` — train/checkpoint.hpp's CheckpointWriter (use `save_learner`).
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    const std::string p(prefix);
    nn::put_adam_network(w, p + "actor", theta_, adam_.state());
    w.put(p + "iteration", iteration_);
    w.put(p + "shuffle_rng", rng_);
    nn::put_adam_network(w, p + "critic", critic_theta_, critic_adam_.state());
    w.put(p + "critic_iteration", critic_iteration_);
    if (cfg_.value_norm) {
      const ValueNormStats& vn = value_norm_.stats();
      w.put(p + "value_norm_mean", vn.mean);
      w.put(p + "value_norm_mean_sq", vn.mean_sq);
      w.put(p + "value_norm_debias", vn.debias);
    }
  }

  /// Reads what `save` wrote under `prefix` (shapes are checked against this learner's config:
  /// load into a learner built with the same PpoConfig). `Reader` is duck-typed:
  /// `get(key, Vector&, rows, cols)`, `get<T>(key)`, `get_rng(key)` (train/checkpoint.hpp's
  /// CheckpointReader; use `load_learner`).
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    const std::string p(prefix);
    State st = state();
    nn::get_adam_network(r, p + "actor", st.actor, st.adam);
    st.iteration = r.template get<std::int64_t>(p + "iteration");
    const Rng rng = r.get_rng(p + "shuffle_rng");
    st.rng = rng.state();
    st.rng_seed = rng.seed();
    Vector critic = critic_theta_;
    nn::Adam::State cs = critic_adam_.state();
    nn::get_adam_network(r, p + "critic", critic, cs);
    const auto critic_iteration = r.template get<std::int64_t>(p + "critic_iteration");
    ValueNormStats vn = value_norm_.stats();
    if (cfg_.value_norm)
      vn = {.mean = r.template get<double>(p + "value_norm_mean"),
            .mean_sq = r.template get<double>(p + "value_norm_mean_sq"),
            .debias = r.template get<double>(p + "value_norm_debias")};
    check_loaded(p, st, cs, critic_iteration, vn);
    // Everything was read and checked: only now change the learner.
    set_critic_iteration(critic_iteration);
    set_value_norm_stats(vn);
    restore(st);
    critic_theta_ = critic;
    critic_adam_.restore(cs);
  }

  // ---- Rollout policy (train/rollout_policy.hpp) -------------------------------------------

  /// True for IPPO's V(o_i) (one value per agent column), false for MAPPO's V(s).
  [[nodiscard]] bool per_agent_values() const noexcept { return cfg_.critic_input == CriticInput::kObservation; }

  /// The critic's values of a batch: `state` (state_dim × E) for V(s), or `obs` (obs_dim × E·N).
  void values(const Matrix& obs, const Matrix& state, Vector& out) {
    critic_.values(critic_theta_, obs, state, out);
    value_norm_.denormalize(out);  // the critic predicts standardised returns
  }

  /// Samples discrete actions for a batch of agent columns (obs_dim × E·N), with their log-probs.
  void act(const Matrix& obs, const FlagMatrix& masks, Rng& rng, VectorI& actions, Vector& log_probs) {
    REMARL_CHECK(discrete_, "remarl::PpoLearner::act: this learner has continuous actions; call "
                 "act(obs, rng, actions, log_probs)");
    if constexpr (kRecurrent) {
      (void)obs, (void)masks, (void)rng, (void)actions, (void)log_probs;
      REMARL_CHECK(false, "remarl::PpoLearner::act: the actor is recurrent; call act(obs, masks, rng, hidden, "
                   "actions, log_probs) with the agents' hidden state (OnPolicyRunner does, for a buffer built "
                   "with RolloutBuffer(learner.rollout_spec()))");
    } else {
      actor_.sample(theta_, obs, masks, rng, actions, log_probs);
    }
  }

  /// Recurrent actor: samples discrete actions from the agents' hidden state `hidden`
  /// (hidden_size() × columns, zero at an episode start), which advances one step.
  void act(const Matrix& obs, const FlagMatrix& masks, Rng& rng, Matrix& hidden, VectorI& actions,
           Vector& log_probs)
    requires kRecurrent
  {
    actor_.sample(theta_, obs, masks, hidden, rng, actions, log_probs);
  }

  /// Greedy discrete actions: the most probable available action. A recurrent actor keeps its
  /// own evaluation memory (zero after `reset_memory`, zeroed per copy by `observe_episode_ends`:
  /// the hooks evaluate_greedy / evaluate_episodes call), separate from the rollout's.
  void act_greedy(const Matrix& obs, const FlagMatrix& masks, VectorI& actions) {
    REMARL_CHECK(discrete_, "remarl::PpoLearner::act_greedy: this learner has continuous actions");
    if constexpr (kRecurrent) {
      if (eval_hidden_.rows() != hidden_size() || eval_hidden_.cols() != obs.cols())
        eval_hidden_.setZero(hidden_size(), obs.cols());
      actor_.greedy(theta_, obs, masks, eval_hidden_, actions);
    } else {
      actor_.greedy(theta_, obs, masks, actions);
    }
  }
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
    for (Index e = 0; e < terminated.size(); ++e)
      if (terminated(e) != 0 || truncated(e) != 0) eval_hidden_.middleCols(e * N_, N_).setZero();
  }

  /// Samples raw Gaussian actions (action_dim × E·N, before clipping to [-1, 1]) and log-probs.
  void act(const Matrix& obs, Rng& rng, Matrix& actions, Vector& log_probs) {
    REMARL_CHECK(!discrete_, "remarl::PpoLearner::act: this learner has discrete actions; pass the action masks");
    if constexpr (!kRecurrent) actor_.sample(theta_, obs, rng, actions, log_probs);
  }

  /// Greedy continuous actions: the Gaussian mean.
  void act_greedy(const Matrix& obs, Matrix& actions) {
    REMARL_CHECK(!discrete_, "remarl::PpoLearner::act_greedy: this learner has discrete actions; pass the masks");
    if constexpr (!kRecurrent) actor_.greedy(theta_, obs, actions);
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

  // ---- Access ---------------------------------------------------------------------------

  [[nodiscard]] const Actor& actor() const noexcept { return actor_; }
  [[nodiscard]] const Critic& critic() const noexcept { return critic_; }
  [[nodiscard]] const ActorNet& actor_network() const noexcept { return actor_.network(); }
  [[nodiscard]] const CriticNet& critic_network() const noexcept { return critic_.network(); }
  /// Actor parameters (writable, e.g. to load a checkpoint; Policies = this vector).
  [[nodiscard]] Vector& actor_parameters() noexcept { return theta_; }
  [[nodiscard]] const Vector& actor_parameters() const noexcept { return theta_; }
  [[nodiscard]] Vector& critic_parameters() noexcept { return critic_theta_; }
  [[nodiscard]] const Vector& critic_parameters() const noexcept { return critic_theta_; }
  [[nodiscard]] nn::Adam& critic_optimizer() noexcept { return critic_adam_; }
  [[nodiscard]] const nn::Adam& critic_optimizer() const noexcept { return critic_adam_; }
  /// Number of actor parameter blocks: 1 when shared, num_agents otherwise.
  [[nodiscard]] Index num_actor_networks() const noexcept { return actor_.num_networks(); }
  /// Iterations completed (actor updates; restored per level).
  [[nodiscard]] std::int64_t iteration() const noexcept { return iteration_; }
  /// Critic updates completed (one per `end_update`); drives the critic's lr annealing. Not part
  /// of `State` (a recursion level never touches the critic); `save` / `load` carry it, and
  /// `set_critic_iteration` sets it by hand.
  [[nodiscard]] std::int64_t critic_iteration() const noexcept { return critic_iteration_; }
  void set_critic_iteration(std::int64_t n) {
    REMARL_CHECK(n >= 0, "remarl::PpoLearner::set_critic_iteration: n = ", n, ", expected >= 0");
    critic_iteration_ = n;
  }
  /// The running return statistics of PpoConfig::value_norm (unused when it is off). Not part
  /// of `State` (levels never touch the critic); `save` / `load` carry them.
  [[nodiscard]] const ValueNormStats& value_norm_stats() const noexcept { return value_norm_.stats(); }
  void set_value_norm_stats(const ValueNormStats& s) {
    value_norm_.set_stats(s, "remarl::PpoLearner::set_value_norm_stats");
  }
  /// The minibatch layout of the current iteration (valid after begin_update).
  [[nodiscard]] const MinibatchLayout& layout() const noexcept { return layout_; }
  /// The sample permutation of epoch `ep` of the current iteration (valid after begin_update):
  /// minibatch mb holds samples perm[mb·M, (mb+1)·M), sample s = t·num_envs + e.
  [[nodiscard]] const std::vector<Index>& permutation(int ep) const { return layout_.permutation(ep); }
  /// The non-self log factor `log Π_{j≠i} π^(k−1)_j/π_j` the last level ≥ 2 used, per layout agent
  /// column of epoch `ep` (`layout().source(ep)[j]` is column j's buffer agent column; for a
  /// recurrent actor `actor_source(ep)[j]`). All zeros
  /// before the first level ≥ 2; level 1 does not touch it.
  [[nodiscard]] const Vector& log_factor(int ep) const { return log_factor_.at(static_cast<std::size_t>(ep)); }
  /// Recurrent actor: epoch ep's map from actor layout column to buffer agent column (valid
  /// after begin_update), and the sequence layout (a "sample" is a sequence, q·E + e).
  [[nodiscard]] const std::vector<Index>& actor_source(int ep) const
    requires kRecurrent
  {
    return seq_src_.at(static_cast<std::size_t>(ep));
  }
  [[nodiscard]] const MinibatchLayout& sequence_layout() const noexcept { return seq_layout_; }
  /// GAE advantages / returns of the current batch (value_columns × T; valid after begin_update).
  [[nodiscard]] const Matrix& advantages() const noexcept { return adv_; }
  [[nodiscard]] const Matrix& returns() const noexcept { return ret_; }

 protected:
  // The pieces below are protected, not private: HAPPO (algorithms/happo.hpp) is this learner
  // with a sequential per-agent actor update, and reuses them as they are.
  struct FromPieces {};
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
  // The config is validated before either piece is built (make_actor / make_critic build them).
  template <class MakeActor, class MakeCritic>
  BasicPpoLearner(FromPieces, const PpoConfig& config, MakeActor&& make_actor, MakeCritic&& make_critic)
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
    if constexpr (kRecurrent) {
      constexpr const char* w = "remarl::RecurrentPpoLearner: ";
      REMARL_CHECK(discrete_, w, "action_dim is ", cfg_.action_dim,
                   "; the recurrent actor supports discrete actions only (n_actions > 0). Use PpoLearner "
                   "(feed-forward) for continuous actions");
      seq_len_ = cfg_.sequence_length > 0 ? cfg_.sequence_length : cfg_.num_steps;
      const Index units = cfg_.num_envs * (cfg_.num_steps / seq_len_);
      REMARL_CHECK(units % cfg_.num_minibatches == 0, w, "num_minibatches (", cfg_.num_minibatches,
                   ") does not divide the ", units, " sequences of an iteration (num_envs ", cfg_.num_envs,
                   " x num_steps / sequence_length = ", cfg_.num_steps / seq_len_,
                   "); minibatches hold whole sequences, choose a divisor");
      REMARL_CHECK(cfg_.gradient_chunks <= units / cfg_.num_minibatches, w, "gradient_chunks is ",
                   cfg_.gradient_chunks, ", expected in [1, sequences per minibatch = ", units / cfg_.num_minibatches,
                   "] (a chunk holds whole sequences)");
      seq_layout_ = MinibatchLayout(units, N_ * seq_len_, cfg_.num_minibatches, cfg_.gradient_chunks, cfg_.num_epochs);
    }
    allocate_workspaces();
  }

  /// The actor's epochs × minibatches: `step(ep, mb)` takes one optimiser step and returns its
  /// pre-clip gradient norm; the chunks' statistics are summed into `stats` after each step and
  /// averaged at the end over `live` columns per epoch (PpoStats' means).
  template <class StepFn>
  void run_actor_epochs(PpoStats& stats, Index live, StepFn&& step) {
    double grad_norm_sum = 0.0;
    for (int ep = 0; ep < cfg_.num_epochs; ++ep)
      for (int mb = 0; mb < cfg_.num_minibatches; ++mb) {
        const double norm = step(ep, mb);
        actor_step_.share(chunk_stats_);  // data-parallel: the other ranks' chunk statistics
        stats.finite &= std::isfinite(norm);
        grad_norm_sum += norm;
        for (const ChunkStats& cs : chunk_stats_) {
          stats.policy_loss += cs.loss;
          stats.entropy += cs.entropy;
          stats.approx_kl += cs.kl;
          stats.clip_fraction += cs.clipped;
          stats.no_grad_fraction += cs.no_grad;
          stats.nonfinite += cs.nonfinite;
          stats.clamped_log_ratios += cs.clamped;
        }
      }
    const double steps = static_cast<double>(cfg_.num_epochs) * cfg_.num_minibatches;
    const double total = std::max<double>(1.0, static_cast<double>(live) * cfg_.num_epochs);
    stats.policy_loss /= total;
    stats.entropy /= total;
    stats.approx_kl /= total;
    stats.clip_fraction /= total;
    stats.no_grad_fraction /= total;
    stats.grad_norm = grad_norm_sum / steps;
    stats.finite &= std::isfinite(stats.policy_loss);
  }

  struct ChunkStats {
    double loss = 0, entropy = 0, kl = 0, clipped = 0, no_grad = 0;
    std::int64_t nonfinite = 0, clamped = 0;
  };
  /// One chunk's distribution and loss workspaces (each chunk owns its own: chunks run in parallel).
  struct ChunkWork {
    nn::Categorical cat, cat_tail;  ///< for full column blocks / the shorter last block
    Matrix dy;  ///< ∂L/∂(actor output), out_dim × chunk columns
    Vector logp, entropy, w_logp, w_entropy;
    FlagMatrix resets;  ///< recurrent actor: one sequence block's reset mask, B × L
  };

  // A loaded state's counters and statistics (load): one update takes epochs x minibatches Adam
  // steps per counted iteration, the ValueNorm statistics are finite EMAs of returns.
  void check_loaded(const std::string& p, const State& st, const nn::Adam::State& cs, std::int64_t critic_iteration,
                    const ValueNormStats& vn) const {
    constexpr const char* where = "remarl::PpoLearner::load";
    const std::int64_t per = std::int64_t{cfg_.num_epochs} * cfg_.num_minibatches;
    check_entry_range(where, p + "iteration", st.iteration, 0, kMaxLoadedCounter / per);
    check_entry_range(where, p + "critic_iteration", critic_iteration, 0, kMaxLoadedCounter / per);
    check_entry_range(where, p + "actor_adam_step", st.adam.step, 0, st.iteration * per,
                      "at most epochs x minibatches per iteration");
    check_entry_range(where, p + "critic_adam_step", cs.step, 0, critic_iteration * per,
                      "at most epochs x minibatches per critic iteration");
    if (!cfg_.value_norm) return;
    check_entry_real(where, p + "value_norm_debias", vn.debias, 0.0, 1.0, "an EMA of 1");
    check_entry_real(where, p + "value_norm_mean", vn.mean, -1e300, 1e300);
    check_entry_real(where, p + "value_norm_mean_sq", vn.mean_sq, 0.0, 1e300);
  }

  static nn::AdamConfig adam_config(double lr, double eps) {
    return {.lr = lr > 0 ? lr : 1.0, .beta1 = 0.9, .beta2 = 0.999, .eps = eps};  // lr is passed per step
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

  void allocate_workspaces() {
    const auto C = static_cast<std::size_t>(cfg_.gradient_chunks);
    chunk_cache_.assign(2 * C * static_cast<std::size_t>(nets()), typename ActorNet::Cache{});
    critic_cache_.assign(2 * C, typename CriticNet::Cache{});
    work_.assign(C, ChunkWork{});
    critic_dy_.assign(C, Matrix());
    chunk_stats_.assign(C, ChunkStats{});
    for (std::size_t c = 0; c < C; ++c) {
      const Index S = chunk(static_cast<Index>(c)).end - chunk(static_cast<Index>(c)).begin;
      const Index A = actor_chunk_columns(static_cast<Index>(c));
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
    if constexpr (kRecurrent) {
      h0_.assign(E, Matrix::Zero(hidden_size(), seq_layout_.samples() * N_));
      resets_.assign(E, Flags::Zero(cols));
      seq_src_.assign(E, std::vector<Index>(static_cast<std::size_t>(cols), 0));
    }
  }

  /// Actor columns of gradient chunk c: N agents × its samples, or for a recurrent actor
  /// N agents × L steps × its sequences.
  [[nodiscard]] Index actor_chunk_columns(Index c) const noexcept {
    if constexpr (kRecurrent) {
      const Block b = seq_layout_.chunk(c);
      return N_ * seq_len_ * (b.end - b.begin);
    } else {
      const Block b = chunk(c);
      return N_ * (b.end - b.begin);
    }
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
    if constexpr (kRecurrent) seq_layout_.shuffle(rng_);  // the actor's sequence minibatches, after the critic's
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
    const Index E = cfg_.num_envs, N = N_, M = mb_samples();
    const auto uep = static_cast<std::size_t>(ep);
    for (int mb = 0; mb < cfg_.num_minibatches; ++mb) {
      Index live = 0, critic_live = 0;
      Index* agent_live = &agent_mb_live_[mb_index(ep, mb) * static_cast<std::size_t>(N)];
      if constexpr (!kRecurrent) std::fill(agent_live, agent_live + N, Index{0});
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
          if constexpr (!kRecurrent) {  // a recurrent actor's columns go in whole sequences (gather_sequences)
            actor_.write_input(x_[uep].col(dst), b.observations.col(src), i);
            if (discrete_) {
              act_[uep](dst) = b.actions(src);
              masks_[uep].col(dst) = b.action_masks.col(src);
            } else {
              act_cont_[uep].col(dst) = b.continuous_actions.col(src);
            }
            logp_old_[uep](dst) = b.log_probs(src);
            active_[uep](dst) = b.active(src);
            adv_perm_[uep](dst) = per_agent_values() ? adv_(e * N + i, t) : adv_(e, t);
            live += b.active(src) ? 1 : 0;
            agent_live[i] += b.active(src) ? 1 : 0;
          }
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
      if constexpr (!kRecurrent) {
        normalize_minibatch_advantages(ep, mb, M * N);
        mb_live_[mb_index(ep, mb)] = live;
      }
      critic_mb_live_[mb_index(ep, mb)] = critic_live;
    }
    if constexpr (kRecurrent) gather_sequences(ep);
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

  /// Recurrent actor: gathers epoch ep's sequence minibatches (seq_layout_: a sequence is copy e's
  /// steps [q·L, (q+1)·L) for all N agents, unit u = q·E + e). Within chunk c (sequences
  /// [b, b + Sc) of the minibatch) the actor columns are, for sequence slot ul and step t,
  ///   shared actor:   chunk column + (t·N + i)·Sc + ul   (step t's B = N·Sc columns contiguous)
  ///   unshared actor: chunk column + (i·L + t)·Sc + ul   (agent i's L·Sc columns, B = Sc, contiguous)
  /// so each network's block is time-major as nn::Gru wants it. h0_ holds each sequence's stored
  /// state at column mb·M·N + N·b + i·Sc + ul, resets_ the flag "an episode starts at this step"
  /// (t > 0 and the copy's episode ended at the step before), seq_src_ the buffer column.
  void gather_sequences(int ep) {
    const RolloutBuffer& b = *batch_;
    const Index E = cfg_.num_envs, N = N_, L = seq_len_, NL = N * L, M = seq_layout_.minibatch_samples();
    const auto uep = static_cast<std::size_t>(ep);
    const std::vector<Index>& perm = seq_layout_.permutation(ep);
    std::vector<Index>& src_map = seq_src_[uep];
    for (int mb = 0; mb < cfg_.num_minibatches; ++mb) {
      Index live = 0;
      Index* agent_live = &agent_mb_live_[mb_index(ep, mb) * static_cast<std::size_t>(N)];
      std::fill(agent_live, agent_live + N, Index{0});
      for (Index c = 0; c < seq_layout_.chunks(); ++c) {
        const Block blk = seq_layout_.chunk(c);
        const Index Sc = blk.end - blk.begin, col0 = seq_layout_.chunk_column(mb, static_cast<int>(c));
        const Index h0col0 = mb * M * N + N * blk.begin;
        for (Index qs = blk.begin; qs < blk.end; ++qs) {
          const Index u = perm[static_cast<std::size_t>(mb * M + qs)], q = u / E, e = u % E, ul = qs - blk.begin;
          for (Index i = 0; i < N; ++i) h0_[uep].col(h0col0 + i * Sc + ul) = b.hidden_states.col(u * N + i);
          for (Index t = 0; t < L; ++t) {
            const Index tg = q * L + t;
            const bool reset = t > 0 && (b.terminated(e, tg - 1) != 0 || b.truncated(e, tg - 1) != 0);
            for (Index i = 0; i < N; ++i) {
              const Index src = (tg * E + e) * N + i;
              const Index v = cfg_.share_actor ? t * N + i : i * L + t;
              const Index dst = col0 + v * Sc + ul;
              actor_.write_input(x_[uep].col(dst), b.observations.col(src), i);
              act_[uep](dst) = b.actions(src);
              masks_[uep].col(dst) = b.action_masks.col(src);
              logp_old_[uep](dst) = b.log_probs(src);
              active_[uep](dst) = b.active(src);
              adv_perm_[uep](dst) = per_agent_values() ? adv_(e * N + i, tg) : adv_(e, tg);
              resets_[uep](dst) = reset ? 1 : 0;
              src_map[static_cast<std::size_t>(dst)] = src;
              live += b.active(src) ? 1 : 0;
              agent_live[i] += b.active(src) ? 1 : 0;
            }
          }
        }
      }
      normalize_minibatch_advantages(ep, mb, M * NL);
      mb_live_[mb_index(ep, mb)] = live;
    }
  }

  /// Recurrent actor: where network k's sequences of chunk c of minibatch mb lie.
  struct SequenceBlock {
    Index off;     ///< first actor column (x_, act_, ... of the epoch)
    Index cols;    ///< its columns: L steps × batch
    Index batch;   ///< B, sequences run side by side (N·Sc shared, Sc unshared)
    Index h0_col;  ///< first column of their initial states in h0_
    Index local;   ///< first column within the chunk's workspaces
  };
  [[nodiscard]] SequenceBlock sequence_block(int mb, Index c, Index k) const {
    const Block blk = seq_layout_.chunk(c);
    const Index Sc = blk.end - blk.begin, L = seq_len_, M = seq_layout_.minibatch_samples();
    const Index B = cfg_.share_actor ? N_ * Sc : Sc, local = cfg_.share_actor ? 0 : k * L * Sc;
    return {.off = seq_layout_.chunk_column(mb, static_cast<int>(c)) + local,
            .cols = B * L,
            .batch = B,
            .h0_col = mb * M * N_ + N_ * blk.begin + (cfg_.share_actor ? 0 : k * Sc),
            .local = local};
  }
  /// Recurrent actor: the actor's outputs over one sequence block of epoch ep under network
  /// parameters `params` (forward through time from the stored states, resets inside).
  template <class Params>
  const Matrix& sequence_forward(std::size_t uep, const SequenceBlock& sb, const Params& params, ChunkWork& wk,
                                 typename ActorNet::Cache& cc) const {
    if (wk.resets.rows() != sb.batch || wk.resets.cols() != seq_len_) wk.resets.resize(sb.batch, seq_len_);
    for (Index t = 0; t < seq_len_; ++t)
      for (Index j = 0; j < sb.batch; ++j) wk.resets(j, t) = resets_[uep](sb.off + t * sb.batch + j);
    return actor_.network().forward(params, x_[uep].middleCols(sb.off, sb.cols),
                                    h0_[uep].middleCols(sb.h0_col, sb.batch), wk.resets, cc);
  }

  /// log π^(k−1)(a_j|o_j) over the whole batch (epoch-0 layout), then the non-self log factor
  /// in buffer order, then gathered into every epoch's layout. Returns max |log factor| over the
  /// finite entries and adds the number of non-finite live entries to `nonfinite`.
  double compute_log_factor(const Vector& prev, std::int64_t& nonfinite) {
    forward_log_probs(prev);
    return log_factor_from(logp_prev_buf_, nonfinite);
  }

  /// log π(a|o) under actor parameters `params` over the whole batch, into `logp_prev_buf_` in
  /// buffer order (every network, or only `only_net_` when it is set: the other agents' entries
  /// of `logp_prev_buf_` are then stale and must not be read).
  void forward_log_probs(const Vector& params) {
    if constexpr (kRecurrent) {
      sequence_log_probs(params);
    } else {
      feed_forward_log_probs(params);
    }
  }
  void feed_forward_log_probs(const Vector& params)
    requires(!kRecurrent)
  {
    const Index chunks = cfg_.gradient_chunks, N = N_;
    const ActorNet& net = actor_.network();
    parallel_for(pool_.get(), chunks, [&](Index begin, Index end) {
      for (Index c = begin; c < end; ++c) {
        const Block blk = chunk(c);
        const Index Sc = blk.end - blk.begin;
        ChunkWork& wk = work_[static_cast<std::size_t>(c)];
        for (int mb = 0; mb < cfg_.num_minibatches; ++mb) {
          const Index col0 = layout_.chunk_column(mb, c);
          for (Index k = 0; k < nets(); ++k) {
            if (only_net_ >= 0 && k != only_net_) continue;
            const Index n_cols = cfg_.share_actor ? N * Sc : Sc;
            const Index off0 = col0 + (cfg_.share_actor ? 0 : k * Sc);
            const Index bs = column_block(net, n_cols);
            for (Index j0 = 0; j0 < n_cols; j0 += bs) {
              const Index nb = std::min(bs, n_cols - j0), off = off0 + j0;
              const Matrix& y = net.forward(actor_.parameters(params, k), x_[0].middleCols(off, nb), cache(c, k, nb < bs));
              if (discrete_) {
                nn::Categorical& cat = nb < bs ? wk.cat_tail : wk.cat;
                cat.compute(y, masks_[0].middleCols(off, nb));
                cat.log_prob(act_[0].segment(off, nb), logp_prev_.segment(off, nb));
              } else {
                nn::Gaussian::log_prob(y, actor_.log_std(params, k), act_cont_[0].middleCols(off, nb),
                                       logp_prev_.segment(off, nb));
              }
            }
          }
        }
      }
    });
    layout_.scatter(0, logp_prev_, logp_prev_buf_);
  }

  /// Recurrent actor: log π(a|τ) under `params` over the whole batch, each sequence re-run from
  /// its stored state (epoch-0 sequence layout), into `logp_prev_buf_` in buffer order.
  void sequence_log_probs(const Vector& params) {
    parallel_for(pool_.get(), cfg_.gradient_chunks, [&](Index begin, Index end) {
      for (Index c = begin; c < end; ++c) {
        ChunkWork& wk = work_[static_cast<std::size_t>(c)];
        for (int mb = 0; mb < cfg_.num_minibatches; ++mb)
          for (Index k = 0; k < nets(); ++k) {
            if (only_net_ >= 0 && k != only_net_) continue;
            const SequenceBlock sb = sequence_block(mb, c, k);
            const Matrix& y = sequence_forward(0, sb, actor_.parameters(params, k), wk, cache(c, k, false));
            wk.cat.compute(y, masks_[0].middleCols(sb.off, sb.cols));
            wk.cat.log_prob(act_[0].segment(sb.off, sb.cols), logp_prev_.segment(sb.off, sb.cols));
          }
      }
    });
    actor_scatter(0, logp_prev_, logp_prev_buf_);
  }

  /// `out(j) = in(source(j))` for the actor's layout of epoch ep (buffer order → layout order).
  void actor_gather(int ep, const Vector& in, Vector& out) const {
    if constexpr (kRecurrent) {
      const std::vector<Index>& src = seq_src_[static_cast<std::size_t>(ep)];
      for (std::size_t j = 0; j < src.size(); ++j) out(static_cast<Index>(j)) = in(src[j]);
    } else {
      layout_.gather(ep, in, out);
    }
  }
  /// The inverse of actor_gather (layout order → buffer order).
  void actor_scatter(int ep, const Vector& in, Vector& out) const {
    if constexpr (kRecurrent) {
      const std::vector<Index>& src = seq_src_[static_cast<std::size_t>(ep)];
      for (std::size_t j = 0; j < src.size(); ++j) out(src[j]) = in(static_cast<Index>(j));
    } else {
      layout_.scatter(ep, in, out);
    }
  }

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
    for (int ep = 0; ep < cfg_.num_epochs; ++ep) actor_gather(ep, log_factor_buf_, log_factor_[static_cast<std::size_t>(ep)]);
    return max_abs;
  }

  /// Actor cache of chunk c, net k: one for full column blocks, one for the shorter last block
  /// (an Mlp cache reallocates when its batch size changes).
  typename ActorNet::Cache& cache(Index c, Index k, bool tail) {
    return chunk_cache_[static_cast<std::size_t>(2 * (c * nets() + k) + (tail ? 1 : 0))];
  }
  /// Columns per fused forward → loss → backward step: the network's column block, so a block's
  /// activations are still in L2 when its backward runs (docs/algorithms/remappo.md#speed).
  template <class Net>
  [[nodiscard]] static Index column_block(const Net& net, Index n_cols) noexcept {
    Index b = 0;  // a network without batch_block(): the whole batch at once
    if constexpr (requires { net.batch_block(); }) b = static_cast<Index>(net.batch_block());
    return b == 0 || b >= n_cols ? std::max<Index>(n_cols, 1) : b;
  }

  /// Gradient of chunk c of minibatch mb (epoch ep) into the zeroed g.
  void actor_chunk(int ep, int mb, Index c, Vector& g) {
    const auto uc = static_cast<std::size_t>(c), uep = static_cast<std::size_t>(ep);
    const Index N = N_;
    const Index live = only_net_ >= 0 ? agent_mb_live_[mb_index(ep, mb) * static_cast<std::size_t>(N) +
                                                       static_cast<std::size_t>(only_net_)]
                                      : mb_live_[mb_index(ep, mb)];
    const float w = live > 0 ? 1.0f / static_cast<float>(live) : 0.0f;  // loss = mean over live columns
    const ActorNet& net = actor_.network();
    ChunkWork& wk = work_[uc];
    ChunkStats st;
    for (Index k = 0; k < nets(); ++k) {
      if (only_net_ >= 0 && k != only_net_) continue;
      const auto theta_k = actor_.parameters(theta_, k);
      const auto log_std = actor_.log_std(theta_, k);
      float w_h_sum = 0.0f;
      if constexpr (kRecurrent) {
        // The whole sequences at once: forward through time from the stored states, the loss of
        // every step, then backpropagation through time (docs/algorithms/remappo.md#recurrent).
        const SequenceBlock sb = sequence_block(mb, c, k);
        typename ActorNet::Cache& cc = cache(c, k, false);
        const Matrix& y = sequence_forward(uep, sb, theta_k, wk, cc);
        block_loss(uep, sb.off, sb.cols, sb.local, y, wk.cat, log_std, k, w, g, wk, st, w_h_sum);
        net.backward(theta_k, cc, wk.dy.middleCols(sb.local, sb.cols), actor_.parameters(g, k), nullptr, nullptr);
      } else {
        const Block blk = chunk(c);
        const Index Sc = blk.end - blk.begin;
        const Index col0 = layout_.chunk_column(mb, c);
        const Index n_cols = cfg_.share_actor ? N * Sc : Sc;
        const Index local0 = cfg_.share_actor ? 0 : k * Sc;
        // Forward, loss and backward one column block at a time (the block's activations stay in
        // cache); dθ accumulates block by block in column order, as one whole-chunk backward would.
        const Index bs = column_block(net, n_cols);
        for (Index j0 = 0; j0 < n_cols; j0 += bs) {
          const Index nb = std::min(bs, n_cols - j0), off = col0 + local0 + j0;
          typename ActorNet::Cache& cc = cache(c, k, nb < bs);
          const Matrix& y = net.forward(theta_k, x_[uep].middleCols(off, nb), cc);
          block_loss(uep, off, nb, local0 + j0, y, nb < bs ? wk.cat_tail : wk.cat, log_std, k, w, g, wk, st, w_h_sum);
          net.backward(theta_k, cc, wk.dy.middleCols(local0 + j0, nb), actor_.parameters(g, k), nullptr);
        }
      }
      if (!discrete_ && static_cast<float>(cfg_.ent_coef) != 0.0f)
        nn::Gaussian::entropy_grad(log_std, w_h_sum, g.segment(actor_.log_std_offset(k), cfg_.action_dim));
    }
    chunk_stats_[uc] = st;
  }

  /// The surrogate loss of nb actor columns of epoch uep from `off` (chunk workspace columns
  /// from `local`), given the actor's outputs `y` for them: log π', entropy, the clipped
  /// (joint) ratio term of every live column, and ∂L/∂y into `wk.dy` (for a Gaussian, the log σ
  /// gradient into g; `w_h_sum` collects the entropy weights).
  template <class LogStd>
  void block_loss(std::size_t uep, Index off, Index nb, Index local, const Matrix& y, nn::Categorical& cat,
                  const LogStd& log_std, Index k, float w, Vector& g, ChunkWork& wk, ChunkStats& st,
                  float& w_h_sum) {
    const auto eps = static_cast<float>(cfg_.clip_eps), ent = static_cast<float>(cfg_.ent_coef);
    const bool self_weighted = sequential_weight_ || cfg_.ratio_clip == RatioClip::kSelfWeighted;
    const auto factor_clip =
        sequential_weight_ ? std::numeric_limits<float>::infinity() : static_cast<float>(cfg_.factor_clip);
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
      // r'_i = π'_i/π_i · Π_{j≠i} π^(k−1)_j/π_j (eq. 8); the clip acts on the whole product,
      // or (kSelfWeighted) on π'_i/π_i alone, the truncated factor weighing the term.
      const float r = self_weighted ? ImportanceRatio::ratio(lp(j), lo, 0.0f) : ImportanceRatio::ratio(lp(j), lo, lf);
      const SurrogateTerm<float> term =
          self_weighted ? self_clipped_weighted_surrogate(r, lf, adv_perm_[uep](col), eps, factor_clip)
                        : clipped_surrogate(r, adv_perm_[uep](col), eps);
      w_lp(j) = term.dloss_dlogp * w;  // ∂L/∂log π'
      w_h(j) = -ent * w;               // ∂L/∂H of the −c_H·H bonus
      w_h_sum += w_h(j);
      accumulate_stats(st, term, r, lp(j), lo, lf, h(j), eps);
    }
    if (discrete_) {
      cat.log_prob_grad(act_[uep].segment(off, nb), w_lp, dy);
      if (ent != 0.0f) cat.entropy_grad(w_h, dy);
    } else {
      auto dlog_std = g.segment(actor_.log_std_offset(k), cfg_.action_dim);
      nn::Gaussian::log_prob_grad(y, log_std, act_cont_[uep].middleCols(off, nb), w_lp, dy, dlog_std);
    }
  }

  static void accumulate_stats(ChunkStats& st, const SurrogateTerm<float>& term, float r, float logp, float lo,
                               float lf, float h, float eps) {
    st.loss += term.loss;
    st.entropy += h;
    const double log_self = static_cast<double>(logp) - lo;
    st.kl += detail::expm1_minus_x(log_self);
    st.clipped += std::abs(r - 1.0f) > eps ? 1.0 : 0.0;
    // The joint ratio's health (remarl-train's clip_frac_k / no_grad_frac_k / nonfinite columns).
    st.no_grad += term.clipped ? 1.0 : 0.0;
    const float log_r = logp - lo + lf;  // what ImportanceRatio::ratio clamps before its exp
    if (!std::isfinite(log_r)) {
      ++st.nonfinite;
    } else if (std::abs(log_r) > static_cast<float>(ImportanceRatio::kMaxLogRatio)) {
      ++st.clamped;
    }
  }

  /// Critic gradient of chunk c of minibatch mb (epoch ep) into the zeroed grad.
  void critic_chunk(int ep, int mb, Index c, Vector& grad) {
    const auto uc = static_cast<std::size_t>(c), uep = static_cast<std::size_t>(ep);
    const Block blk = chunk(c);
    const Index Sc = blk.end - blk.begin, M = mb_samples(), g = per_agent_values() ? N_ : 1;
    const Index off = (mb * M + blk.begin) * g, n_cols = Sc * g;
    const Index live = critic_mb_live_[mb_index(ep, mb)];
    const float w = live > 0 ? static_cast<float>(cfg_.vf_coef) / static_cast<float>(live) : 0.0f;
    const auto eps = static_cast<float>(cfg_.value_clip_eps);
    const CriticNet& net = critic_.network();
    Matrix& dy_all = critic_dy_[uc];
    double loss = 0.0;
    const Index bs = column_block(net, n_cols);
    for (Index j0 = 0; j0 < n_cols; j0 += bs) {  // fused per column block, as actor_chunk
      const Index nb = std::min(bs, n_cols - j0);
      typename CriticNet::Cache& cc = critic_cache_[2 * uc + (nb < bs ? 1 : 0)];
      const Matrix& v = net.forward(critic_theta_, critic_x_[uep].middleCols(off + j0, nb), cc);
      auto dy = dy_all.middleCols(j0, nb);
      for (Index j = 0; j < nb; ++j) {
        const Index col = off + j0 + j;
        if (!critic_active_[uep](col)) {
          dy(0, j) = 0.0f;
          continue;
        }
        const ValueTerm<float> term = clipped_value_loss(v(0, j), vold_perm_[uep](col), ret_perm_[uep](col), eps);
        dy(0, j) = term.dloss_dv * w;
        loss += term.loss;
      }
      net.backward(critic_theta_, cc, dy, grad, nullptr);
    }
    chunk_stats_[uc].loss = loss;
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
  mutable State snapshot_;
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
  /// HAPPO's hooks: when >= 0, actor_chunk and forward_log_probs touch only this network (its
  /// loss a mean over its own live columns); `sequential_weight_`: the clip acts on the self ratio
  /// and exp(log factor) weighs the term untruncated (Kuba et al.'s M, `self_clipped_weighted_surrogate`
  /// with δ = ∞). Both off in PPO's own update.
  Index only_net_ = -1;
  bool sequential_weight_ = false;
  std::vector<Flags> mb_flags_;
  Vector logp_prev_, logp_prev_buf_, log_factor_buf_;
  // Recurrent actor (kRecurrent): L, the epochs' sequence layout, and per epoch the sequences'
  // stored initial states, reset flags and buffer columns (gather_sequences); evaluation memory.
  Index seq_len_ = 0;
  MinibatchLayout seq_layout_;
  std::vector<Matrix> h0_;
  std::vector<Flags> resets_;
  std::vector<std::vector<Index>> seq_src_;
  Matrix eval_hidden_;
  // Per-chunk workspaces.
  std::vector<typename ActorNet::Cache> chunk_cache_;
  std::vector<typename CriticNet::Cache> critic_cache_;
  std::vector<ChunkWork> work_;
  std::vector<Matrix> critic_dy_;
  std::vector<ChunkStats> chunk_stats_;
};

/// The PPO learner on remarl's MLPs (actor and critic built from `PpoConfig::hidden`).
using PpoLearner = BasicPpoLearner<nn::Mlp>;
/// The PPO learner with JaxMARL's recurrent actor (Dense-GRU-Dense, H = PpoConfig::gru_hidden)
/// and the feed-forward MLP critic; `Recursion<K, RecurrentPpoLearner>` is the recurrent ReMAPPO.
using RecurrentPpoLearner = BasicPpoLearner<nn::DenseGruDense, nn::Mlp>;

}  // namespace remarl

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#endif  // REMARL_ALGORITHMS_PPO_LEARNER_HPP
