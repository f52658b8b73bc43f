// remarl/algorithms/multi_agent_actor.hpp — N agents' actors: one shared network or one per agent, one flat θ.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_MULTI_AGENT_ACTOR_HPP
#define REMARL_ALGORITHMS_MULTI_AGENT_ACTOR_HPP

#include <cmath>
#include <vector>

#include "remarl/algorithms/agent_input.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/concepts/sequence_network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/gaussian.hpp"
#include "remarl/nn/mlp.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Shape of a MultiAgentActor.
struct MultiAgentActorSpec {
  Index num_agents = 1;          ///< N
  Index obs_dim = 1;             ///< rows of an agent's observation
  std::vector<Index> hidden;     ///< hidden layer sizes (ReLU)
  Index n_actions = 0;           ///< discrete actions (logits out); 0 for continuous
  Index action_dim = 0;          ///< continuous action size (Gaussian mean out, plus log σ); 0 for discrete
  bool shared = true;            ///< one network on [o_i ; one-hot i], or one network per agent
  /// A shared network sees the agent-id one-hot (`[o_i ; one-hot i]`); false: it sees `o_i` alone
  /// (FACMAC's MAMuJoCo actor, `obs_agent_id: False`). Not read when `shared` is false.
  bool agent_id = true;
  /// Continuous actions: a state-independent log σ per network follows the networks in θ (a
  /// Gaussian policy, PPO); false for a deterministic policy μ(o) (the DDPG family), which
  /// then has no `sample`. Not read for discrete actions.
  bool log_std = true;
};

/// The actors of N agents as a pure function of one flat parameter vector θ (the learner owns
/// θ; docs/architecture.md, "Core decisions", Parameter sharing). Shared: one Mlp on `[o_i ; one-hot i]` (agent_input.hpp);
/// unshared: N Mlps on `o_i`, network k's parameters at `θ.segment(k·P, P)`. Continuous actions
/// add a state-independent log σ per network at the end of θ (`log_std(θ, k)`).
///
/// Rollout columns are agent columns `e·N + i` (the environments' order); `forward` returns the
/// network output (logits or Gaussian means) in that order, and `sample` / `greedy` draw from it.
/// Holds only the architecture and its rollout workspaces (so it is not thread-safe).
///
/// **Recurrent actors.** Net may instead be a SequenceNetwork (concepts/sequence_network.hpp,
/// e.g. nn::DenseGruDense): then acting takes the agents' hidden state (hidden_size × E·N, one
/// column per rollout column, owned by the caller) and advances it by one step (`step`, and the
/// `sample` / `greedy` overloads with `hidden`); training re-runs whole sequences through
/// `network()` (algorithms/ppo_learner.hpp). `init` then uses the network's own init (its gains).
///
/// @tparam Net the network of each agent (concepts/network.hpp or concepts/sequence_network.hpp);
/// `MultiAgentActor` is `BasicMultiAgentActor<nn::Mlp>`, whose networks are built from `spec.hidden`.
template <class Net>
  requires(check_actor_network<Net>())  // Network or SequenceNetwork, with one static_assert naming what is missing
class BasicMultiAgentActor {
 public:
  /// True when Net is a recurrent SequenceNetwork (acting needs a hidden state).
  static constexpr bool kRecurrent = SequenceNetwork<Net>;

  /// Networks built from `spec.hidden` (Net constructible from the layer sizes, as nn::Mlp is).
  explicit BasicMultiAgentActor(const MultiAgentActorSpec& spec)
    requires std::constructible_from<Net, std::vector<Index>>
      : BasicMultiAgentActor(spec, Net((check_spec(spec), nn::layer_sizes(input_dim_of(spec), spec.hidden,
                                                                          output_dim_of(spec))))) {}

