// remarl/nn/gemm.hpp — GEMM on raw column/row-major buffers with caller-owned packing workspaces.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_GEMM_HPP
#define REMARL_NN_GEMM_HPP

#include <Eigen/Core>
#include <algorithm>
#include <utility>

#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::nn::detail {

/// Eigen's level-3 blocking (Goto's algorithm) with packing buffers owned by the caller.
/// Eigen's own `A * B` allocates its packing buffers on every large product (heap beyond
/// EIGEN_STACK_ALLOCATION_LIMIT); this reuses a workspace instead, so a network's forward and
/// backward allocate nothing once its cache is sized.
template <class T>
class GemmBlocking : public Eigen::internal::level3_blocking<T, T> {
 public:
  GemmBlocking(Index rows, Index cols, Index depth) {
    this->m_mc = rows;
    this->m_nc = cols;
    this->m_kc = depth;
    Eigen::internal::computeProductBlockingSizes<T, T, 1>(this->m_kc, this->m_mc, this->m_nc, Index{1});
  }
  /// Packing-buffer sizes (elements) for the A and B panels.
  [[nodiscard]] Index size_a() const { return this->m_kc * this->m_mc; }
  [[nodiscard]] Index size_b() const { return this->m_kc * this->m_nc; }
  void set_buffers(T* a, T* b) {
    this->m_blockA = a;
    this->m_blockB = b;
  }
};

/// Workspace sizes needed by `gemm` for an m × n × k product: {A panel, B panel}.
template <class T>
[[nodiscard]] std::pair<Index, Index> gemm_workspace(Index m, Index n, Index k) {
  if (m == 0 || n == 0 || k == 0) return {0, 0};
  GemmBlocking<T> blocking(m, n, k);
  return {blocking.size_a(), blocking.size_b()};
}

/// C += alpha · op(A) · op(B), with C m × n column-major (leading dimension ldc), op(A) m × k and
/// op(B) k × n stored in `LhsOrder` / `RhsOrder` (Eigen::ColMajor or Eigen::RowMajor) with
/// leading dimensions lda / ldb. `work_a` / `work_b` hold `size_a` / `size_b` >=
/// `gemm_workspace(m, n, k)` elements, aligned as Eigen's allocator aligns. Single-threaded.
// GCC 12 reports a false -Wmaybe-uninitialized inside its own AVX-512 intrinsics
// (_mm256_undefined_pd) when Eigen's double-precision packing is inlined here (GCC PR 105593).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
template <class T, int LhsOrder, int RhsOrder>
void gemm(Index m, Index n, Index k, const T* a, Index lda, const T* b, Index ldb, T* c, Index ldc,
          T alpha, T* work_a, Index size_a, T* work_b, Index size_b) {
  if (m == 0 || n == 0 || k == 0) return;
  GemmBlocking<T> blocking(m, n, k);
  // Internal invariant (one comparison per product): the caller sized the workspaces with
  // gemm_workspace for this shape.
  REMARL_CHECK(blocking.size_a() <= size_a && blocking.size_b() <= size_b,
               "remarl::nn::detail::gemm: packing workspace too small (", size_a, ", ", size_b, " vs ",
               blocking.size_a(), ", ", blocking.size_b(), ") for a ", m, " x ", n, " x ", k,
               " product. This is a remarl bug; please report it");
  blocking.set_buffers(work_a, work_b);
  Eigen::internal::general_matrix_matrix_product<Index, T, LhsOrder, false, T, RhsOrder, false,
                                                 Eigen::ColMajor, 1>::run(m, n, k, a, lda, b, ldb, c,
                                                                          1, ldc, alpha, blocking,
                                                                          nullptr);
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

}  // namespace remarl::nn::detail

#endif  // REMARL_NN_GEMM_HPP
