// Concept tests: the types that must model remarl's concepts do, and near-misses do not.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>
#include <vector>

#include "remarl/concepts/learner.hpp"
#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/envs/meetup_re.hpp"
#include "remarl/recursion.hpp"

namespace {

using V = Eigen::VectorXf;

// A complete learner over a flat vector, then one near-miss per member.
struct Full {
  using State = V;
  using Policies = V;
  const State& state() const;
  void restore(const State&);
  const Policies& policies() const;
  void update(const Policies&);
};
struct NoUpdate {
  using State = V;
  using Policies = V;
  const State& state() const;
  void restore(const State&);
  const Policies& policies() const;
};
struct NoRestore {
  using State = V;
  using Policies = V;
  const State& state() const;
  const Policies& policies() const;
  void update(const Policies&);
};
struct NoStateType {
  using Policies = V;
  const V& state() const;
  void restore(const V&);
  const Policies& policies() const;
  void update(const Policies&);
};
struct NoPolicies {
  using State = V;
  const State& state() const;
  void restore(const State&);
  void update(const V&);
};
struct StateNotConst {  // state() must be callable on a const learner
  using State = V;
  using Policies = V;
  const State& state();
  void restore(const State&);
  const Policies& policies() const;
  void update(const Policies&);
};
struct UpdateWrongArgument {  // update takes something that is not Policies
  using State = V;
  using Policies = V;
  const State& state() const;
  void restore(const State&);
  const Policies& policies() const;
  void update(int);
};
struct Opaque {};
struct NoDistance {  // a Learner whose Policies has no distance: Recursion rejects it
  using State = Opaque;
  using Policies = Opaque;
  const State& state() const;
  void restore(const State&);
  const Policies& policies() const;
  void update(const Policies&);
};

}  // namespace

// Positives.
static_assert(remarl::Learner<Full>);
static_assert(remarl::HasPolicyDistance<Full>);
static_assert(remarl::Learner<remarl::envs::MeetUpLearner>);
static_assert(remarl::HasDefaultDistance<remarl::envs::MeetUpLearner>);
// A Recursion is itself a Learner (same State and Policies), with a member distance.
static_assert(remarl::Learner<remarl::envs::MeetUpReGa>);
static_assert(remarl::Learner<remarl::Recursion<remarl::Dynamic, Full>>);
static_assert(remarl::HasMemberDistance<remarl::Recursion<3, Full>>);
static_assert(std::is_same_v<remarl::envs::MeetUpReGa::Policies, Eigen::Vector2d>);
static_assert(std::is_same_v<remarl::envs::MeetUpReGa::LevelStats, remarl::envs::MeetUpLearner::Stats>);
static_assert(std::is_same_v<remarl::Recursion<2, Full>::LevelStats, std::monostate>);

// Negatives: each named sub-concept catches its own missing member.
static_assert(!remarl::Learner<NoUpdate> && !remarl::HasUpdate<NoUpdate> && remarl::HasRestore<NoUpdate>);
static_assert(!remarl::Learner<NoRestore> && !remarl::HasRestore<NoRestore> && remarl::HasUpdate<NoRestore>);
static_assert(!remarl::Learner<NoStateType> && !remarl::HasState<NoStateType>);
static_assert(!remarl::Learner<NoPolicies> && !remarl::HasPolicies<NoPolicies>);
static_assert(!remarl::Learner<StateNotConst> && !remarl::HasState<StateNotConst>);
static_assert(!remarl::Learner<UpdateWrongArgument> && !remarl::HasUpdate<UpdateWrongArgument>);
static_assert(!remarl::Learner<int>);
static_assert(remarl::Learner<NoDistance> && !remarl::HasPolicyDistance<NoDistance>);
static_assert(!remarl::HasBeginUpdate<Full> && !remarl::HasEndUpdate<Full>);
// The Meet-up game is a closed-form game, not a batched environment.
static_assert(!remarl::MultiAgentEnv<remarl::envs::MeetUp>);

TEST_CASE("Concept checks compile (static_asserts above)", "[unit][concepts]") { SUCCEED(); }
