// tests/abi/tu_generic.cpp — the test's translation unit with the compiler's default flags.
// SPDX-License-Identifier: MIT
#define REMARL_ABI_TEST_FUNCTION generic_tu
#include "tu_body.hpp"
