// python/src/meetup_batch.hpp — the Meet-up game (envs/meetup.hpp) as a batched one-step env.
// SPDX-License-Identifier: MIT
#ifndef REMARL_PYTHON_MEETUP_BATCH_HPP
#define REMARL_PYTHON_MEETUP_BATCH_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/envs/meetup.hpp"

namespace remarl_python {

/// `num_envs` copies of the paper's Meet-up game (appendix B) as a MultiAgentEnv with continuous
/// actions, for `remarl.make("meetup")`: two agents, one step per episode. Agent i's action
/// a_i in [-1, 1] (clamped) is the angle theta_i = pi * a_i of its first move; every copy ends
/// (terminated) after that step and restarts. Observation of agent i: (iota_i, iota_-i), the two
/// start positions, own first (4 floats); state: (iota_1, iota_2). Team reward J_1 + J_2
/// (eq. 39; 0 at the Nash equilibrium, negative elsewhere). The game is deterministic, so seeds
/// change nothing.
class MeetupBatch {
 public:
  using Actions = remarl::Matrix;

  explicit MeetupBatch(remarl::Index num_envs) : num_envs_(num_envs) {
    REMARL_CHECK(num_envs >= 1, "remarl.make: num_envs = ", num_envs, " is invalid for 'meetup'; expected >= 1");
    const auto& s1 = game_.start(0);
    const auto& s2 = game_.start(1);
    obs_.resize(4, 2 * num_envs);
    state_.resize(4, num_envs);
    for (remarl::Index e = 0; e < num_envs; ++e) {
      obs_.col(2 * e) << float(s1.x()), float(s1.y()), float(s2.x()), float(s2.y());
      obs_.col(2 * e + 1) << float(s2.x()), float(s2.y()), float(s1.x()), float(s1.y());
      state_.col(e) << float(s1.x()), float(s1.y()), float(s2.x()), float(s2.y());
    }
    rewards_.setZero(2, num_envs);
    terminated_.setZero(num_envs);
    truncated_.setZero(num_envs);
    success_.setZero(num_envs);
    active_.setOnes(2 * num_envs);
  }

  [[nodiscard]] remarl::Index num_envs() const noexcept { return num_envs_; }
  [[nodiscard]] remarl::Index num_agents() const noexcept { return 2; }
  [[nodiscard]] remarl::Index obs_dim() const noexcept { return 4; }
  [[nodiscard]] remarl::Index state_dim() const noexcept { return 4; }
  [[nodiscard]] remarl::Index action_dim() const noexcept { return 1; }

  void reset(std::uint64_t /*seed*/) {
    rewards_.setZero();
    terminated_.setZero();
  }

  void step(const Actions& a) {
    remarl::check_shape(a, 1, 2 * num_envs_, "remarl::MeetupBatch::step", "actions", "1 x (num_envs * 2)");
    for (remarl::Index e = 0; e < num_envs_; ++e) {
      const double t1 = std::numbers::pi * std::clamp(double(a(0, 2 * e)), -1.0, 1.0);
      const double t2 = std::numbers::pi * std::clamp(double(a(0, 2 * e + 1)), -1.0, 1.0);
      const float r = static_cast<float>(game_.team_objective(remarl::envs::MeetUp::Vector2(t1, t2)));
      rewards_.col(e).setConstant(r);
    }
    terminated_.setOnes();
  }

  [[nodiscard]] const remarl::Matrix& observations() const noexcept { return obs_; }
  [[nodiscard]] const remarl::Matrix& state() const noexcept { return state_; }
  [[nodiscard]] const remarl::Matrix& rewards() const noexcept { return rewards_; }
  [[nodiscard]] const remarl::Flags& terminated() const noexcept { return terminated_; }
  [[nodiscard]] const remarl::Flags& truncated() const noexcept { return truncated_; }
  [[nodiscard]] const remarl::Flags& success() const noexcept { return success_; }
  [[nodiscard]] const remarl::Flags& agent_active() const noexcept { return active_; }
  [[nodiscard]] const remarl::Matrix& final_observations() const noexcept { return obs_; }
  [[nodiscard]] const remarl::Matrix& final_state() const noexcept { return state_; }

 private:
  remarl::envs::MeetUp game_;
  remarl::Index num_envs_;
  remarl::Matrix obs_, state_, rewards_;
  remarl::Flags terminated_, truncated_, success_, active_;
};
static_assert(remarl::ContinuousMultiAgentEnv<MeetupBatch>);

}  // namespace remarl_python

#endif  // REMARL_PYTHON_MEETUP_BATCH_HPP
