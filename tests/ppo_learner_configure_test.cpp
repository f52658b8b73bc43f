// remarl::Configure (core/configure.hpp): a PpoConfig set field by field in any order equals the
// designated-initializer one, and build() validates.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include "remarl/algorithms/ppo_learner.hpp"
#include "remarl/core/configure.hpp"
#include "remarl/core/error.hpp"

using remarl::PpoConfig;

TEST_CASE("Configure sets PpoConfig fields in any order and validates on build", "[unit][algo]") {
  const PpoConfig designated{.num_agents = 3, .obs_dim = 8, .state_dim = 12, .n_actions = 5, .hidden = {32},
                             .lr = 1e-3, .seed = 9};
  // Reverse declaration order, which a designated initializer rejects.
  const PpoConfig named = remarl::Configure<PpoConfig>()
                              .set(&PpoConfig::seed, 9)
                              .set(&PpoConfig::lr, 1e-3)
                              .set(&PpoConfig::hidden, std::vector<remarl::Index>{32})
                              .set(&PpoConfig::n_actions, 5)
                              .set(&PpoConfig::state_dim, 12)
                              .set(&PpoConfig::obs_dim, 8)
                              .set(&PpoConfig::num_agents, 3)
                              .build();
  CHECK(named.num_agents == designated.num_agents);
  CHECK(named.obs_dim == designated.obs_dim);
  CHECK(named.state_dim == designated.state_dim);
  CHECK(named.n_actions == designated.n_actions);
  CHECK(named.hidden == designated.hidden);
  CHECK(named.lr == designated.lr);
  CHECK(named.seed == designated.seed);
  CHECK(named.num_envs == designated.num_envs);  // untouched fields keep their defaults
  // build() runs PpoConfig::validate: neither discrete nor continuous actions.
  CHECK_THROWS_AS(remarl::Configure<PpoConfig>(designated).set(&PpoConfig::n_actions, 0).build(), remarl::Error);
}
