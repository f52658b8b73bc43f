// src/value_based.cpp — compiled mode (remarl::compiled): ValueBasedLearner (IQL, VDN, QMIX), compiled once.
// SPDX-License-Identifier: MIT
#ifndef REMARL_COMPILED
#error "src/value_based.cpp is part of remarl::compiled, which defines REMARL_COMPILED (CMake option REMARL_COMPILED)"
#endif
#include "remarl/algorithms/value_based.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {
template class BasicValueBasedLearner<Scalar>;
}  // namespace remarl
