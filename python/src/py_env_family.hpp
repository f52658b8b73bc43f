// python/src/py_env_family.hpp — the env family "python": the Python env a run is built on.
// SPDX-License-Identifier: MIT
#ifndef REMARL_PYTHON_PY_ENV_FAMILY_HPP
#define REMARL_PYTHON_PY_ENV_FAMILY_HPP

#include <Python.h>

#include "py_env.hpp"
#include "train/registry.hpp"

namespace remarl_python {

/// The Python objects (borrowed; null: detached, sizes only) and sizes of the env a run trains
/// on ("python:NAME") and of the env it evaluates on.
struct PyEnvSource {
  PyEnvSpec train, eval;
  PyObject* train_env = nullptr;
  PyObject* eval_env = nullptr;
};

/// The source the "python" family's factories build from: set by remarl.train, remarl.resume and
/// remarl.load_policy for as long as they build and run sessions (one at a time: the GIL
/// serialises those calls), null otherwise.
inline PyEnvSource*& current_py_env() {
  static PyEnvSource* s = nullptr;
  return s;
}

/// Sets current_py_env() for the scope.
class PyEnvScope {
 public:
  explicit PyEnvScope(PyEnvSource* s) : previous_(current_py_env()) { current_py_env() = s; }
  ~PyEnvScope() { current_py_env() = previous_; }
  PyEnvScope(const PyEnvScope&) = delete;
  PyEnvScope& operator=(const PyEnvScope&) = delete;

 private:
  PyEnvSource* previous_;
};

/// Adds the family "python" and its factories (mappo, remappo, ippo on discrete envs; facmac,
/// refacmac, maddpg, remaddpg on continuous ones) to `reg` (py_env_sessions.cpp).
void add_python_family(remarl_train::Registry& reg);

}  // namespace remarl_python

#endif  // REMARL_PYTHON_PY_ENV_FAMILY_HPP
