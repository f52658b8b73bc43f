// ShardedEnv<Smax> (train/sharded_env.hpp): two ranks of 2 copies each (SmaxOptions::first_copy)
// give, on every rank and every step, the outputs of one Smax of 4 copies.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <vector>

#include "remarl/envs/smax.hpp"
#include "remarl/train/sharded_env.hpp"
#include "thread_communicator.hpp"

namespace smax_sharded_test {

using remarl::Index;

// Valid actions for every column from the masks: a uniform pick, or the first available one.
remarl::VectorI pick(const remarl::FlagMatrix& masks, remarl::Rng& rng) {
  remarl::VectorI a(masks.cols());
  for (Index j = 0; j < masks.cols(); ++j) {
    auto k = static_cast<Index>(rng.below(static_cast<std::uint64_t>(masks.rows())));
    if (masks(k, j) == 0)
      for (k = 0; k < masks.rows() && masks(k, j) == 0; ++k) {
      }
    a(j) = static_cast<int>(k);
  }
  return a;
}

struct Trace {
  std::vector<remarl::Matrix> obs, state, rewards, final_obs;
  std::vector<remarl::Flags> term, trunc, succ, active;
  std::vector<remarl::FlagMatrix> masks;
  template <class Env>
  void add(const Env& e) {
    obs.push_back(e.observations());
    state.push_back(e.state());
    rewards.push_back(e.rewards());
    term.push_back(e.terminated());
    trunc.push_back(e.truncated());
    succ.push_back(e.success());
    active.push_back(e.agent_active());
    masks.push_back(e.action_masks());
    // Final observations are defined for the copies that ended at this step.
    remarl::Matrix f = remarl::Matrix::Zero(e.obs_dim(), e.num_envs() * e.num_agents());
    for (Index c = 0; c < e.num_envs(); ++c)
      if (e.terminated()(c) || e.truncated()(c))
        f.middleCols(c * e.num_agents(), e.num_agents()) =
            e.final_observations().middleCols(c * e.num_agents(), e.num_agents());
    final_obs.push_back(f);
  }
  bool operator==(const Trace&) const = default;
};

template <class Env>
Trace play(Env& env, int steps) {
  Trace t;
  env.reset(11);
  remarl::Rng rng(5);
  t.add(env);
  for (int s = 0; s < steps; ++s) {
    env.step(pick(env.action_masks(), rng));
    t.add(env);
  }
  return t;
}

TEST_CASE("ShardedEnv of 2 ranks x 2 SMAX copies equals one SMAX of 4 copies", "[unit][smax][mpi]") {
  remarl::envs::SmaxOptions o;
  o.max_steps = 7;  // truncations (final observations) within the trace
  remarl::envs::Smax whole("3m", 4, o);
  const Trace want = play(whole, 30);
  Index ended = 0;
  for (const auto& f : want.trunc) ended += f.cast<Index>().sum();
  REQUIRE(ended >= 4);
  std::vector<Trace> got(2);
  std::vector<Index> copies(2);
  remarl_test::ThreadCommunicator::run(2, [&](remarl::Communicator& c) {
    remarl::envs::SmaxOptions mine = o;
    mine.first_copy = 2 * c.rank();
    remarl::envs::Smax local("3m", 2, mine);
    remarl::ShardedEnv<remarl::envs::Smax> env(local, c);
    copies[static_cast<std::size_t>(c.rank())] = env.num_envs();
    got[static_cast<std::size_t>(c.rank())] = play(env, 30);
  });
  CHECK(copies == std::vector<Index>{4, 4});
  CHECK(got[0] == want);
  CHECK(got[1] == want);
}

TEST_CASE("ShardedEnv of one rank is the env itself", "[unit][smax][mpi]") {
  remarl::envs::Smax local("3m", 3);
  remarl::SingleProcessCommunicator one;
  remarl::ShardedEnv<remarl::envs::Smax> env(local, one);
  CHECK(&env.observations() == &local.observations());
  CHECK(env.num_envs() == 3);
  CHECK(env.bytes_per_step() == 0);
}

}  // namespace smax_sharded_test
