// python/src/env_bindings.cpp — remarl.make and the VecEnv class (docs/python.md#environments).
// SPDX-License-Identifier: MIT
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <chrono>
#include <ctime>
#include <utility>
#include <string>

#include "bindings.hpp"
#include "common/smax_env.hpp"
#include "meetup_batch.hpp"
#include "remarl/algorithms/epsilon_greedy.hpp"
#include "remarl/core/rng.hpp"

namespace remarl_python {

std::vector<PyEnvFamily>& env_families() {
  static std::vector<PyEnvFamily> families = [] {
    std::vector<PyEnvFamily> f;
    f.push_back({remarl_examples::SmaxEnvFactory::family(),
                 [](const std::string& spec, const std::string& task, Index n, std::uint64_t seed, int threads) {
                   auto pool = make_pool(threads);
                   auto env = remarl_examples::SmaxEnvFactory::make(
                       {.task = task, .copies = n, .options = {}, .seed = seed, .pool = pool.get()});
                   return std::unique_ptr<VecEnvBase>(
                       new VecEnv<remarl::envs::Smax, true>(std::move(env), std::move(pool), spec, seed));
                 }});
    return f;
  }();
  return families;
}

std::unique_ptr<VecEnvBase> make_env(const std::string& spec, Index num_envs, std::uint64_t seed, int threads) {
  REMARL_CHECK(num_envs >= 1 && num_envs <= 65536, "remarl.make: num_envs = ", num_envs,
               " is invalid; expected 1..65536");
  if (spec == "meetup") {
    (void)make_pool(threads);  // checks the argument; one-step closed-form copies need no threads
    return std::make_unique<VecEnv<MeetupBatch, false>>(std::make_unique<MeetupBatch>(num_envs), nullptr, spec, seed);
  }
  std::vector<remarl_examples::EnvFamily> families;
  for (const auto& f : env_families()) families.push_back(f.family);
  std::pair<std::string, std::string> parsed;
  try {
    parsed = remarl_examples::parse_env_spec(families, spec, "remarl.make", "'" + spec + "'");
  } catch (const remarl::Error& e) {
    remarl::detail::fail(e.what(), "; or \"meetup\" (remarl.env_names() lists every name)");
  }
  const auto& [family, task] = parsed;
  for (const auto& f : env_families())
    if (f.family.prefix == family) return f.make(spec, task, num_envs, seed, threads);
  remarl::detail::fail("remarl.make: '", spec, "' names no environment");  // unreachable: parse_env_spec checked
}

namespace {

/// One uniformly random available action per agent column (remarl::uniform_available, the
/// library's masked uniform draw, as the off-policy learners explore).
void random_masked(const remarl::envs::Smax& env, remarl::Rng& rng, remarl::VectorI& out) {
  const auto& m = env.action_masks();
  for (Index col = 0; col < m.cols(); ++col) out[col] = static_cast<int>(remarl::uniform_available(m, col, rng));
}

/// Batched SMAX steps per second from C++ (random masked actions drawn in C++), for
/// benchmarks/python/env_step.py's reference figure: `steps` batch steps of `num_envs` copies.
/// Returns (per CPU second of this thread, per wall second).
std::pair<double, double> cpp_smax_steps_per_second(const std::string& map, Index num_envs, std::int64_t steps, std::uint64_t seed) {
  py::gil_scoped_release release;
  remarl::envs::Smax env(map, num_envs);
  env.reset(seed);
  remarl::Rng rng(seed + 1);
  remarl::VectorI actions(env.num_envs() * env.num_agents());
  for (int t = 0; t < 100; ++t) {
    random_masked(env, rng, actions);
    env.step(actions);
  }
  // CPU time of this thread (the machine may be shared; wall time would count others' work).
  const auto cpu = [] {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  };
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = cpu();
  for (std::int64_t t = 0; t < steps; ++t) {
    random_masked(env, rng, actions);
    env.step(actions);
  }
  const double cpu_s = cpu() - cpu_start;
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return {static_cast<double>(steps) / cpu_s, static_cast<double>(steps) / wall_s};
}

}  // namespace

void bind_envs(py::module_& m) {
  py::class_<VecEnvBase>(m, "VecEnv", "A batched remarl environment (see remarl.make)")
      .def(py::init([](const std::string& spec, Index num_envs, const py::object& seed, int threads) {
             return make_env(spec, num_envs, seed_value(seed, "remarl.make"), threads);
           }),
           py::arg("name"), py::arg("num_envs") = 1, py::arg("seed") = 0, py::arg("threads") = 1)
      .def("reset", &VecEnvBase::reset, py::arg("seed") = py::none())
      .def("step", &VecEnvBase::step, py::arg("actions"))
      .def("state", &VecEnvBase::state)
      .def_readonly("num_envs", &VecEnvBase::num_envs)
      .def_readonly("num_agents", &VecEnvBase::num_agents)
      .def_readonly("obs_dim", &VecEnvBase::obs_dim)
      .def_readonly("state_dim", &VecEnvBase::state_dim)
      .def_readonly("discrete", &VecEnvBase::discrete)
      .def_readonly("name", &VecEnvBase::name)
      .def_property_readonly("n_actions",
                             [](const VecEnvBase& e) -> py::object {
                               if (!e.discrete) return py::none();
                               return py::int_(e.n_actions);
                             })
      .def_property_readonly("act_dim", [](const VecEnvBase& e) -> py::object {
        if (e.discrete) return py::none();
        return py::int_(e.act_dim);
      });
  m.def("env_names", [] {
    std::vector<std::string> names;
    for (const auto& f : env_families())
      for (const auto& t : f.family.tasks()) names.push_back(f.family.prefix + ":" + t);
    names.push_back("meetup");
    return names;
  }, "Every name remarl.make accepts");
  m.def("_cpp_smax_steps_per_second", &cpp_smax_steps_per_second, py::arg("map"), py::arg("num_envs"),
        py::arg("steps"), py::arg("seed") = 0);
}

}  // namespace remarl_python
