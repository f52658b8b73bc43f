// python/src/module.cpp — the extension module remarl._remarl (docs/python.md).
// SPDX-License-Identifier: MIT
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "remarl/core/error.hpp"
#include "remarl/version.hpp"

PYBIND11_MODULE(_remarl, m) {
  m.doc() = "remarl's C++ core: batched environments, training, trained policies (see the remarl package)";
  // remarl::Error (bad input anywhere in remarl) becomes remarl.Error, a ValueError, with remarl's message.
  pybind11::register_exception<remarl::Error>(m, "Error", PyExc_ValueError);
  m.attr("__version__") = remarl::kVersion;
#ifdef REMARL_PYTHON_MUJOCO
  remarl_python::add_mujoco_family();
#endif
  remarl_python::bind_envs(m);
  remarl_python::bind_train(m);
}
