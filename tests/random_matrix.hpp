// tests/random_matrix.hpp — a double matrix of U(-1, 1) entries from an explicit Rng, for tests.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_RANDOM_MATRIX_HPP
#define REMARL_TESTS_RANDOM_MATRIX_HPP

#include <Eigen/Core>

#include "remarl/core/rng.hpp"

namespace remarl_test {

/// rows × cols, entries U(-1, 1) drawn in column-major order from `rng`.
inline Eigen::MatrixXd random_uniform(Eigen::Index rows, Eigen::Index cols, remarl::Rng& rng) {
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = rng.uniform(-1.0, 1.0);
  return m;
}

}  // namespace remarl_test

#endif  // REMARL_TESTS_RANDOM_MATRIX_HPP
