// tests/gradient_check.hpp — the tests' names for the public finite-difference helpers (nn/gradient_check.hpp).
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_GRADIENT_CHECK_HPP
#define REMARL_TESTS_GRADIENT_CHECK_HPP

#include "remarl/nn/gradient_check.hpp"

namespace remarl_test {

// The tests check against the same central differences the library offers its users
// (remarl::check_gradients and its helpers), so there is one implementation of them.
using remarl::check_gradients;
using remarl::numerical_gradient;
using remarl::numerical_gradient_matrix;
using remarl::relative_error;

}  // namespace remarl_test

#endif  // REMARL_TESTS_GRADIENT_CHECK_HPP