  /// A user-supplied network (its input `obs_dim` (+ N for a shared actor: the one-hot), its
  /// output `n_actions` or `action_dim`; `spec.hidden` is not read).
  /// @throws remarl::Error when the spec is invalid or the network's sizes do not fit it.
  BasicMultiAgentActor(const MultiAgentActorSpec& spec, Net net)
      : spec_((check_spec(spec), spec)),
        nets_(spec.shared ? 1 : spec.num_agents),
        out_dim_(output_dim_of(spec)),
        net_(std::move(net)),
        net_params_(net_.num_parameters()) {
    REMARL_CHECK(net_.input_size() == input_dim_of(spec) && net_.output_size() == out_dim_,
                 "remarl::MultiAgentActor: the network maps ", net_.input_size(), " -> ", net_.output_size(),
                 " vs the actor's ", input_dim_of(spec), " -> ", out_dim_, " (obs_dim ", spec.obs_dim,
                 spec.shared && spec.agent_id ? " + one-hot of N agents" : "", " -> ", spec.n_actions > 0 ? "n_actions" : "action_dim",
                 "); build the network with those sizes");
  }

  [[nodiscard]] const MultiAgentActorSpec& spec() const noexcept { return spec_; }
  [[nodiscard]] bool discrete() const noexcept { return spec_.n_actions > 0; }
  [[nodiscard]] bool shared() const noexcept { return spec_.shared; }
  [[nodiscard]] Index num_agents() const noexcept { return spec_.num_agents; }
  /// 1 when shared, N otherwise.
  [[nodiscard]] Index num_networks() const noexcept { return nets_; }
  /// The (one) network architecture; every agent's network has it.
  [[nodiscard]] const Net& network() const noexcept { return net_; }
  [[nodiscard]] Index input_dim() const noexcept { return static_cast<Index>(net_.input_size()); }
  [[nodiscard]] Index output_dim() const noexcept { return out_dim_; }
  /// Parameters of one network (P).
  [[nodiscard]] Index network_parameters() const noexcept { return net_params_; }
  /// Size of θ: the networks, then one log σ block per network for continuous actions.
  [[nodiscard]] Index num_parameters() const noexcept {
    return nets_ * net_params_ + (has_log_std() ? nets_ * spec_.action_dim : 0);
  }
  /// True for continuous actions with a log σ block in θ (a Gaussian policy).
  [[nodiscard]] bool has_log_std() const noexcept { return !discrete() && spec_.log_std; }
  /// True when a shared network's input carries the agent-id one-hot.
  [[nodiscard]] bool one_hot() const noexcept { return spec_.shared && spec_.agent_id; }
  /// Offset of network k's log σ in θ (continuous actions).
  [[nodiscard]] Index log_std_offset(Index k) const noexcept { return nets_ * net_params_ + k * spec_.action_dim; }
  /// The network that acts for agent i.
  [[nodiscard]] Index network_of(Index agent) const noexcept { return spec_.shared ? 0 : agent; }

  /// Network k's parameters within θ.
  template <class V>
  [[nodiscard]] auto parameters(V& theta, Index k) const {
    return theta.segment(k * net_params_, net_params_);
  }
  /// Network k's log σ within θ (empty for discrete actions).
  template <class V>
  [[nodiscard]] auto log_std(V& theta, Index k) const {
    return theta.segment(log_std_offset(k), has_log_std() ? spec_.action_dim : 0);
  }

  /// PPO's initialisation: orthogonal, hidden gain √2, output gain `head_gain` (0.01 for a
  /// policy head), log σ = `init_log_std`. Draws from `init` network by network.
  void init(Vector& theta, Rng& init, float head_gain, double init_log_std) const {
    theta.setZero(num_parameters());
    for (Index k = 0; k < nets_; ++k) {
      if constexpr (kRecurrent) {
        (void)head_gain;  // a sequence network carries its own gains (nn::DenseGruDenseGains)
        net_.init(parameters(theta, k), init);
      } else {
        net_.init(parameters(theta, k), init, head_gain);
      }
    }
    if (has_log_std()) theta.tail(nets_ * spec_.action_dim).setConstant(static_cast<Scalar>(init_log_std));
  }

