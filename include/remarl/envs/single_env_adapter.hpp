// remarl/envs/single_env_adapter.hpp — a single-copy environment as remarl's batched, auto-resetting MultiAgentEnv.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_SINGLE_ENV_ADAPTER_HPP
#define REMARL_ENVS_SINGLE_ENV_ADAPTER_HPP

#include <Eigen/Core>
#include <concepts>
#include <cstdint>
#include <utility>
#include <vector>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What one step of a single copy reports (rewards are written separately).
struct EnvStep {
  bool terminated = false;  ///< the episode ended (a terminal state: no bootstrap)
  bool truncated = false;   ///< cut by a time limit (the learner bootstraps from the final observation)
  bool success = false;     ///< meaningful where the episode ended (e.g. a win)
};

/// ONE copy of a multi-agent game, written as a user writes a Gym-style environment; no batch,
/// no auto-reset, no final observations (BatchedEnv does those):
/// @code
/// struct MyGame {
///   Index num_agents() const; Index obs_dim() const; Index state_dim() const;
///   Index n_actions() const;        // discrete actions (a VectorI of N), or instead
///   // Index action_dim() const;    // continuous actions (an action_dim × N Matrix in [-1, 1])
///   void reset(Rng& rng);           // start an episode; its randomness from rng (the copy's stream)
///   void observe(Eigen::Ref<Matrix> obs, Eigen::Ref<Vector> state) const;  // obs_dim × N, state_dim
///   EnvStep step(const Eigen::Ref<const VectorI>& actions, Eigen::Ref<Vector> rewards, Rng& rng);  // N rewards
///   // optional: void action_masks(Eigen::Ref<FlagMatrix> m) const;  n_actions × N (default: all 1)
///   // optional: void agent_active(Eigen::Ref<Flags> a) const;       N (default: all 1)
/// };
/// @endcode
/// After `step`, `observe` shows the state the step reached, also when the episode ended there
/// (that is the final observation).
template <class G>
concept SingleCopyEnv = std::copy_constructible<G> && requires(G& g, const G& cg, Rng& rng, Eigen::Ref<Matrix> obs,
                                                               Eigen::Ref<Vector> state) {
  { cg.num_agents() } -> std::convertible_to<Index>;
  { cg.obs_dim() } -> std::convertible_to<Index>;
  { cg.state_dim() } -> std::convertible_to<Index>;
  g.reset(rng);
  cg.observe(obs, state);
} && (requires(G& g, const G& cg, const Eigen::Ref<const VectorI>& a, Eigen::Ref<Vector> r, Rng& rng) {
  { cg.n_actions() } -> std::convertible_to<Index>;
  { g.step(a, r, rng) } -> std::convertible_to<EnvStep>;
} || requires(G& g, const G& cg, const Eigen::Ref<const Matrix>& a, Eigen::Ref<Vector> r, Rng& rng) {
  { cg.action_dim() } -> std::convertible_to<Index>;
  { g.step(a, r, rng) } -> std::convertible_to<EnvStep>;
});

/// `num_envs` copies of a SingleCopyEnv as remarl's batched environment (concepts/multi_agent_env.hpp):
/// agent columns e·N + i, one step of every copy per `step`, and the auto-reset done here: where a
/// copy ended, `final_observations()` / `final_state()` hold what its step reached, then the copy
/// is reset and `observations()` / `state()` show its next episode's first step. Copy e draws from
/// `Rng::stream(seed, e)` alone (reset and every step), so runs repeat. `max_episode_steps` > 0
/// adds a time limit (truncated, unless the copy terminated at that step). Copies step one after
/// another on the calling thread; the matrices are allocated once.
template <SingleCopyEnv G>
class BatchedEnv {
 public:
  static constexpr bool kDiscrete = requires(const G& g) { g.n_actions(); };
  using Actions = std::conditional_t<kDiscrete, VectorI, Matrix>;

  /// @param prototype copied into every copy; @param num_envs >= 1 copies.
  BatchedEnv(const G& prototype, Index num_envs, Index max_episode_steps = 0)
      : BatchedEnv(std::vector<G>(static_cast<std::size_t>(checked(num_envs)), prototype), max_episode_steps) {}
  /// @param copies one game per copy (all of one shape).
  explicit BatchedEnv(std::vector<G> copies, Index max_episode_steps = 0)
      : copies_(std::move(copies)), max_steps_(max_episode_steps) {
    REMARL_CHECK(!copies_.empty(), "remarl::BatchedEnv: no copies, expected at least one");
    REMARL_CHECK(max_episode_steps >= 0, "remarl::BatchedEnv: max_episode_steps = ", max_episode_steps,
                 ", expected >= 0 (0: no time limit)");
    const G& g = copies_.front();
    for (const G& c : copies_)
      REMARL_CHECK(c.num_agents() == g.num_agents() && c.obs_dim() == g.obs_dim() && c.state_dim() == g.state_dim(),
                   "remarl::BatchedEnv: the copies differ in num_agents, obs_dim or state_dim");
    const Index E = num_envs(), N = num_agents(), cols = E * N;
    obs_.setZero(obs_dim(), cols);
    final_obs_.setZero(obs_dim(), cols);
    state_.setZero(state_dim(), E);
    final_state_.setZero(state_dim(), E);
    rewards_.setZero(N, E);
    terminated_.setZero(E);
    truncated_.setZero(E);
    success_.setZero(E);
    active_.setOnes(cols);
    if constexpr (kDiscrete) masks_.setOnes(g.n_actions(), cols);
    rng_.assign(copies_.size(), Rng(0));
    steps_.assign(copies_.size(), 0);
  }

