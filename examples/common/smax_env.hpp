// examples/common/smax_env.hpp — the SMAX family's registration: declaration and construction.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_COMMON_SMAX_ENV_HPP
#define REMARL_EXAMPLES_COMMON_SMAX_ENV_HPP

#include <memory>

#include "env_families.hpp"
#include "remarl/envs/smax.hpp"

namespace remarl_examples {

/// The "smax" family (EnvFactory): batched SMAX copies of one map against the heuristic enemy.
/// Used by remarl-train's plug-ins (training, evaluation and replay envs) and by remarl-env.
struct SmaxEnvFactory {
  using Env = remarl::envs::Smax;
  using Options = remarl::envs::SmaxOptions;

  [[nodiscard]] static EnvFamily family() { return smax_env_family(); }

  /// `request.copies` copies of map `request.task`, reset from `request.seed`.
  [[nodiscard]] static std::unique_ptr<Env> make(const EnvRequest<Options>& request) {
    auto env = std::make_unique<Env>(request.task, request.copies, request.options, request.pool);
    env->reset(request.seed);
    return env;
  }
};
static_assert(EnvFactory<SmaxEnvFactory>);

}  // namespace remarl_examples

#endif  // REMARL_EXAMPLES_COMMON_SMAX_ENV_HPP
