// python/src/train_bindings.cpp — remarl.train and remarl.load_policy (docs/python.md#training).
// SPDX-License-Identifier: MIT
#include "bindings.hpp"

namespace remarl_python {

void bind_train(py::module_& /*m*/) {}

}  // namespace remarl_python