  /// Writes the input column of agent i's network for observation `obs` into `dst`.
  template <class Dst, class Obs>
  void write_input(Dst&& dst, const Obs& obs, Index agent) const {
    if (one_hot()) {
      write_agent_input(dst, obs, agent, spec_.num_agents);
    } else {
      dst = obs;
    }
  }

  /// Network outputs for rollout columns (`obs_dim × E·N`), in the same column order. An
  /// unshared actor runs one forward per agent on a gathered copy.
  const Matrix& forward(const Vector& theta, const Matrix& obs)
    requires(!kRecurrent)
  {
    check_shape(obs, spec_.obs_dim, -1, "remarl::MultiAgentActor::forward", "obs", "obs_dim rows");
    const Index N = spec_.num_agents, cols = obs.cols();
    REMARL_CHECK(cols % N == 0, "remarl::MultiAgentActor::forward: ", cols,
                 " observation columns are not a multiple of ", N, " agents");
    if (spec_.shared) {
      if (!one_hot()) return net_.forward(theta.head(net_params_), obs, cache_);
      agent_inputs(obs, N, x_);
      return net_.forward(theta.head(net_params_), x_, cache_);
    }
    const Index E = cols / N;
    x_.resize(input_dim(), E);
    y_.resize(out_dim_, cols);
    for (Index k = 0; k < nets_; ++k) {
      for (Index e = 0; e < E; ++e) x_.col(e) = obs.col(e * N + k);
      const Matrix& y = net_.forward(parameters(theta, k), x_, cache_);
      for (Index e = 0; e < E; ++e) y_.col(e * N + k) = y.col(e);
    }
    return y_;
  }

  /// Recurrent actors: network outputs for rollout columns (`obs_dim × E·N`) from the agents'
  /// hidden state `hidden` (hidden_size × E·N, same columns), which becomes the state after
  /// this step. An unshared actor steps each agent's network on its gathered columns.
  const Matrix& step(const Vector& theta, const Matrix& obs, Matrix& hidden)
    requires kRecurrent
  {
    check_shape(obs, spec_.obs_dim, -1, "remarl::MultiAgentActor::step", "obs", "obs_dim rows");
    const Index N = spec_.num_agents, cols = obs.cols(), H = net_.hidden_size();
    REMARL_CHECK(cols % N == 0, "remarl::MultiAgentActor::step: ", cols,
                 " observation columns are not a multiple of ", N, " agents");
    check_shape(hidden, H, cols, "remarl::MultiAgentActor::step", "hidden",
                "hidden_size x the observation columns (one state per agent column)");
    if (spec_.shared) {
      if (!one_hot()) return net_.step(theta.head(net_params_), obs, hidden, cache_);
      agent_inputs(obs, N, x_);
      return net_.step(theta.head(net_params_), x_, hidden, cache_);
    }
    const Index E = cols / N;
    x_.resize(input_dim(), E);
    h_.resize(H, E);
    y_.resize(out_dim_, cols);
    for (Index k = 0; k < nets_; ++k) {
      for (Index e = 0; e < E; ++e) {
        x_.col(e) = obs.col(e * N + k);
        h_.col(e) = hidden.col(e * N + k);
      }
      const Matrix& y = net_.step(parameters(theta, k), x_, h_, cache_);
      for (Index e = 0; e < E; ++e) {
        y_.col(e * N + k) = y.col(e);
        hidden.col(e * N + k) = h_.col(e);
      }
    }
    return y_;
  }
  /// Recurrent actors: samples discrete actions from `step` (advancing `hidden`), with log-probs.
  void sample(const Vector& theta, const Matrix& obs, const FlagMatrix& masks, Matrix& hidden, Rng& rng,
              VectorI& actions, Vector& log_probs)
    requires kRecurrent
  {
    cat_.compute(step(theta, obs, hidden), masks);
    actions.resize(obs.cols());
    log_probs.resize(obs.cols());
    cat_.sample(rng, actions);
    cat_.log_prob(actions, log_probs);
  }
  /// Recurrent actors: the most probable available action from `step` (advancing `hidden`).
  void greedy(const Vector& theta, const Matrix& obs, const FlagMatrix& masks, Matrix& hidden, VectorI& actions)
    requires kRecurrent
  {
    cat_.compute(step(theta, obs, hidden), masks);
    actions.resize(obs.cols());
    cat_.greedy(actions);
  }