  [[nodiscard]] Index num_envs() const noexcept { return static_cast<Index>(copies_.size()); }
  [[nodiscard]] Index num_agents() const { return copies_.front().num_agents(); }
  [[nodiscard]] Index obs_dim() const { return copies_.front().obs_dim(); }
  [[nodiscard]] Index state_dim() const { return copies_.front().state_dim(); }
  [[nodiscard]] Index n_actions() const
    requires kDiscrete
  {
    return copies_.front().n_actions();
  }
  [[nodiscard]] Index action_dim() const
    requires(!kDiscrete)
  {
    return copies_.front().action_dim();
  }
  /// Copy e's game (read-only).
  [[nodiscard]] const G& copy(Index e) const { return copies_.at(static_cast<std::size_t>(e)); }

  /// Restarts every copy; copy e from Rng::stream(seed, e).
  void reset(std::uint64_t seed) {
    for (Index e = 0; e < num_envs(); ++e) {
      rng_[static_cast<std::size_t>(e)] = Rng::stream(seed, static_cast<std::uint64_t>(e));
      start(e);
    }
    rewards_.setZero();
    terminated_.setZero();
    truncated_.setZero();
    success_.setZero();
  }

  /// One step of every copy (actions in agent-column order), then the auto-reset of those that ended.
  void step(const Actions& actions) {
    const Index N = num_agents();
    if constexpr (kDiscrete) {
      check_shape(actions, num_envs() * N, 1, "remarl::BatchedEnv::step", "actions", "num_envs*num_agents x 1");
    } else {
      check_shape(actions, action_dim(), num_envs() * N, "remarl::BatchedEnv::step", "actions",
                  "action_dim x num_envs*num_agents");
    }
    for (Index e = 0; e < num_envs(); ++e) {
      const auto ue = static_cast<std::size_t>(e);
      G& g = copies_[ue];
      EnvStep r;
      if constexpr (kDiscrete) {
        r = g.step(actions.segment(e * N, N), rewards_.col(e), rng_[ue]);
      } else {
        r = g.step(actions.middleCols(e * N, N), rewards_.col(e), rng_[ue]);
      }
      ++steps_[ue];
      const bool limit = max_steps_ > 0 && steps_[ue] >= max_steps_;
      terminated_(e) = r.terminated ? 1 : 0;
      truncated_(e) = !r.terminated && (r.truncated || limit) ? 1 : 0;
      success_(e) = r.success ? 1 : 0;
      observe(e);
      if (terminated_(e) || truncated_(e)) {
        final_obs_.middleCols(e * N, N) = obs_.middleCols(e * N, N);
        final_state_.col(e) = state_.col(e);
        start(e);
      }
    }
  }

  [[nodiscard]] const Matrix& observations() const noexcept { return obs_; }
  [[nodiscard]] const Matrix& state() const noexcept { return state_; }
  [[nodiscard]] const Matrix& rewards() const noexcept { return rewards_; }
  [[nodiscard]] const Flags& terminated() const noexcept { return terminated_; }
  [[nodiscard]] const Flags& truncated() const noexcept { return truncated_; }
  [[nodiscard]] const Flags& success() const noexcept { return success_; }
  [[nodiscard]] const Flags& agent_active() const noexcept { return active_; }
  [[nodiscard]] const Matrix& final_observations() const noexcept { return final_obs_; }
  [[nodiscard]] const Matrix& final_state() const noexcept { return final_state_; }
  [[nodiscard]] const FlagMatrix& action_masks() const noexcept
    requires kDiscrete
  {
    return masks_;
  }

 private:
  static Index checked(Index n) {
    REMARL_CHECK(n >= 1, "remarl::BatchedEnv: num_envs = ", n, ", expected >= 1");
    return n;
  }
  void start(Index e) {
    const auto ue = static_cast<std::size_t>(e);
    copies_[ue].reset(rng_[ue]);
    steps_[ue] = 0;
    observe(e);
  }
  /// Copies copy e's observation, state, masks and active flags into the batch.
  void observe(Index e) {
    const auto ue = static_cast<std::size_t>(e);
    const Index N = num_agents();
    const G& g = copies_[ue];
    g.observe(obs_.middleCols(e * N, N), state_.col(e));
    if constexpr (kDiscrete && requires(Eigen::Ref<FlagMatrix> m) { g.action_masks(m); }) {
      g.action_masks(masks_.middleCols(e * N, N));
    }
    if constexpr (requires(Eigen::Ref<Flags> a) { g.agent_active(a); }) g.agent_active(active_.segment(e * N, N));
  }

  std::vector<G> copies_;
  Index max_steps_;
  Matrix obs_, final_obs_, state_, final_state_, rewards_;
  Flags terminated_, truncated_, success_, active_;
  FlagMatrix masks_;
  std::vector<Rng> rng_;
  std::vector<Index> steps_;
};

}  // namespace remarl

#endif  // REMARL_ENVS_SINGLE_ENV_ADAPTER_HPP
