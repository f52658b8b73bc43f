// remarl/concepts/multi_agent_env.hpp — the batched multi-agent environment contract.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CONCEPTS_MULTI_AGENT_ENV_HPP
#define REMARL_CONCEPTS_MULTI_AGENT_ENV_HPP

#include <concepts>
#include <cstdint>

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A batched environment steps `num_envs()` independent copies of a game with `num_agents()`
/// agents each, writing into matrices it allocated once (no allocation per step).
///
/// Layout (column-major, one column a sample):
///  - agent columns: column `e * num_agents() + i` is agent `i` of copy `e`;
///  - `observations()`   obs_dim   × (num_envs·num_agents)
///  - `state()`          state_dim × num_envs (the centralised critic's input)
///  - `rewards()`        num_agents × num_envs (cooperative games repeat the team reward)
///  - `terminated()`, `truncated()`  num_envs flags of the step just taken
///  - `success()`        num_envs flags, meaningful where the copy just ended (e.g. SMAX win)
///  - `agent_active()`   (num_envs·num_agents) flags: 0 for dead / absent agents, whose
///                       actions are ignored and which contribute no loss
///  - `final_observations()`, `final_state()`: where a copy just ended, its last observation
///    and state before the automatic reset (to bootstrap V on truncation); other columns
///    are unspecified.
/// After `step`, a copy that ended has already been reset: `observations()` and `state()`
/// show the first step of its next episode. `reset(seed)` restarts every copy; copy `e`
/// draws its randomness from `Rng::stream(seed, e)` only, so results are independent of the
/// number of threads.

/// Sizes of the batch and of its spaces.
template <class E>
concept HasBatchShape = requires(const E& e) {
  { e.num_envs() } -> std::convertible_to<Index>;
  { e.num_agents() } -> std::convertible_to<Index>;
  { e.obs_dim() } -> std::convertible_to<Index>;
  { e.state_dim() } -> std::convertible_to<Index>;
};

/// `reset(seed)` restarts every copy deterministically from one 64-bit seed.
template <class E>
concept HasBatchReset = requires(E& e, std::uint64_t seed) { e.reset(seed); };

/// `step(actions)` advances every copy by one environment step (with auto-reset).
template <class E>
concept HasBatchStep = requires(E& e, const typename E::Actions& actions) { e.step(actions); };

/// Read access to the matrices written by `reset` and `step`.
template <class E>
concept HasBatchOutputs = requires(const E& e) {
  { e.observations() } -> std::convertible_to<const Matrix&>;
  { e.state() } -> std::convertible_to<const Matrix&>;
  { e.rewards() } -> std::convertible_to<const Matrix&>;
  { e.terminated() } -> std::convertible_to<const Flags&>;
  { e.truncated() } -> std::convertible_to<const Flags&>;
  { e.success() } -> std::convertible_to<const Flags&>;
  { e.agent_active() } -> std::convertible_to<const Flags&>;
  { e.final_observations() } -> std::convertible_to<const Matrix&>;
  { e.final_state() } -> std::convertible_to<const Matrix&>;
};

/// Any batched multi-agent environment (OnPolicyRunner and evaluate_episodes need only this).
template <class E>
concept MultiAgentEnv = HasBatchShape<E> && HasBatchReset<E> && HasBatchStep<E> && HasBatchOutputs<E>;

/// Discrete actions: `Actions` is a VectorI of length num_envs·num_agents (agent-column order)
/// and `action_masks()` is n_actions × (num_envs·num_agents), 1 where the action is available.
template <class E>
concept DiscreteMultiAgentEnv = MultiAgentEnv<E> && std::same_as<typename E::Actions, VectorI> &&
                                requires(const E& e) {
                                  { e.n_actions() } -> std::convertible_to<Index>;
                                  { e.action_masks() } -> std::convertible_to<const FlagMatrix&>;
                                };

/// Continuous actions: `Actions` is an action_dim × (num_envs·num_agents) Matrix with entries
/// in [-1, 1] (the environment rescales to its actuators).
template <class E>
concept ContinuousMultiAgentEnv = MultiAgentEnv<E> && std::same_as<typename E::Actions, Matrix> &&
                                  requires(const E& e) {
                                    { e.action_dim() } -> std::convertible_to<Index>;
                                  };

/// The first requirement of `MultiAgentEnv` that E misses, as ONE static_assert stating the
/// expected member; true when E models MultiAgentEnv. Write
/// `static_assert(remarl::check_multi_agent_env<MyEnv>());` next to an environment.
template <class E>
consteval bool check_multi_agent_env() {
  if constexpr (!HasBatchShape<E>) {
    static_assert(HasBatchShape<E>,
                  "remarl::MultiAgentEnv: the environment needs `Index num_envs() const`, `Index num_agents() "
                  "const`, `Index obs_dim() const` and `Index state_dim() const`");
  } else if constexpr (!requires { typename E::Actions; }) {
    static_assert(HasBatchStep<E>,
                  "remarl::MultiAgentEnv: the environment needs a nested type `Actions` (VectorI for discrete "
                  "actions, Matrix for continuous ones)");
  } else if constexpr (!HasBatchReset<E>) {
    static_assert(HasBatchReset<E>, "remarl::MultiAgentEnv: reset must be callable as `void reset(std::uint64_t seed)`");
  } else if constexpr (!HasBatchStep<E>) {
    static_assert(HasBatchStep<E>,
                  "remarl::MultiAgentEnv: step must be callable as `void step(const Actions& actions)` (all copies "
                  "at once, auto-resetting the copies that end)");
  } else if constexpr (!requires(const E& e) {
                         { e.observations() } -> std::convertible_to<const Matrix&>;
                         { e.state() } -> std::convertible_to<const Matrix&>;
                         { e.rewards() } -> std::convertible_to<const Matrix&>;
                       }) {
    static_assert(HasBatchOutputs<E>,
                  "remarl::MultiAgentEnv: the environment needs `const Matrix& observations() const`, `const Matrix& "
                  "state() const` and `const Matrix& rewards() const`");
  } else if constexpr (!requires(const E& e) {
                         { e.terminated() } -> std::convertible_to<const Flags&>;
                         { e.truncated() } -> std::convertible_to<const Flags&>;
                         { e.success() } -> std::convertible_to<const Flags&>;
                         { e.agent_active() } -> std::convertible_to<const Flags&>;
                       }) {
    static_assert(HasBatchOutputs<E>,
                  "remarl::MultiAgentEnv: the environment needs `const Flags& terminated() const`, `truncated()`, "
                  "`success()` and `agent_active()` (each const, returning const Flags&)");
  } else if constexpr (!HasBatchOutputs<E>) {
    static_assert(HasBatchOutputs<E>,
                  "remarl::MultiAgentEnv: the environment needs `const Matrix& final_observations() const` and "
                  "`const Matrix& final_state() const` (a finished copy's last observation and state before its "
                  "automatic reset; envs/single_env_adapter.hpp manages them for a single-copy environment)");
  }
  return MultiAgentEnv<E>;
}

}  // namespace remarl

#endif  // REMARL_CONCEPTS_MULTI_AGENT_ENV_HPP
