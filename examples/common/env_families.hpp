// examples/common/env_families.hpp — the bundled environment families, declared once for every program.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_COMMON_ENV_FAMILIES_HPP
#define REMARL_EXAMPLES_COMMON_ENV_FAMILIES_HPP

#include <concepts>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/types.hpp"
#include "remarl/envs/mujoco/tasks.hpp"  // task names only: no <mujoco/mujoco.h>
#include "remarl/envs/smax/scenario.hpp"

namespace remarl_examples {

/// An environment family: the prefix before ':' in FAMILY:TASK, a one-line description and its
/// task names. remarl-train registers the families it has algorithms for, remarl-env those it
/// was built with; both take them from the functions below, so a family is declared once.
struct EnvFamily {
  std::string prefix;
  std::string description;
  std::function<std::vector<std::string>()> tasks;
  /// Whether its episodes can be won (SMAX) or only scored (MuJoCo): progress lines print a win
  /// rate only for the former.
  bool wins = true;
};

/// What a program asks an environment family for (see EnvFactory): `copies` batched copies of
/// `task` with the family's `options`, reset from `seed`, stepping on `pool` (null: the calling
/// thread). The task must be one of the family's `tasks()` (check it with parse_env_spec).
template <class Options>
struct EnvRequest {
  std::string task;
  remarl::Index copies = 1;
  Options options{};
  std::uint64_t seed = 0;
  remarl::ThreadPool* pool = nullptr;
};

/// An environment family's one registration, shared by remarl-train and remarl-env: its
/// declaration (`family()`: prefix, description, tasks) and the construction of its environment
/// (`make`). Each bundled family has one, in examples/common/<family>_env.hpp (SmaxEnvFactory,
/// MujocoEnvFactory), so a program that adds a family, or a remarl-train plug-in that adds an
/// algorithm on it, builds the environment exactly as every other program does.
template <class F>
concept EnvFactory = requires(const EnvRequest<typename F::Options>& request) {
  typename F::Env;
  { F::family() } -> std::same_as<EnvFamily>;
  { F::make(request) } -> std::same_as<std::unique_ptr<typename F::Env>>;
};

/// SMAX-style StarCraft micromanagement (envs/smax): its maps.
inline EnvFamily smax_env_family() {
  return {"smax", "SMAX-style StarCraft micromanagement (heuristic enemy)",
          [] { return remarl::envs::smax_scenario_names(); }};
}

/// Multi-agent MuJoCo (envs/mujoco, needs libmujoco to run): its tasks.
inline EnvFamily mujoco_env_family() {
  return {"mujoco", "multi-agent MuJoCo (MaMuJoCo joint partitions)",
          [] { return remarl::envs::mujoco::known_tasks(); }, false};
}

/// Splits FAMILY:TASK and checks both parts against `families`. Errors (remarl::Error, starting
/// with `who`) name `subject` and list the known families, or the family's tasks.
inline std::pair<std::string, std::string> parse_env_spec(const std::vector<EnvFamily>& families,
                                                          const std::string& spec, std::string_view who,
                                                          std::string_view subject) {
  const auto colon = spec.find(':');
  const std::string prefix = colon == std::string::npos ? spec : spec.substr(0, colon);
  const std::string task = colon == std::string::npos ? std::string() : spec.substr(colon + 1);
  const EnvFamily* family = nullptr;
  for (const auto& f : families)
    if (f.prefix == prefix) family = &f;
  if (family == nullptr) {
    std::string known;
    for (const auto& f : families) known += (known.empty() ? "" : ", ") + f.prefix + ":TASK";
    remarl::detail::fail(who, ": ", subject, " names an unknown environment family '", prefix,
                         "'; expected FAMILY:TASK with FAMILY one of: ", known.empty() ? "(none built)" : known);
  }
  const auto tasks = family->tasks();
  bool ok = false;
  for (const auto& t : tasks) ok = ok || t == task;
  if (!ok) {
    std::string known;
    for (const auto& t : tasks) known += (known.empty() ? "" : ", ") + prefix + ":" + t;
    remarl::detail::fail(who, ": ", subject, " names an unknown ", prefix, " task; expected one of: ", known);
  }
  return {prefix, task};
}

}  // namespace remarl_examples

#endif  // REMARL_EXAMPLES_COMMON_ENV_FAMILIES_HPP
