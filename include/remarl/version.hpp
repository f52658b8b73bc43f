// remarl/version.hpp — library version.
// SPDX-License-Identifier: MIT
#ifndef REMARL_VERSION_HPP
#define REMARL_VERSION_HPP

#include "remarl/core/abi.hpp"

#define REMARL_VERSION_MAJOR 0
#define REMARL_VERSION_MINOR 1
#define REMARL_VERSION_PATCH 0
#define REMARL_VERSION_STRING "0.1.0"

namespace remarl::inline REMARL_ABI_NAMESPACE {
inline constexpr const char* kVersion = REMARL_VERSION_STRING;
}  // namespace remarl

#endif  // REMARL_VERSION_HPP
