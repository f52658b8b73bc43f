// tests/abi/tu_avx512.cpp — the test's AVX-512 translation unit (flags: tests/abi/CMakeLists.txt).
// SPDX-License-Identifier: MIT
#define REMARL_ABI_TEST_FUNCTION avx512_tu
#include "tu_body.hpp"
