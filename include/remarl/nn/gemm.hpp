// remarl/nn/gemm.hpp — GEMM on raw column/row-major buffers with caller-owned packing workspaces.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_GEMM_HPP
#define REMARL_NN_GEMM_HPP

#include <Eigen/Core>
#include <algorithm>
#include <type_traits>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/detail/sgemm_avx512.hpp"

// REMARL_NN_OWN_SGEMM: the AVX-512 kernel of remarl/detail/sgemm_avx512.hpp is compiled in and
// not turned off by REMARL_NN_EIGEN_GEMM (decided in core/abi.hpp, part of the ABI name).

namespace remarl::inline REMARL_ABI_NAMESPACE::nn::detail {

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

/// True when `gemm` runs an m-row float product on remarl's AVX-512 kernel. Below 8 rows a
/// 16-row register tile is mostly padding and Eigen's kernel is faster (m = 1: 12 vs 6 GFLOP/s;
/// m = 9: 50 vs 56, one run).
template <class T>
[[nodiscard]] constexpr bool uses_own_sgemm(Index m) noexcept {
  return REMARL_NN_OWN_SGEMM && std::is_same_v<T, float> && m >= 8;
}

/// Workspace sizes needed by `eigen_gemm` for an m × n × k product: {A panel, B panel}.
template <class T>
[[nodiscard]] std::pair<Index, Index> eigen_gemm_workspace(Index m, Index n, Index k) {
  if (m == 0 || n == 0 || k == 0) return {0, 0};
  GemmBlocking<T> blocking(m, n, k);
  return {blocking.size_a(), blocking.size_b()};
}

/// Workspace sizes needed by `gemm` for an m × n × k product: {A panel, B panel}.
template <class T>
[[nodiscard]] std::pair<Index, Index> gemm_workspace(Index m, Index n, Index k) {
  if (m == 0 || n == 0 || k == 0) return {0, 0};
#if REMARL_NN_OWN_SGEMM
  if (uses_own_sgemm<T>(m)) return {remarl::detail::sgemm_workspace(m, k), 0};
#endif
  return eigen_gemm_workspace<T>(m, n, k);
}

// GCC 12 reports a false -Wmaybe-uninitialized inside its own AVX-512 intrinsics
// (_mm256_undefined_pd) when Eigen's double-precision packing is inlined here (GCC PR 105593).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif
/// The same product on Eigen's kernel always (what `gemm` runs for double, m < 8 or without
/// AVX-512); workspaces sized by `eigen_gemm_workspace`.
template <class T, int LhsOrder, int RhsOrder>
void eigen_gemm(Index m, Index n, Index k, const T* a, Index lda, const T* b, Index ldb, T* c, Index ldc,
                T alpha, T* work_a, Index size_a, T* work_b, Index size_b) {
  if (m == 0 || n == 0 || k == 0) return;
  GemmBlocking<T> blocking(m, n, k);
  // Internal invariant (one comparison per product): the caller sized the workspaces with
  // eigen_gemm_workspace (or gemm_workspace, for the shapes gemm sends here).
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

#if REMARL_NN_OWN_SGEMM
/// C = epilogue(alpha · op(A) · op(B)) on remarl's AVX-512 kernel (remarl::detail::SgemmEpilogue:
/// overwrite or accumulate, per-row bias, ReLU, ReLU-backward gate). Only for shapes with
/// uses_own_sgemm<float>(m); `work_a` as for `gemm`.
template <int LhsOrder, int RhsOrder>
void gemm_fused(Index m, Index n, Index k, const float* a, Index lda, const float* b, Index ldb, float* c,
                Index ldc, const remarl::detail::SgemmEpilogue& ep, float* work_a, Index size_a,
                float alpha = 1.0f) {
  REMARL_CHECK(uses_own_sgemm<float>(m) && remarl::detail::sgemm_workspace(m, k) <= size_a,
               "remarl::nn::detail::gemm_fused: a ", m, " x ", n, " x ", k, " product with workspace ", size_a,
               " cannot run fused. This is a remarl bug; please report it");
  remarl::detail::sgemm(m, n, k, a, lda, LhsOrder == Eigen::RowMajor, b, ldb, RhsOrder == Eigen::RowMajor, c, ldc,
                        alpha, work_a, ep);
}

/// Floats of a whole prepacked m × k left operand (`pack_lhs`).
[[nodiscard]] inline Index packed_lhs_size(Index m, Index k) noexcept {
  return remarl::detail::sgemm_packed_size(m, k);
}

/// Packs op(A) (m × k, stored in `LhsOrder` with leading dimension lda) once for
/// `gemm_fused_packed`; `dst` holds `packed_lhs_size(m, k)` floats. Only for uses_own_sgemm(m).
template <int LhsOrder>
void pack_lhs(Index m, Index k, const float* a, Index lda, float* dst, Index size) {
  REMARL_CHECK(uses_own_sgemm<float>(m) && remarl::detail::sgemm_packed_size(m, k) <= size,
               "remarl::nn::detail::pack_lhs: an ", m, " x ", k, " operand into ", size,
               " floats. This is a remarl bug; please report it");
  remarl::detail::sgemm_pack(m, k, a, lda, LhsOrder == Eigen::RowMajor, dst);
}

/// `gemm_fused` with the left operand packed by `pack_lhs`: the same bits, no packing per call
/// (for a weight matrix applied at every step of a sequence).
template <int RhsOrder>
void gemm_fused_packed(Index m, Index n, Index k, const float* packed, const float* b, Index ldb, float* c,
                       Index ldc, const remarl::detail::SgemmEpilogue& ep, float alpha = 1.0f) {
  remarl::detail::sgemm_packed(m, n, k, packed, b, ldb, RhsOrder == Eigen::RowMajor, c, ldc, alpha, ep);
}
#endif

/// C += alpha · op(A) · op(B), with C m × n column-major (leading dimension ldc), op(A) m × k and
/// op(B) k × n stored in `LhsOrder` / `RhsOrder` (Eigen::ColMajor or Eigen::RowMajor) with
/// leading dimensions lda / ldb. `work_a` / `work_b` hold `size_a` / `size_b` >=
/// `gemm_workspace(m, n, k)` elements, aligned as Eigen's allocator aligns. Single-threaded.
/// float products with m >= 8 run on remarl's AVX-512 kernel when the compiler targets AVX-512
/// (remarl/detail/sgemm_avx512.hpp; docs/nn.md#gemm-kernel), everything else on Eigen's.
template <class T, int LhsOrder, int RhsOrder>
void gemm(Index m, Index n, Index k, const T* a, Index lda, const T* b, Index ldb, T* c, Index ldc,
          T alpha, T* work_a, Index size_a, T* work_b, Index size_b) {
  if (m == 0 || n == 0 || k == 0) return;
#if REMARL_NN_OWN_SGEMM
  if constexpr (std::is_same_v<T, float>) {
    if (uses_own_sgemm<T>(m)) {
      gemm_fused<LhsOrder, RhsOrder>(m, n, k, a, lda, b, ldb, c, ldc, {}, work_a, size_a, alpha);  // plain C +=
      return;
    }
  }
#endif
  eigen_gemm<T, LhsOrder, RhsOrder>(m, n, k, a, lda, b, ldb, c, ldc, alpha, work_a, size_a, work_b, size_b);
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif


}  // namespace remarl::nn::detail

#endif  // REMARL_NN_GEMM_HPP
