// tests/abi/tu_body.hpp — the body both translation units compile, each with its own flags.
// SPDX-License-Identifier: MIT
// Included once per translation unit, after REMARL_ABI_TEST_FUNCTION names the entry point.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <limits>
#include <new>
#include <string>

#include "remarl/core/abi.hpp"
#include "remarl/nn/gemm.hpp"
#include "tu.hpp"

namespace remarl_abi_test {
namespace {

/// n zeroed floats aligned to 64 bytes (as Eigen's allocator aligns under AVX-512), from the
/// standard library's aligned operator new, which is compiled once, not per translation unit.
class AlignedFloats {
 public:
  explicit AlignedFloats(remarl::Index n)
      : n_(static_cast<std::size_t>(std::max<remarl::Index>(n, 1))),
        p_(static_cast<float*>(::operator new(n_ * sizeof(float), std::align_val_t{64}))) {
    std::fill(p_, p_ + n_, 0.0f);
  }
  ~AlignedFloats() { ::operator delete(p_, std::align_val_t{64}); }
  AlignedFloats(const AlignedFloats&) = delete;
  AlignedFloats& operator=(const AlignedFloats&) = delete;
  float* data() noexcept { return p_; }
  float& operator[](std::size_t i) noexcept { return p_[i]; }

 private:
  std::size_t n_;
  float* p_;
};

}  // namespace

TuReport REMARL_ABI_TEST_FUNCTION() {
  using remarl::Index;
  constexpr Index m = 40, n = 24, k = 36;  // m >= 8: the AVX-512 kernel's shapes where it is compiled in
  // Taking the address makes this translation unit emit its own out-of-line definition (a weak
  // symbol). Without the ABI namespace both translation units' definitions share one mangled
  // name and the linker keeps one of them, so both would report the same address.
  auto* const gemm = &remarl::nn::detail::gemm<float, Eigen::ColMajor, Eigen::ColMajor>;
  // Plain buffers, no Eigen::Matrix: Eigen's own allocation functions are among what the ABI
  // namespace cannot tag (namespace Eigen), and they differ between the two flag sets (64-byte
  // hand-made alignment under AVX-512, plain malloc under SSE). With Eigen matrices in both
  // translation units, clang 14 merged DenseStorage::resize of one with the inlined free of the
  // other, and the program crashed in free() (docs/architecture.md#abi-namespace).
  const auto index = [](Index i, Index j, Index ld) { return static_cast<std::size_t>(i + j * ld); };
  AlignedFloats a(m * k), b(k * n), c(m * n);
  for (Index j = 0; j < k; ++j)
    for (Index i = 0; i < m; ++i) a[index(i, j, m)] = static_cast<float>((i * 7 + j * 3) % 11) / 8.0f - 0.6f;
  for (Index j = 0; j < n; ++j)
    for (Index i = 0; i < k; ++i) b[index(i, j, k)] = static_cast<float>((i * 5 + j * 2) % 13) / 9.0f - 0.7f;
  const auto [size_a, size_b] = remarl::nn::detail::gemm_workspace<float>(m, n, k);
  AlignedFloats work_a(size_a), work_b(size_b);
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
      for (Index p = 0; p < k; ++p)
        ref += static_cast<double>(a[index(i, p, m)]) * static_cast<double>(b[index(p, j, k)]);
      err = std::max(err, std::abs(ref - static_cast<double>(c[index(i, j, m)])));
    }
  return {remarl::kAbiNamespace, REMARL_NN_OWN_SGEMM == 1, address, err, nullptr};
}

}  // namespace remarl_abi_test
