// remarl/algorithms/ppo_learner.hpp — PpoLearner and PpoConfig: the learner behind MAPPO, IPPO, ReMAPPO (§4.1).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_LEARNER_HPP
#define REMARL_ALGORITHMS_PPO_LEARNER_HPP

#include <string_view>

#include "remarl/algorithms/ppo_config.hpp"
#include "remarl/algorithms/ppo_checkpoint.hpp"
#include "remarl/algorithms/ppo_family_learner.hpp"
#include "remarl/algorithms/ppo_pipeline.hpp"
#include "remarl/algorithms/ppo_surrogate.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/dense_gru_dense.hpp"
#include "remarl/nn/mlp.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// PPO's actor update rule (the Rule of PpoFamilyLearner): one level is every agent's
/// num_epochs × num_minibatches Adam steps on eq. 8's clipped surrogate over the joint ratio
/// (RatioClip::kJoint) or the self-clip variant (kSelfWeighted), against the level-(k−1) actors
/// `respond_to` (their log-probabilities one forward pass per level k >= 2; at level 1 the
/// factor is exactly 1 and no pass is made). Its State is the pipeline's.
template <class Pipe>
class PpoUpdate {
 public:
  using State = typename Pipe::State;
  using Stats = PpoStats;
  static constexpr bool kContinuousActions = true;

  static const PpoConfig& checked(const PpoConfig& config, const NoPpoRuleSettings& /*settings*/) { return config; }
  PpoUpdate(const Pipe& /*pipe*/, const NoPpoRuleSettings& /*settings*/) {}

  void save_state(const Pipe& p, State& out) const { p.save_state(out); }
  void restore(Pipe& p, const State& s) const { p.restore(s); }

  PpoStats update(Pipe& p, const Vector& respond_to, int level) const {
    p.check_and_prepare(respond_to, level, "remarl::PpoLearner::update",
                   " (1 = plain MAPPO, k >= 2 responds to the level-(k-1) actor)");
    PpoStats stats;
    // Non-self factor Π_{j≠i} π^(k−1)_j / π_j, once per level (eq. 7-8). At level 1 π^(0) = π.
    p.factor_is_one_ = (level == 1);
    if (!p.factor_is_one_) stats.max_abs_log_factor = p.compute_log_factor(respond_to, stats.nonfinite);
    const auto lr = static_cast<Scalar>(p.schedule(p.cfg_.lr, p.iteration_));
    with_configured_surrogate(p.cfg_, [&](const auto& sur) {
      p.run_actor_epochs(stats, p.live_columns_, [&](int ep, int mb) {
        return p.actor_step_.step(
            p.pool_.get(), [&](Index c, Vector& g) { p.actor_chunk(ep, mb, c, g, sur); }, p.theta_, p.adam_, lr,
            p.cfg_.max_grad_norm);
      });
    });
    ++p.iteration_;
    return stats;
  }

  [[nodiscard]] double update_flops(const Pipe& p, int levels) const { return p.update_flops(levels); }
  template <class Writer>
  void save(const Pipe& p, Writer& w, std::string_view prefix) const {
    save_ppo_pipeline(p, w, prefix);
  }
  template <class Reader>
  void load(Pipe& p, const Reader& r, std::string_view prefix) const {
    load_ppo_pipeline(p, r, prefix);
  }
};

/// PPO learner for N agents (MAPPO with a centralised V(s), IPPO with V(o_i)), satisfying
/// remarl::Learner so that `Recursion<K, PpoLearner>` is ReMAPPO (algorithms/re.hpp).
///
/// `BasicPpoLearner<A, C>` is `PpoFamilyLearner<A, C, PpoUpdate>` (ppo_family_learner.hpp): the
/// PPO family's pipeline (ppo_pipeline.hpp: the actors, the critic and ValueNorm, GAE, the gather
/// into the MinibatchLayout, the clipped value loss, checkpoints, FLOP counts; its data path per
/// actor network kind) with PPO's own update rule, PpoUpdate below: every agent's epochs on the
/// surrogate PpoConfig::ratio_clip names (ppo_surrogate.hpp).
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
template <class ActorNet = nn::Mlp, class CriticNet = ActorNet>
  requires(check_actor_network<ActorNet>() && check_network<CriticNet>())  // one static_assert naming what is missing
using BasicPpoLearner = PpoFamilyLearner<ActorNet, CriticNet, PpoUpdate>;

/// The PPO learner on remarl's MLPs (actor and critic built from `PpoConfig::hidden`).
using PpoLearner = BasicPpoLearner<nn::Mlp>;
/// The PPO learner with JaxMARL's recurrent actor (Dense-GRU-Dense, H = PpoConfig::gru_hidden)
/// and the feed-forward MLP critic; `Recursion<K, RecurrentPpoLearner>` is the recurrent ReMAPPO.
using RecurrentPpoLearner = BasicPpoLearner<nn::DenseGruDense, nn::Mlp>;

/// Compiled mode (docs/architecture.md#compiled-mode): the members PpoFamilyLearner defines out
/// of line, instantiated for the learner type `L` with actor network `A` and critic network `C`
/// (`KW` = `extern` declares them, empty defines them). Members, not the whole class: an explicit
/// class instantiation would also instantiate the members that only compile for one kind of actor.
#define REMARL_PPO_FAMILY_INSTANTIATIONS_(KW, L, A, C)                                  \
  KW template L::PpoFamilyLearner(const PpoConfig&, const L::Settings&);               \
  KW template L::PpoFamilyLearner(const PpoConfig&, const L::Settings&, A, C);         \
  KW template PpoBatchStats L::begin_update();                                         \
  KW template L::UpdateRule::Stats L::update(const Vector&, int);                      \
  KW template PpoCriticStats L::end_update();                                          \
  KW template void L::values(const Matrix&, const Matrix&, Vector&);                   \
  KW template void L::act(const Matrix&, const FlagMatrix&, Rng&, VectorI&, Vector&);  \
  KW template void L::act_greedy(const Matrix&, const FlagMatrix&, VectorI&);          \
  KW template void L::act(const Matrix&, Rng&, Matrix&, Vector&);                      \
  KW template void L::act_greedy(const Matrix&, Matrix&);

#ifdef REMARL_COMPILED
// The CMake target remarl::compiled defines REMARL_COMPILED: these two learners' out-of-line
// members are compiled once, into the library (src/ppo_learner.cpp, src/recurrent_ppo_learner.cpp),
// and a translation unit that uses them compiles their declarations only.
REMARL_PPO_FAMILY_INSTANTIATIONS_(extern, PpoLearner, nn::Mlp, nn::Mlp)
REMARL_PPO_FAMILY_INSTANTIATIONS_(extern, RecurrentPpoLearner, nn::DenseGruDense, nn::Mlp)
#endif

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_LEARNER_HPP
