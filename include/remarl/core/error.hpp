// remarl/core/error.hpp — remarl::Error and the checks that raise it.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_ERROR_HPP
#define REMARL_CORE_ERROR_HPP

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The one exception type remarl throws for bad input: wrong shapes, invalid settings, corrupt
/// files, non-finite values. Messages read
/// `remarl::<Component>: <what was wrong> (<got> vs <expected>). <how to fix>`.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {

/// Concatenates `parts` with operator<< (only on the failure path, so checks cost one branch).
template <class... Parts>
[[nodiscard]] std::string concat(const Parts&... parts) {
  std::ostringstream out;
  out.precision(9);
  (out << ... << parts);
  return out.str();
}

template <class... Parts>
[[noreturn]] void fail(const Parts&... parts) {
  throw Error(concat(parts...));
}

}  // namespace detail

/// Throws `remarl::Error` whose message is the concatenation of the arguments after `cond`,
/// when `cond` is false. Active in every build type: use it once per call, never per element.
/// @code
/// REMARL_CHECK(x.rows() == in, "remarl::Mlp::forward: input has ", x.rows(),
///              " rows, expected ", in, " (the network's input size)");
/// @endcode
#define REMARL_CHECK(cond, ...)                      \
  do {                                               \
    if (!(cond)) [[unlikely]] {                      \
      ::remarl::detail::fail(__VA_ARGS__);           \
    }                                                \
  } while (false)

/// Debug-only invariant for hot loops; compiled out under NDEBUG. Users may predefine
/// REMARL_ASSERT to route it elsewhere (as FMT_ASSERT allows).
#ifndef REMARL_ASSERT
#ifdef NDEBUG
#define REMARL_ASSERT(cond, ...) static_cast<void>(0)
#else
#define REMARL_ASSERT(cond, ...) REMARL_CHECK(cond, __VA_ARGS__)
#endif
#endif

/// Checks that a matrix is `rows × cols`; a negative expectation means "any".
/// The message names the component, the operand, both shapes and what the shape must match.
template <class Derived>
void check_shape(const Eigen::EigenBase<Derived>& m, Index rows, Index cols, std::string_view where,
                 std::string_view what, std::string_view expected_because = {}) {
  const bool ok = (rows < 0 || m.rows() == rows) && (cols < 0 || m.cols() == cols);
  if (!ok) [[unlikely]] {
    auto dim = [](Index d) { return d < 0 ? std::string("any") : std::to_string(d); };
    detail::fail(where, ": ", what, " has shape ", m.rows(), " x ", m.cols(), ", expected ", dim(rows),
                 " x ", dim(cols), expected_because.empty() ? "" : " (", expected_because,
                 expected_because.empty() ? "" : ")");
  }
}

/// Checks that every entry of `m` is finite (one vectorised reduction, not a per-element branch).
template <class Derived>
void check_finite(const Eigen::DenseBase<Derived>& m, std::string_view where, std::string_view what) {
  if (!m.allFinite()) [[unlikely]] {
    Index bad = 0;
    for (Index j = 0; j < m.cols(); ++j)
      for (Index i = 0; i < m.rows(); ++i)
        if (!std::isfinite(static_cast<double>(m(i, j)))) ++bad;
    detail::fail(where, ": ", what, " holds ", bad, " non-finite value(s) (NaN or inf) out of ", m.size(),
                 ", expected all finite");
  }
}

}  // namespace remarl

#endif  // REMARL_CORE_ERROR_HPP
