// python/src/mujoco_bindings.cpp — the "mujoco" family for remarl.make (built only with MuJoCo).
// SPDX-License-Identifier: MIT
#include "bindings.hpp"
#include "common/mujoco_env.hpp"

namespace remarl_python {

void add_mujoco_family() {
  env_families().push_back(
      {remarl_examples::MujocoEnvFactory::family(),
       [](const std::string& spec, const std::string& task, Index n, std::uint64_t seed, int threads) {
         auto pool = make_pool(threads);
         auto env = remarl_examples::MujocoEnvFactory::make(
             {.task = task, .copies = n, .options = {}, .seed = seed, .pool = pool.get()});
         return std::unique_ptr<VecEnvBase>(
             new VecEnv<remarl::envs::MultiAgentMujoco, false>(std::move(env), std::move(pool), spec, seed));
       }});
}

}  // namespace remarl_python
