// tests/abi/tu_body.hpp — the body both translation units compile, each with its own flags.
// SPDX-License-Identifier: MIT
// Included once per translation unit, after REMARL_ABI_TEST_FUNCTION names the entry point.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <string>

#include "remarl/core/abi.hpp"
#include "remarl/nn/gemm.hpp"
#include "tu.hpp"

namespace remarl_abi_test {

TuReport REMARL_ABI_TEST_FUNCTION() {
  using remarl::Index;
  constexpr Index m = 40, n = 24, k = 36;  // m >= 8: the AVX-512 kernel's shapes where it is compiled in
  // Taking the address makes this translation unit emit its own out-of-line definition (a weak
  // symbol). Without the ABI namespace both translation units' definitions share one mangled
  // name and the linker keeps one of them, so both would report the same address.
  auto* const gemm = &remarl::nn::detail::gemm<float, Eigen::ColMajor, Eigen::ColMajor>;
  Eigen::MatrixXf a(m, k), b(k, n), c = Eigen::MatrixXf::Zero(m, n);
  for (Index j = 0; j < k; ++j)
    for (Index i = 0; i < m; ++i) a(i, j) = static_cast<float>((i * 7 + j * 3) % 11) / 8.0f - 0.6f;
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < k; ++i) b(i, j) = static_cast<float>((i * 5 + j * 2) % 13) / 9.0f - 0.7f;
  const auto [size_a, size_b] = remarl::nn::detail::gemm_workspace<float>(m, n, k);
  Eigen::VectorXf work_a(std::max<Index>(size_a, 1)), work_b(std::max<Index>(size_b, 1));
  const void* address = nullptr;
  static_assert(sizeof(gemm) == sizeof(address));
  std::memcpy(&address, &gemm, sizeof(address));  // a function's address as a plain value
  try {
    gemm(m, n, k, a.data(), m, b.data(), k, c.data(), m, 1.0f, work_a.data(), size_a, work_b.data(), size_b);
  } catch (const std::exception& e) {
    // Without the tag (the control) this translation unit may run the other one's definition,
    // whose workspace needs differ from what this one's gemm_workspace computed.
    static std::string what;
    what = e.what();
    return {remarl::kAbiNamespace, REMARL_NN_OWN_SGEMM == 1, address, std::numeric_limits<double>::infinity(),
            what.c_str()};
  }
  double err = 0.0;
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < m; ++i) {
      double ref = 0.0;
      for (Index p = 0; p < k; ++p) ref += static_cast<double>(a(i, p)) * static_cast<double>(b(p, j));
      err = std::max(err, std::abs(ref - static_cast<double>(c(i, j))));
    }
  return {remarl::kAbiNamespace, REMARL_NN_OWN_SGEMM == 1, address, err, nullptr};
}

}  // namespace remarl_abi_test
