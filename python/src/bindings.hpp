// python/src/bindings.hpp — what the module's translation units share.
// SPDX-License-Identifier: MIT
#ifndef REMARL_PYTHON_BINDINGS_HPP
#define REMARL_PYTHON_BINDINGS_HPP

#include <pybind11/pybind11.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "common/env_families.hpp"
#include "vec_env.hpp"

namespace remarl_python {

/// A bundled family of environments `remarl.make` can build ("smax", "mujoco"): its tasks and
/// the construction of `num_envs` copies of one of them reset from `seed`.
struct PyEnvFamily {
  remarl_examples::EnvFamily family;
  std::function<std::unique_ptr<VecEnvBase>(const std::string& spec, const std::string& task, Index num_envs,
                                            std::uint64_t seed, int threads)>
      make;
};

/// The families this module was built with (SMAX always, MuJoCo when built with it).
std::vector<PyEnvFamily>& env_families();
/// `remarl.make`: FAMILY:TASK or "meetup".
std::unique_ptr<VecEnvBase> make_env(const std::string& spec, Index num_envs, std::uint64_t seed, int threads);

void bind_envs(pybind11::module_& m);
void bind_train(pybind11::module_& m);
void add_mujoco_family();  // mujoco_bindings.cpp (only with MuJoCo)

}  // namespace remarl_python

#endif  // REMARL_PYTHON_BINDINGS_HPP
