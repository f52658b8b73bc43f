// examples/common/mujoco_env.hpp — the MuJoCo family's registration: declaration and construction.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_COMMON_MUJOCO_ENV_HPP
#define REMARL_EXAMPLES_COMMON_MUJOCO_ENV_HPP

#include <memory>

#include "env_families.hpp"
#include "remarl/mujoco.hpp"  // needs libmujoco: link remarl::mujoco

namespace remarl_examples {

/// The "mujoco" family (EnvFactory): batched copies of one multi-agent MuJoCo task (MaMuJoCo
/// joint partitions). Used by remarl-env and by remarl-train plug-ins that train on MuJoCo.
struct MujocoEnvFactory {
  using Env = remarl::envs::MultiAgentMujoco;
  using Options = remarl::envs::MujocoOptions;

  [[nodiscard]] static EnvFamily family() { return mujoco_env_family(); }

  /// `request.copies` copies of task `request.task`, reset from `request.seed`.
  [[nodiscard]] static std::unique_ptr<Env> make(const EnvRequest<Options>& request) {
    auto env = std::make_unique<Env>(request.task, request.copies, request.options, request.pool);
    env->reset(request.seed);
    return env;
  }
};
static_assert(EnvFactory<MujocoEnvFactory>);

}  // namespace remarl_examples

#endif  // REMARL_EXAMPLES_COMMON_MUJOCO_ENV_HPP
