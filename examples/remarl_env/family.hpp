// examples/remarl_env/family.hpp — what each environment family of remarl-env implements.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_REMARL_ENV_FAMILY_HPP
#define REMARL_EXAMPLES_REMARL_ENV_FAMILY_HPP

#include <cstdint>
#include <string>
#include <vector>

#include "../common/env_families.hpp"

namespace remarl_env {

/// Parsed command line, shared by every family.
struct Options {
  bool info = false;              ///< --info: print one JSON object describing the task
  long random_episodes = 0;       ///< --random-episodes N: run N episodes of a uniform random policy
  std::uint64_t seed = 0;         ///< --seed S
  std::string record;             ///< --record FILE: record one random episode as JSON Lines
  int threads = 1;                ///< --threads T
  long num_envs = 64;             ///< --num-envs: batch size used by --random-episodes
};

/// One family ("smax", "mujoco"): its declaration (prefix, description, task names) and
/// remarl-env's entry point. Both the declaration and the construction of the family's
/// environments come from its EnvFactory (examples/common/smax_env.hpp, mujoco_env.hpp), shared
/// with remarl-train. `run` returns the exit code; it is only called with a task from `info.tasks()`.
struct Family {
  remarl_examples::EnvFamily info;
  int (*run)(const std::string& task, const Options& options);
};

#ifdef REMARL_ENV_HAVE_SMAX
Family smax_family();
#endif
#ifdef REMARL_ENV_HAVE_MUJOCO
Family mujoco_family();
#endif

}  // namespace remarl_env

#endif  // REMARL_EXAMPLES_REMARL_ENV_FAMILY_HPP
