// remarl/core/types.hpp — scalar, index and Eigen vocabulary types used across remarl.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_TYPES_HPP
#define REMARL_CORE_TYPES_HPP

#include <Eigen/Core>
#include <cstdint>

#include "remarl/core/abi.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Scalar of networks, observations and environment matrices (docs/architecture.md, "Core decisions", Numbers).
using Scalar = float;
/// All sizes and agent indices (signed: docs/architecture.md, "Core decisions", Numbers).
using Index = Eigen::Index;

/// Column vector / column-major matrix of `Scalar`. Batches are `features × batch`, one column a sample.
using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
using Matrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
using RowVector = Eigen::Matrix<Scalar, 1, Eigen::Dynamic>;

/// Double-precision counterparts, for the Meet-up game and for accurate reductions.
using VectorD = Eigen::VectorXd;
using MatrixD = Eigen::MatrixXd;

/// Integer vectors: discrete joint actions (one entry per agent column).
using VectorI = Eigen::VectorXi;
using MatrixI = Eigen::MatrixXi;

/// Per-copy or per-agent flags (terminated, truncated, alive, action masks). 0 = false, 1 = true.
using Flags = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>;
using FlagMatrix = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic>;

/// Marks a run-time template argument, as in `Recursion<remarl::Dynamic, Learner>`.
inline constexpr int Dynamic = -1;

}  // namespace remarl

#endif  // REMARL_CORE_TYPES_HPP
