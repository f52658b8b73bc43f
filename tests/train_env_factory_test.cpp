// Tests of the shared environment-family registration (examples/common/smax_env.hpp), which
// remarl-train's plug-ins and remarl-env both construct their environments with.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <algorithm>

#include "../examples/common/smax_env.hpp"
#include "remarl/core/parallel.hpp"

using remarl_examples::SmaxEnvFactory;

TEST_CASE("SmaxEnvFactory: declaration and construction in one registration", "[unit][train]") {
  const auto family = SmaxEnvFactory::family();
  CHECK(family.prefix == "smax");
  const auto tasks = family.tasks();
  CHECK(std::find(tasks.begin(), tasks.end(), "3m") != tasks.end());

  SECTION("make builds the copies and resets them from the seed, as constructing and resetting does") {
    remarl::ThreadPool pool(2);
    const auto env = SmaxEnvFactory::make({.task = "3m", .copies = 3, .seed = 11, .pool = &pool});
    remarl::envs::Smax direct("3m", 3);
    direct.reset(11);
    REQUIRE(env->num_envs() == 3);
    CHECK(env->observations() == direct.observations());
    CHECK(env->state() == direct.state());
    remarl::envs::Smax other("3m", 3);
    other.reset(12);
    CHECK(env->state() != other.state());  // the seed reaches the copies
  }

  SECTION("the family's options reach the environment") {
    remarl::envs::SmaxOptions options;
    options.auto_reset = false;
    const auto env = SmaxEnvFactory::make({.task = "2s3z", .copies = 1, .options = options});
    CHECK(env->n_allies() == 5);
    CHECK_FALSE(env->options().auto_reset);
  }

  SECTION("an unknown map is the environment's own error") {
    CHECK_THROWS_AS(SmaxEnvFactory::make({.task = "99m"}), remarl::Error);
  }
}
