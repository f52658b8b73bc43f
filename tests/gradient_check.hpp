// tests/gradient_check.hpp — central finite differences in double, for gradient checks in tests.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_GRADIENT_CHECK_HPP
#define REMARL_TESTS_GRADIENT_CHECK_HPP

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace remarl_test {

/// Central-difference gradient of the scalar function `f(x)` (x an Eigen::VectorXd, f returns
/// double) at `x`: g_i = (f(x + h e_i) − f(x − h e_i)) / 2h. Truncation error O(h²·f'''),
/// round-off O(ε·|f|/h); h = 1e-5 suits O(1) functions in double (both ≈ 1e-10).
/// `x` is taken by value and restored entry by entry, so `f` sees one perturbed entry at a time.
template <class F>
Eigen::VectorXd numerical_gradient(F&& f, Eigen::VectorXd x, double h = 1e-5) {
  Eigen::VectorXd g(x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double xi = x(i);
    x(i) = xi + h;
    const double fp = f(x);
    x(i) = xi - h;
    const double fm = f(x);
    x(i) = xi;
    g(i) = (fp - fm) / (2 * h);
  }
  return g;
}

/// Same for a function of a matrix argument: returns dF/dX with X's shape.
template <class F>
Eigen::MatrixXd numerical_gradient_matrix(F&& f, const Eigen::MatrixXd& x, double h = 1e-5) {
  Eigen::MatrixXd xm = x;
  Eigen::MatrixXd g(x.rows(), x.cols());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double xi = xm.data()[i];
    xm.data()[i] = xi + h;
    const double fp = f(xm);
    xm.data()[i] = xi - h;
    const double fm = f(xm);
    xm.data()[i] = xi;
    g.data()[i] = (fp - fm) / (2 * h);
  }
  return g;
}

/// Norm-wise relative error ‖a − b‖ / max(‖a‖, ‖b‖, tiny): 0 for equal arrays, and insensitive to
/// the tiny absolute noise of near-zero entries that an element-wise ratio would blow up.
template <class A, class B>
double relative_error(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  const double diff = (a.template cast<double>() - b.template cast<double>()).norm();
  const double scale = std::max({a.template cast<double>().norm(), b.template cast<double>().norm(), 1e-300});
  return diff / scale;
}

}  // namespace remarl_test

#endif  // REMARL_TESTS_GRADIENT_CHECK_HPP