  /// Samples discrete actions (masked categorical) for rollout columns, with their log-probs.
  void sample(const Vector& theta, const Matrix& obs, const FlagMatrix& masks, Rng& rng, VectorI& actions,
              Vector& log_probs)
    requires(!kRecurrent)
  {
    cat_.compute(forward(theta, obs), masks);
    actions.resize(obs.cols());
    log_probs.resize(obs.cols());
    cat_.sample(rng, actions);
    cat_.log_prob(actions, log_probs);
  }
  /// The most probable available discrete action per column.
  void greedy(const Vector& theta, const Matrix& obs, const FlagMatrix& masks, VectorI& actions)
    requires(!kRecurrent)
  {
    cat_.compute(forward(theta, obs), masks);
    actions.resize(obs.cols());
    cat_.greedy(actions);
  }
  /// Samples raw Gaussian actions (`action_dim × E·N`, unclipped) and their log-densities.
  void sample(const Vector& theta, const Matrix& obs, Rng& rng, Matrix& actions, Vector& log_probs)
    requires(!kRecurrent)
  {
    REMARL_CHECK(has_log_std(), "remarl::MultiAgentActor::sample: this actor is deterministic (spec.log_std = "
                 "false) and has no Gaussian to sample; add exploration noise to forward()'s actions instead");
    const Matrix& mean = forward(theta, obs);
    actions.resize(spec_.action_dim, obs.cols());
    log_probs.resize(obs.cols());
    if (spec_.shared) {
      const auto ls = log_std(theta, 0);
      nn::Gaussian::sample(mean, ls, rng, actions);
      nn::Gaussian::log_prob(mean, ls, actions, log_probs);
      return;
    }
    for (Index c = 0; c < obs.cols(); ++c) {  // one log σ per agent
      const auto ls = log_std(theta, c % spec_.num_agents);
      nn::Gaussian::sample(mean.col(c), ls, rng, actions.col(c));
      nn::Gaussian::log_prob(mean.col(c), ls, actions.col(c), log_probs.segment(c, 1));
    }
  }
  /// The Gaussian means (greedy continuous actions).
  void greedy(const Vector& theta, const Matrix& obs, Matrix& actions)
    requires(!kRecurrent)
  {
    actions = forward(theta, obs);
  }

 private:
  static Index input_dim_of(const MultiAgentActorSpec& s) noexcept {
    return s.obs_dim + (s.shared && s.agent_id ? s.num_agents : 0);
  }
  static Index output_dim_of(const MultiAgentActorSpec& s) noexcept {
    return s.n_actions > 0 ? s.n_actions : s.action_dim;
  }
  static void check_spec(const MultiAgentActorSpec& spec) {
    REMARL_CHECK(spec.num_agents >= 1 && spec.obs_dim >= 1 && (spec.n_actions > 0) != (spec.action_dim > 0),
                 "remarl::MultiAgentActor: num_agents ", spec.num_agents, ", obs_dim ", spec.obs_dim, ", n_actions ",
                 spec.n_actions, ", action_dim ", spec.action_dim,
                 ", expected num_agents, obs_dim >= 1 and exactly one of n_actions, action_dim > 0");
  }

  MultiAgentActorSpec spec_;
  Index nets_, out_dim_;
  Net net_;
  Index net_params_;
  // Rollout workspaces.
  Matrix x_, y_, h_;
  typename Net::Cache cache_;
  nn::Categorical cat_;
};

/// The actors on remarl's MLP (the default network).
using MultiAgentActor = BasicMultiAgentActor<nn::Mlp>;

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_MULTI_AGENT_ACTOR_HPP
