// remarl/nn/gradient_check.hpp — check_gradients: a network's backward against central finite differences.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_GRADIENT_CHECK_HPP
#define REMARL_NN_GRADIENT_CHECK_HPP

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <string>
#include <type_traits>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Central-difference gradient of a scalar function `f(x)` (x an Eigen::VectorXd, f returns
/// double): g_i = (f(x + h e_i) − f(x − h e_i)) / 2h. Truncation error O(h²·f'''), round-off
/// O(ε·|f|/h); h = 1e-5 suits O(1) functions in double (both ≈ 1e-10). `x` is taken by value and
/// restored entry by entry, so `f` sees one perturbed entry at a time.
template <class F>
[[nodiscard]] Eigen::VectorXd numerical_gradient(F&& f, Eigen::VectorXd x, double h = 1e-5) {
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

/// The same for a function of a matrix argument: dF/dX with X's shape.
template <class F>
[[nodiscard]] Eigen::MatrixXd numerical_gradient_matrix(F&& f, const Eigen::MatrixXd& x, double h = 1e-5) {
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
[[nodiscard]] double relative_error(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  const double diff = (a.template cast<double>() - b.template cast<double>()).norm();
  const double scale = std::max({a.template cast<double>().norm(), b.template cast<double>().norm(), 1e-300});
  return diff / scale;
}

/// Settings of check_gradients.
struct GradientCheckOptions {
  /// Finite-difference step; 0 = 1e-5 for double networks, 1e-2 for float ones (round-off of a
  /// float forward is ~1e-7·|L|, so a smaller step drowns in it), scaled by max(1, |entry|).
  double step = 0.0;
  std::uint64_t seed = 1;  ///< stream of the random projection R of the loss L = Σ R ⊙ y
  bool inputs = true;      ///< also check ∂L/∂x (and ∂L/∂h0 of a sequence network)
};

/// What check_gradients found: analytic and central-difference gradients (in double) and where
/// they differ most.
struct GradientReport {
  VectorD analytic_dtheta, numeric_dtheta;  ///< ∂L/∂θ: backward's, and central differences'
  MatrixD analytic_dx, numeric_dx;          ///< ∂L/∂x (empty unless options.inputs)
  MatrixD analytic_dh0, numeric_dh0;        ///< ∂L/∂h0 of a sequence network (else empty)
  double dtheta_error = 0.0;  ///< relative_error(analytic_dtheta, numeric_dtheta)
  double dx_error = 0.0;      ///< relative_error of ∂L/∂x (0 when not checked)
  double dh0_error = 0.0;     ///< relative_error of ∂L/∂h0 (0 when not checked)
  Index worst_parameter = -1;     ///< the θ entry with the largest |analytic − numeric|
  double worst_abs_error = 0.0;   ///< that largest |analytic − numeric| over θ
  double worst_analytic = 0.0, worst_numeric = 0.0;  ///< both values at worst_parameter
  double max_dx_abs_error = 0.0;  ///< the largest |analytic − numeric| over x (and h0)

  /// The largest of the three norm-wise relative errors.
  [[nodiscard]] double max_error() const noexcept { return std::max({dtheta_error, dx_error, dh0_error}); }
  /// Whether every norm-wise relative error is at most `tolerance`.
  [[nodiscard]] bool ok(double tolerance) const noexcept { return max_error() <= tolerance; }
  /// One line: the errors and the worst parameter, for test messages.
  [[nodiscard]] std::string describe() const {
    std::ostringstream s;
    s << "dtheta relative error " << dtheta_error << ", dx " << dx_error << ", dh0 " << dh0_error
      << "; worst parameter " << worst_parameter << ": backward " << worst_analytic << " vs finite differences "
      << worst_numeric << " (|diff| " << worst_abs_error << ")";
    return s.str();
  }
};

namespace detail {

template <class V>
using ScalarOf = typename std::decay_t<V>::Scalar;

/// Central differences of L(θ, x, h0) = Σ R ⊙ y in double over the entries of `m` (perturbed in
/// place in the network's scalar; the step taken is the representable one, (m+h) − (m−h)).
template <class Loss, class M>
MatrixD central_differences(Loss&& loss, M& m, double step) {
  using T = typename M::Scalar;
  MatrixD g(m.rows(), m.cols());
  for (Index i = 0; i < m.size(); ++i) {
    const T v = m.data()[i];
    const double h = step * std::max(1.0, std::abs(static_cast<double>(v)));
    const T vp = static_cast<T>(static_cast<double>(v) + h), vm = static_cast<T>(static_cast<double>(v) - h);
    m.data()[i] = vp;
    const double lp = loss();
    m.data()[i] = vm;
    const double lm = loss();
    m.data()[i] = v;
    g.data()[i] = (lp - lm) / (static_cast<double>(vp) - static_cast<double>(vm));
  }
  return g;
}

/// The shared body: `forward(theta, x, h0)` returns y, `backward(theta, dy, dtheta, dx, dh0)`
/// back-propagates through the last forward.
template <class T, class Fwd, class Bwd>
GradientReport check_gradients_impl(Fwd&& forward, Bwd&& backward, Eigen::Matrix<T, Eigen::Dynamic, 1> theta,
                                    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> x,
                                    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>* h0,
                                    const GradientCheckOptions& options) {
  using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  const double step = options.step > 0 ? options.step : (std::is_same_v<T, double> ? 1e-5 : 1e-2);
  const Mat y0 = forward(theta, x, h0);
  Rng rng(options.seed);
  MatrixD r(y0.rows(), y0.cols());
  for (Index i = 0; i < r.size(); ++i) r.data()[i] = rng.normal();
  auto loss = [&] { return (r.array() * forward(theta, x, h0).template cast<double>().array()).sum(); };

  GradientReport rep;
  forward(theta, x, h0);
  Vec dtheta = Vec::Zero(theta.size());
  Mat dx, dh0;
  const Mat dy = r.cast<T>();
  backward(theta, dy, dtheta, options.inputs ? &dx : nullptr, options.inputs && h0 != nullptr ? &dh0 : nullptr);
  rep.analytic_dtheta = dtheta.template cast<double>();
  rep.numeric_dtheta = central_differences(loss, theta, step);
  rep.dtheta_error = relative_error(rep.analytic_dtheta, rep.numeric_dtheta);
  for (Index i = 0; i < theta.size(); ++i) {
    const double e = std::abs(rep.analytic_dtheta(i) - rep.numeric_dtheta(i));
    if (rep.worst_parameter < 0 || e > rep.worst_abs_error) {
      rep.worst_parameter = i;
      rep.worst_abs_error = e;
      rep.worst_analytic = rep.analytic_dtheta(i);
      rep.worst_numeric = rep.numeric_dtheta(i);
    }
  }
  if (options.inputs) {
    rep.analytic_dx = dx.template cast<double>();
    rep.numeric_dx = central_differences(loss, x, step);
    rep.dx_error = relative_error(rep.analytic_dx, rep.numeric_dx);
    rep.max_dx_abs_error = (rep.analytic_dx - rep.numeric_dx).cwiseAbs().maxCoeff();
    if (h0 != nullptr) {
      rep.analytic_dh0 = dh0.template cast<double>();
      rep.numeric_dh0 = central_differences(loss, *h0, step);
      rep.dh0_error = relative_error(rep.analytic_dh0, rep.numeric_dh0);
      rep.max_dx_abs_error =
          std::max(rep.max_dx_abs_error, (rep.analytic_dh0 - rep.numeric_dh0).cwiseAbs().maxCoeff());
    }
  }
  return rep;
}

}  // namespace detail

/// Checks a network's backward (concepts/network.hpp) at (θ, x) against central finite
/// differences of L = Σ R ⊙ f(θ, x), R a fixed random projection (options.seed), with L summed in
/// double: ∂L/∂θ entry by entry (and ∂L/∂x unless options.inputs is false). In double (a network
/// over double, e.g. nn::MlpD or nn::BasicSequential<double, ...>) the differences are exact to
/// ~1e-9; a float network is perturbed in float with a larger step (GradientCheckOptions::step),
/// so expect ~1e-3. Returns the report; `report.ok(tol)` and `report.describe()` for tests.
/// Cost: 2·(|θ| + |x|) forwards; use small shapes.
template <class Net, class V, class M>
[[nodiscard]] GradientReport check_gradients(const Net& net, const Eigen::MatrixBase<V>& theta,
                                             const Eigen::MatrixBase<M>& x, const GradientCheckOptions& options = {}) {
  using T = detail::ScalarOf<V>;
  using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  static_assert(std::is_same_v<T, detail::ScalarOf<M>>, "remarl::check_gradients: theta and x must have one scalar type");
  REMARL_CHECK(theta.size() == static_cast<Index>(net.num_parameters()), "remarl::check_gradients: theta has ",
               theta.size(), " entries, expected num_parameters() = ", net.num_parameters());
  typename Net::Cache cache;
  auto fwd = [&](const Vec& t, const Mat& in, Mat*) -> const Mat& { return net.forward(t, in, cache); };
  auto bwd = [&](const Vec& t, const Mat& dy, Vec& dt, Mat* dx, Mat*) { net.backward(t, cache, dy, dt, dx); };
  return detail::check_gradients_impl<T>(fwd, bwd, theta.eval(), x.eval(), nullptr, options);
}

/// The same for a sequence network (concepts/sequence_network.hpp) over a window x
/// (input_size × T·B) from state h0 (hidden_size × B) with reset flags (B × T): also checks ∂L/∂h0.
template <class Net, class V, class M, class H>
[[nodiscard]] GradientReport check_gradients(const Net& net, const Eigen::MatrixBase<V>& theta,
                                             const Eigen::MatrixBase<M>& x, const Eigen::MatrixBase<H>& h0,
                                             const FlagMatrix& resets, const GradientCheckOptions& options = {}) {
  using T = detail::ScalarOf<V>;
  using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  REMARL_CHECK(theta.size() == static_cast<Index>(net.num_parameters()), "remarl::check_gradients: theta has ",
               theta.size(), " entries, expected num_parameters() = ", net.num_parameters());
  typename Net::Cache cache;
  Mat h = h0.eval();
  auto fwd = [&](const Vec& t, const Mat& in, Mat* state) -> const Mat& {
    return net.forward(t, in, *state, resets, cache);
  };
  auto bwd = [&](const Vec& t, const Mat& dy, Vec& dt, Mat* dx, Mat* dh) { net.backward(t, cache, dy, dt, dx, dh); };
  return detail::check_gradients_impl<T>(fwd, bwd, theta.eval(), x.eval(), &h, options);
}

}  // namespace remarl

#endif  // REMARL_NN_GRADIENT_CHECK_HPP
