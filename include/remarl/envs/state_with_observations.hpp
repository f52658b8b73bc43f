// remarl/envs/state_with_observations.hpp — a richer centralised state: [state ; every agent's observation].
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_STATE_WITH_OBSERVATIONS_HPP
#define REMARL_ENVS_STATE_WITH_OBSERVATIONS_HPP

#include <cstdint>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Wraps a batched environment so that its global state is the environment's own state
/// followed by the observations of all its agents, in agent order:
/// `state_dim() = env.state_dim() + num_agents · obs_dim`, column e =
/// [state_e ; o_{e,0} ; … ; o_{e,N−1}]. Everything else (observations, rewards, masks, flags)
/// is the wrapped environment's.
///
/// What for: a centralised critic V(s) on a state that also carries what the agents see but
/// the state leaves out — in SMAX the units' last moves and attack targets, which tell who is
/// being shot (MAPPO's "agent-specific global state", Yu et al. 2022, §4, in its
/// concatenated form). The actors are unchanged, so execution stays decentralised.
///
/// Holds a reference to `env` (which must outlive it) and copies after every reset and step:
/// (state_dim + N·obs_dim) × num_envs floats, into matrices allocated once.
/// @code
/// remarl::envs::Smax smax("3m", 64);
/// remarl::StateWithObservations env(smax);   // env.state_dim() == 72 + 3 * 75
/// remarl::OnPolicyRunner runner(env, 128, seed);
/// @endcode
template <MultiAgentEnv Env>
class StateWithObservations {
 public:
  using Actions = typename Env::Actions;

  explicit StateWithObservations(Env& env) : env_(env) {
    const Index rows = env.state_dim() + env.num_agents() * env.obs_dim();
    state_.setZero(rows, env.num_envs());
    final_state_.setZero(rows, env.num_envs());
    fill(state_, env_.state(), env_.observations());
  }

  [[nodiscard]] Index num_envs() const { return env_.num_envs(); }
  [[nodiscard]] Index num_agents() const { return env_.num_agents(); }
  [[nodiscard]] Index obs_dim() const { return env_.obs_dim(); }
  [[nodiscard]] Index state_dim() const { return state_.rows(); }
  [[nodiscard]] Index n_actions() const
    requires requires(const Env& e) { e.n_actions(); }
  {
    return env_.n_actions();
  }
  [[nodiscard]] Index action_dim() const
    requires requires(const Env& e) { e.action_dim(); }
  {
    return env_.action_dim();
  }

  void reset(std::uint64_t seed) {
    env_.reset(seed);
    fill(state_, env_.state(), env_.observations());
  }
  void step(const Actions& actions) {
    env_.step(actions);
    fill(state_, env_.state(), env_.observations());
    // Only copies that just ended have a meaningful final state (the concept's contract).
    const Flags& term = env_.terminated();
    const Flags& trunc = env_.truncated();
    for (Index e = 0; e < num_envs(); ++e)
      if (term(e) || trunc(e)) fill_column(final_state_, e, env_.final_state(), env_.final_observations());
  }

  [[nodiscard]] const Matrix& observations() const { return env_.observations(); }
  [[nodiscard]] const Matrix& state() const noexcept { return state_; }
  [[nodiscard]] const Matrix& rewards() const { return env_.rewards(); }
  [[nodiscard]] const Flags& terminated() const { return env_.terminated(); }
  [[nodiscard]] const Flags& truncated() const { return env_.truncated(); }
  [[nodiscard]] const Flags& success() const { return env_.success(); }
  [[nodiscard]] const Flags& agent_active() const { return env_.agent_active(); }
  [[nodiscard]] const Matrix& final_observations() const { return env_.final_observations(); }
  [[nodiscard]] const Matrix& final_state() const noexcept { return final_state_; }
  [[nodiscard]] const FlagMatrix& action_masks() const
    requires requires(const Env& e) { e.action_masks(); }
  {
    return env_.action_masks();
  }

  /// The wrapped environment.
  [[nodiscard]] Env& base() noexcept { return env_; }

 private:
  void fill(Matrix& out, const Matrix& state, const Matrix& obs) const {
    for (Index e = 0; e < num_envs(); ++e) fill_column(out, e, state, obs);
  }
  void fill_column(Matrix& out, Index e, const Matrix& state, const Matrix& obs) const {
    const Index S = env_.state_dim(), O = env_.obs_dim(), N = env_.num_agents();
    out.col(e).head(S) = state.col(e);
    for (Index i = 0; i < N; ++i) out.col(e).segment(S + i * O, O) = obs.col(e * N + i);
  }

  Env& env_;
  Matrix state_, final_state_;
};

}  // namespace remarl

#endif  // REMARL_ENVS_STATE_WITH_OBSERVATIONS_HPP
