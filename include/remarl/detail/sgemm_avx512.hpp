// remarl/detail/sgemm_avx512.hpp — float GEMM micro-kernel for AVX-512 (private; used by nn/gemm.hpp).
// SPDX-License-Identifier: MIT
#ifndef REMARL_DETAIL_SGEMM_AVX512_HPP
#define REMARL_DETAIL_SGEMM_AVX512_HPP

#include <algorithm>
#include <cstdint>
#include <utility>

#include <unistd.h>

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

// REMARL_HAS_SGEMM_AVX512 (defined(__AVX512F__)) is decided in core/abi.hpp: the kernel's
// presence is part of the ABI namespace's name.
#if REMARL_HAS_SGEMM_AVX512
#include <immintrin.h>
#endif

namespace remarl::inline REMARL_ABI_NAMESPACE::detail {

/// Goto-style single-threaded float GEMM, C (col-major, m × n) (+)= alpha · A · B, written for
/// the shapes of a network layer on one column block (docs/nn.md#gemm-kernel): m = output or
/// input features (nn/gemm.hpp sends m >= 8 here), k = features or samples, n = samples or features.
///
/// Why it exists: Eigen 3.4's AVX-512 kernel keeps a 48 × 4 tile of C in registers (12 of 32
/// vector registers) and transposes B into packed panels for every product; on this project's
/// 128-wide layers it runs at 120-140 GFLOP/s. This kernel keeps a 32 × 12 tile (24
/// accumulators), reads a column-major B in place (a 12-column panel is kc × 12 contiguous floats
/// and stays in L1 across the A panels) and reads a row-major B in place too (12 floats per depth
/// step, ldb apart: the panel streams from L2 once per A panel, which costs less than copying it
/// contiguous; docs/nn.md#gemm-kernel). A is packed into 32-row panels (zero-padded, so any m
/// works), except that with a row-major B a column-major A's full panels are read in place.
/// Measured against Eigen on the same shapes by `remarl-bench-nn --benchmark_filter=LayerGemm`
/// (benchmarks/README.md#nn).
///
/// Layouts: A is column-major (`a_row_major` false: A(i, p) = a[i + p·lda]) or row-major
/// (A(i, p) = a[i·lda + p]); B is column-major (B(p, j) = b[p + j·ldb]) or row-major
/// (B(p, j) = b[p·ldb + j]). `work` holds `sgemm_workspace(m, k)` floats (any alignment).
/// Summation order is fixed by the shape and the blocking (k is summed in order within each kc
/// block; kc follows the machine's L1, see sgemm_blocking), so results are deterministic on one
/// machine kind and independent of the data pointers' alignment.
inline constexpr Index kSgemmMr = 32;     ///< rows of the register tile (two 16-float vectors)
inline constexpr Index kSgemmNr = 12;     ///< columns of the register tile
inline constexpr Index kSgemmKcMax = 256; ///< largest depth block

/// Cache blocking of `sgemm`: depth block kc (a 32 × kc A panel streams through L1 past the
/// kc × 12 B panel that stays there) and row block mc (the mc × kc packed A block stays in L2).
struct SgemmBlocking {
  Index kc = kSgemmKcMax;
  Index mc = 256;
};

/// Blocking for a core with an L1 data cache of `l1_bytes` and an L2 of `l2_bytes`: the
/// largest kc (a multiple of 16, 64..256) whose A micro-panel and B panel, (32 + 12) · kc
/// floats, fill at most 15/16 of L1, and the largest mc (a multiple of 32, 32..1024) whose
/// packed A block fills at most half of L2. 48 KiB L1 (Zen 4/5, Sapphire Rapids): kc = 256;
/// 32 KiB L1 (Skylake-SP, Ice Lake client): kc = 160, where 256 would evict the B panel on
/// every pass of an A panel (docs/nn.md#gemm-kernel).
[[nodiscard]] constexpr SgemmBlocking sgemm_blocking_for(Index l1_bytes, Index l2_bytes) noexcept {
  const Index per_depth = (kSgemmMr + kSgemmNr) * static_cast<Index>(sizeof(float));
  Index kc = (l1_bytes * 15 / 16) / per_depth / 16 * 16;
  kc = std::clamp<Index>(kc, 64, kSgemmKcMax);
  Index mc = (l2_bytes / 2) / (kc * static_cast<Index>(sizeof(float))) / kSgemmMr * kSgemmMr;
  mc = std::clamp<Index>(mc, kSgemmMr, 1024);
  return {kc, mc};
}

/// The blocking of this machine, from the cache sizes the C library reports (sysconf), read
/// once per process; 32 KiB L1 and 1 MiB L2 where they are not reported.
[[nodiscard]] inline SgemmBlocking sgemm_blocking() noexcept {
  static const SgemmBlocking b = [] {
    long l1 = -1, l2 = -1;
#if defined(_SC_LEVEL1_DCACHE_SIZE) && defined(_SC_LEVEL2_CACHE_SIZE)
    l1 = ::sysconf(_SC_LEVEL1_DCACHE_SIZE);
    l2 = ::sysconf(_SC_LEVEL2_CACHE_SIZE);
#endif
    return sgemm_blocking_for(l1 > 0 ? l1 : 32 * 1024, l2 > 0 ? l2 : 1024 * 1024);
  }();
  return b;
}

/// Floats of packing workspace `sgemm` needs for an m × k A operand with blocking `bl`.
[[nodiscard]] inline Index sgemm_workspace(Index m, Index k, const SgemmBlocking& bl = sgemm_blocking()) noexcept {
  const Index mc = std::min(m, bl.mc);
  const Index kc = std::min(k, bl.kc);
  return ((mc + kSgemmMr - 1) / kSgemmMr) * kSgemmMr * kc;
}

#if REMARL_HAS_SGEMM_AVX512

namespace sgemm_impl {

/// Mask of the first clamp(n, 0, 16) lanes of a 16-float vector.
[[nodiscard]] inline __mmask16 lanes(Index n) noexcept {
  return n >= 16 ? __mmask16(0xFFFF) : n <= 0 ? __mmask16(0) : static_cast<__mmask16>((1u << n) - 1u);
}

/// In-register transpose of a 16 × 16 float block: on return r[j] holds what was column j.
inline void transpose16(__m512 r[16]) {
  // 1) 32-bit interleave of row pairs, 2) 64-bit interleave: x[4g + c] holds, in 128-bit lane L,
  // column 4L + c of rows 4g..4g+3; 3) a 4 × 4 transpose of 128-bit lanes per c.
  __m512 t[16], x[16];
  for (int g = 0; g < 4; ++g) {
    const __m512 lo01 = _mm512_unpacklo_ps(r[4 * g], r[4 * g + 1]), hi01 = _mm512_unpackhi_ps(r[4 * g], r[4 * g + 1]);
    const __m512 lo23 = _mm512_unpacklo_ps(r[4 * g + 2], r[4 * g + 3]),
                 hi23 = _mm512_unpackhi_ps(r[4 * g + 2], r[4 * g + 3]);
    t[4 * g + 0] = _mm512_castpd_ps(_mm512_unpacklo_pd(_mm512_castps_pd(lo01), _mm512_castps_pd(lo23)));
    t[4 * g + 1] = _mm512_castpd_ps(_mm512_unpackhi_pd(_mm512_castps_pd(lo01), _mm512_castps_pd(lo23)));
    t[4 * g + 2] = _mm512_castpd_ps(_mm512_unpacklo_pd(_mm512_castps_pd(hi01), _mm512_castps_pd(hi23)));
    t[4 * g + 3] = _mm512_castpd_ps(_mm512_unpackhi_pd(_mm512_castps_pd(hi01), _mm512_castps_pd(hi23)));
  }
  for (int c = 0; c < 4; ++c) {
    const __m512 p0 = _mm512_shuffle_f32x4(t[c], t[4 + c], _MM_SHUFFLE(1, 0, 1, 0));
    const __m512 p1 = _mm512_shuffle_f32x4(t[c], t[4 + c], _MM_SHUFFLE(3, 2, 3, 2));
    const __m512 p2 = _mm512_shuffle_f32x4(t[8 + c], t[12 + c], _MM_SHUFFLE(1, 0, 1, 0));
    const __m512 p3 = _mm512_shuffle_f32x4(t[8 + c], t[12 + c], _MM_SHUFFLE(3, 2, 3, 2));
    x[c] = _mm512_shuffle_f32x4(p0, p2, _MM_SHUFFLE(2, 0, 2, 0));       // lane 0: column c
    x[4 + c] = _mm512_shuffle_f32x4(p0, p2, _MM_SHUFFLE(3, 1, 3, 1));   // column 4 + c
    x[8 + c] = _mm512_shuffle_f32x4(p1, p3, _MM_SHUFFLE(2, 0, 2, 0));   // column 8 + c
    x[12 + c] = _mm512_shuffle_f32x4(p1, p3, _MM_SHUFFLE(3, 1, 3, 1));  // column 12 + c
  }
  for (int j = 0; j < 16; ++j) r[j] = x[j];
}

/// Packs rows [i0, i0 + mc) × depth [p0, p0 + kc) of A into panels of 32 rows: panel q holds
/// dst[q·32·kc + p·32 + r] = A(i0 + 32q + r, p0 + p), rows beyond m are zero.
inline void pack_a(const float* a, Index lda, bool row_major, Index m, Index i0, Index mc, Index p0,
                   Index kc, float* dst) {
  for (Index q = 0; q * kSgemmMr < mc; ++q) {
    const Index r0 = i0 + q * kSgemmMr;
    const Index rows = std::min(kSgemmMr, m - r0);
    float* d = dst + q * kSgemmMr * kc;
    if (!row_major) {
      const __mmask16 m0 = lanes(rows), m1 = lanes(rows - 16);
      for (Index p = 0; p < kc; ++p) {
        const float* s = a + r0 + (p0 + p) * lda;
        _mm512_storeu_ps(d + p * kSgemmMr, _mm512_maskz_loadu_ps(m0, s));
        _mm512_storeu_ps(d + p * kSgemmMr + 16, _mm512_maskz_loadu_ps(m1, s + 16));
      }
    } else {
      // Row-major A: 16 × 16 blocks (16 rows, 16 depth steps) loaded row by row and transposed in
      // registers; rows beyond m load as zero.
      for (Index h = 0; h < 2; ++h) {
        const Index rh = std::min<Index>(16, std::max<Index>(0, rows - 16 * h));
        for (Index pb = 0; pb < kc; pb += 16) {
          const Index np = std::min<Index>(16, kc - pb);
          const __mmask16 pm = lanes(np);
          __m512 r[16];
          for (Index i = 0; i < 16; ++i)
            r[i] = i < rh ? _mm512_maskz_loadu_ps(pm, a + (r0 + 16 * h + i) * lda + p0 + pb) : _mm512_setzero_ps();
          transpose16(r);
          for (Index j = 0; j < np; ++j) _mm512_storeu_ps(d + (pb + j) * kSgemmMr + 16 * h, r[j]);
        }
      }
    }
  }
}

/// How one micro tile is written back (pointers already offset to the tile).
struct TileStore {
  bool load_c;        ///< add the current C (accumulate) instead of overwriting it
  const float* bias;  ///< per-row bias added, or null
  bool relu;          ///< C = max(C, 0) after the bias (NaN propagates, as std::max(x, 0))
  const float* gate;  ///< C = C where gate > 0 else 0 (ReLU backward), or null
  Index ldgate;
};

/// C(0:rows, 0:N) (+)= alpha · Apanel · B(0:kc, 0:N) for one 32-row A panel and N <= 12
/// columns of B read in place. The panel's depth step p is at ap + p · as: a packed, zero-padded
/// panel (as = kSgemmMr), or, with a row-major B only, 32 rows of a column-major A read in place
/// (as = lda; the column-major B path always reads a packed panel and ignores `as`). `mask1`
/// masks rows 16..31 of the tile (rows 0..15 use mask0); a tile with rows <= 16 skips the second
/// vector (kTwo = false).
template <int N, bool kTwo, bool kBRowMajor>
inline void micro(Index kc, const float* __restrict ap, Index as, const float* __restrict b, Index ldb,
                  float* c, Index ldc, float alpha, __mmask16 mask0, __mmask16 mask1, const TileStore& st) {
  // The epilogue's settings in locals: stores through c could alias `st` for the compiler,
  // which would then reload every field for every vector.
  const bool load_c = st.load_c, relu = st.relu;
  const float* const bias = st.bias;
  const float* const gate = st.gate;
  const Index ldgate = st.ldgate;
  // `each(f)` runs f<J>() for J = 0..N-1 as straight-line code. The accumulators are zeroed that
  // way: GCC turns a zeroing loop into two calls of memset on a stack copy of them (its loop
  // distribution runs before the arrays become registers), which cost 1-2 % of a PPO update.
  // (Writing the epilogue this way as well keeps the accumulators out of the stack altogether, but
  // measured 3-5 % slower in the update: its per-vector branches are then no longer unswitched.)
  __m512 acc0[N], acc1[N];
  auto each = [&](auto&& f) {
    [&]<int... J>(std::integer_sequence<int, J...>) { (f.template operator()<J>(), ...); }(std::make_integer_sequence<int, N>{});
  };
  each([&]<int J>() {
    acc0[J] = _mm512_setzero_ps();
    acc1[J] = _mm512_setzero_ps();
  });
  if constexpr (kBRowMajor) {
    // A row-major B is read in place: depth step p's N floats are contiguous at b + p·ldb, so
    // one pointer steps ldb floats and the columns are fixed offsets from it.
#pragma GCC unroll 4
    for (Index p = 0; p < kc; ++p) {
      const __m512 a0 = _mm512_loadu_ps(ap + p * as);
      const __m512 a1 = kTwo ? _mm512_loadu_ps(ap + p * as + 16) : _mm512_setzero_ps();
      const float* bp = b + p * ldb;
      for (int j = 0; j < N; ++j) {
        const __m512 bj = _mm512_set1_ps(bp[j]);
        acc0[j] = _mm512_fmadd_ps(a0, bj, acc0[j]);
        if constexpr (kTwo) acc1[j] = _mm512_fmadd_ps(a1, bj, acc1[j]);
      }
    }
  } else {
    // Column j of the panel is read at q + j·ldb, q = b + p: with one moving pointer and the
    // odd multiples of ldb (in bytes) in six registers, every j is one addressing mode
    // [q + o·s] (s = 1, 2, 4 or 8; j = o·s). Twelve column pointers, the compiler's choice,
    // need more general registers than x86-64 has and spill four of them (one stack load per
    // column per depth step). The empty asm makes the offsets opaque, so they are not folded
    // back into twelve pointers.
    (void)as;
    const std::intptr_t l1 = static_cast<std::intptr_t>(ldb) * 4;
    std::intptr_t o1 = l1, o3 = 3 * l1, o5 = 5 * l1, o7 = 7 * l1, o9 = 9 * l1, o11 = 11 * l1;
    const char* q = reinterpret_cast<const char*>(b);
    auto col = [&]<int J>() -> float {
      const char* at = q;
      if constexpr (J == 1) at = q + o1;
      else if constexpr (J == 2) at = q + o1 * 2;
      else if constexpr (J == 3) at = q + o3;
      else if constexpr (J == 4) at = q + o1 * 4;
      else if constexpr (J == 5) at = q + o5;
      else if constexpr (J == 6) at = q + o3 * 2;
      else if constexpr (J == 7) at = q + o7;
      else if constexpr (J == 8) at = q + o1 * 8;
      else if constexpr (J == 9) at = q + o9;
      else if constexpr (J == 10) at = q + o5 * 2;
      else if constexpr (J == 11) at = q + o11;
      return *reinterpret_cast<const float*>(at);
    };
#pragma GCC unroll 4
    for (Index p = 0; p < kc; ++p) {
      if constexpr (N >= 12) asm("" : "+r"(o1), "+r"(o3), "+r"(o5), "+r"(o7), "+r"(o9), "+r"(o11));
      else if constexpr (N >= 10) asm("" : "+r"(o1), "+r"(o3), "+r"(o5), "+r"(o7), "+r"(o9));
      else if constexpr (N >= 8) asm("" : "+r"(o1), "+r"(o3), "+r"(o5), "+r"(o7));
      else if constexpr (N >= 6) asm("" : "+r"(o1), "+r"(o3), "+r"(o5));
      else if constexpr (N >= 4) asm("" : "+r"(o1), "+r"(o3));
      else if constexpr (N >= 2) asm("" : "+r"(o1));
      const __m512 a0 = _mm512_loadu_ps(ap + p * kSgemmMr);
      const __m512 a1 = kTwo ? _mm512_loadu_ps(ap + p * kSgemmMr + 16) : _mm512_setzero_ps();
      each([&]<int J>() {
        const __m512 bj = _mm512_set1_ps(col.template operator()<J>());
        acc0[J] = _mm512_fmadd_ps(a0, bj, acc0[J]);
        if constexpr (kTwo) acc1[J] = _mm512_fmadd_ps(a1, bj, acc1[J]);
      });
      q += sizeof(float);
    }
  }
  if (alpha != 1.0f) {  // v · 1 = v exactly: skipping the product changes no bit
    const __m512 va = _mm512_set1_ps(alpha);
    for (int j = 0; j < N; ++j) {
      acc0[j] = _mm512_mul_ps(va, acc0[j]);
      if constexpr (kTwo) acc1[j] = _mm512_mul_ps(va, acc1[j]);
    }
  }
  const __m512 zero = _mm512_setzero_ps();
  const __m512 bias0 = bias != nullptr ? _mm512_maskz_loadu_ps(mask0, bias) : zero;
  const __m512 bias1 = kTwo && bias != nullptr ? _mm512_maskz_loadu_ps(mask1, bias + 16) : zero;
  auto finish = [&](__m512 v, __m512 bv, __mmask16 mask, float* cj, const float* gj) {
    if (load_c) v = _mm512_add_ps(v, _mm512_maskz_loadu_ps(mask, cj));
    if (bias != nullptr) v = _mm512_add_ps(v, bv);
    if (relu) v = _mm512_max_ps(zero, v);  // second operand returned for NaN: propagates
    if (gj != nullptr) v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(_mm512_maskz_loadu_ps(mask, gj), zero, _CMP_GT_OQ), v);
    _mm512_mask_storeu_ps(cj, mask, v);
  };
  for (int j = 0; j < N; ++j) {
    float* cj = c + j * ldc;
    const float* gj = gate != nullptr ? gate + j * ldgate : nullptr;
    finish(acc0[j], bias0, mask0, cj, gj);
    if constexpr (kTwo) finish(acc1[j], bias1, mask1, cj + 16, gj != nullptr ? gj + 16 : nullptr);
  }
}

template <bool kTwo, bool kBRowMajor>
inline void micro_n(Index n, Index kc, const float* ap, Index as, const float* b, Index ldb, float* c,
                    Index ldc, float alpha, __mmask16 mask0, __mmask16 mask1, const TileStore& st) {
  switch (n) {
#define REMARL_SGEMM_CASE(N)                                                                   \
  case N:                                                                                     \
    micro<N, kTwo, kBRowMajor>(kc, ap, as, b, ldb, c, ldc, alpha, mask0, mask1, st);     \
    break;
    REMARL_SGEMM_CASE(1) REMARL_SGEMM_CASE(2) REMARL_SGEMM_CASE(3) REMARL_SGEMM_CASE(4)
    REMARL_SGEMM_CASE(5) REMARL_SGEMM_CASE(6) REMARL_SGEMM_CASE(7) REMARL_SGEMM_CASE(8)
    REMARL_SGEMM_CASE(9) REMARL_SGEMM_CASE(10) REMARL_SGEMM_CASE(11) REMARL_SGEMM_CASE(12)
#undef REMARL_SGEMM_CASE
    default: break;
  }
}

}  // namespace sgemm_impl

/// What `sgemm` does with the product P = alpha · A · B when it writes C:
/// C = (accumulate ? C : 0) + P + bias · 1ᵀ; then C = max(C, 0) if relu; then C = C where
/// gate > 0, else 0 (gate: m × n, column-major, leading dimension ldgate). The default is plain
/// C += P. Fusing the bias and ReLU (forward) or the ReLU mask (backward) into the store saves
/// the separate passes over C and the zeroing of C (docs/nn.md#gemm-kernel).
struct SgemmEpilogue {
  bool accumulate = true;
  const float* bias = nullptr;
  bool relu = false;
  const float* gate = nullptr;
  Index ldgate = 0;
};

namespace sgemm_impl {

/// `packed`: null, or the whole A packed by `sgemm_pack` with the same blocking (then `a`, `lda`,
/// `a_row_major` and `work` are unused).
template <bool kBRowMajor>
inline void run(Index m, Index n, Index k, const float* a, Index lda, bool a_row_major, const float* b,
                Index ldb, float* c, Index ldc, float alpha, float* work, const SgemmEpilogue& ep,
                const SgemmBlocking& bl, const float* packed = nullptr) {
  const Index m_pad = (m + kSgemmMr - 1) / kSgemmMr * kSgemmMr;
  for (Index p0 = 0; p0 < k; p0 += bl.kc) {
    const Index kc = std::min(bl.kc, k - p0);
    const bool first = p0 == 0, last = p0 + kc >= k;
    const float* bp = kBRowMajor ? b + p0 * ldb : b + p0;
    for (Index i0 = 0; i0 < m; i0 += bl.mc) {
      const Index mc = std::min(bl.mc, m - i0);
      // With a column-major B, A is packed: its panel read in place would step lda floats per
      // depth step, and with lda = 128 its lines fall into 8 of L1's sets, evicting the B panel
      // that has to stay there (measured 2x slower at first; 2 % slower in a PPO update now).
      // With a row-major B (the weight gradients) nothing stays in L1 anyway (its B streams from
      // L2, see below), and a column-major A's full 32-row panels are read in place: packing
      // them cost more than the strided reads (5 % of a PPO update, measured 3-4 % faster
      // without; docs/nn.md#gemm-kernel). Only a last panel of fewer than 32 rows is packed.
      const bool a_in_place = kBRowMajor && packed == nullptr && !a_row_major;
      const Index in_place = a_in_place ? mc / kSgemmMr : 0;  // panels read in place
      const float* apack = work;
      if (packed != nullptr)
        apack = packed + p0 * m_pad + i0 * kc;  // the same panels sgemm_pack wrote for this block
      else if (!a_in_place)
        pack_a(a, lda, a_row_major, m, i0, mc, p0, kc, work);
      else if (in_place * kSgemmMr < mc)  // the short last panel, packed as panel 0 of apack
        pack_a(a, lda, false, m, i0 + in_place * kSgemmMr, mc - in_place * kSgemmMr, p0, kc, work);
      for (Index j0 = 0; j0 < n; j0 += kSgemmNr) {
        const Index nr = std::min(kSgemmNr, n - j0);
        const float* bj = kBRowMajor ? bp + j0 : bp + j0 * ldb;
        // A row-major B is not copied into a contiguous panel: its 12 floats per depth step are
        // ldb apart (with ldb = 128 in 8 of L1's sets, so the panel does not stay in L1), but
        // streaming it from L2 once per A panel, one line per 24 FMAs, measured faster than the
        // copy (docs/nn.md#gemm-kernel).
        for (Index q = 0; q * kSgemmMr < mc; ++q) {
          const Index r0 = q * kSgemmMr;
          const Index rows = std::min(kSgemmMr, mc - r0);
          float* cq = c + (i0 + r0) + j0 * ldc;
          // Panels before in_place are read in place; the packed ones follow in apack.
          const float* ap = q < in_place ? a + (i0 + r0) + p0 * lda : apack + (q - in_place) * kSgemmMr * kc;
          const Index as = q < in_place ? lda : kSgemmMr;
          const TileStore st{.load_c = ep.accumulate || !first,
                             .bias = first && ep.bias != nullptr ? ep.bias + i0 + r0 : nullptr,
                             .relu = last && ep.relu,
                             .gate = last && ep.gate != nullptr ? ep.gate + (i0 + r0) + j0 * ep.ldgate : nullptr,
                             .ldgate = ep.ldgate};
          const __mmask16 m0 = lanes(rows);
          if (rows > 16) {
            const __mmask16 m1 = lanes(rows - 16);
            if (nr == kSgemmNr)
              micro<kSgemmNr, true, kBRowMajor>(kc, ap, as, bj, ldb, cq, ldc, alpha, m0, m1, st);
            else
              micro_n<true, kBRowMajor>(nr, kc, ap, as, bj, ldb, cq, ldc, alpha, m0, m1, st);
          } else {
            micro_n<false, kBRowMajor>(nr, kc, ap, as, bj, ldb, cq, ldc, alpha, m0, 0, st);
          }
        }
      }
    }
  }
}

}  // namespace sgemm_impl

/// C (+)= alpha · A · B with the epilogue `ep` (see SgemmEpilogue and the comment at kSgemmMr).
/// `work` must hold sgemm_workspace(m, k, bl) floats; `bl` (1 <= kc <= kSgemmKcMax, mc >= 1)
/// defaults to this machine's blocking, other values are for tests.
inline void sgemm(Index m, Index n, Index k, const float* a, Index lda, bool a_row_major, const float* b,
                  Index ldb, bool b_row_major, float* c, Index ldc, float alpha, float* work,
                  const SgemmEpilogue& ep = {}, const SgemmBlocking& bl = sgemm_blocking()) {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {  // empty product: the epilogue still applies to C
    if (!ep.accumulate || ep.bias != nullptr || ep.relu || ep.gate != nullptr)
      for (Index j = 0; j < n; ++j)
        for (Index i = 0; i < m; ++i) {
          float v = (ep.accumulate ? c[i + j * ldc] : 0.0f) + (ep.bias != nullptr ? ep.bias[i] : 0.0f);
          if (ep.relu) v = v < 0.0f ? 0.0f : v;
          if (ep.gate != nullptr && !(ep.gate[i + j * ep.ldgate] > 0.0f)) v = 0.0f;
          c[i + j * ldc] = v;
        }
    return;
  }
  if (b_row_major) sgemm_impl::run<true>(m, n, k, a, lda, a_row_major, b, ldb, c, ldc, alpha, work, ep, bl);
  else sgemm_impl::run<false>(m, n, k, a, lda, a_row_major, b, ldb, c, ldc, alpha, work, ep, bl);
}

/// Floats `sgemm_pack` writes for an m × k A: every depth block's 32-row panels, m padded to 32.
[[nodiscard]] inline Index sgemm_packed_size(Index m, Index k) noexcept {
  return (m + kSgemmMr - 1) / kSgemmMr * kSgemmMr * std::max<Index>(k, 0);
}

/// Packs the whole m × k A (layouts as for `sgemm`) once, for products that reuse it (a weight
/// matrix applied at every step of a sequence): depth block p0 holds the panels of all m rows
/// at dst + p0 · m_pad, exactly as `sgemm` packs them block by block, so `sgemm_packed` gives
/// the same bits as `sgemm`. `dst` holds `sgemm_packed_size(m, k)` floats; `bl` must be the
/// blocking the products use.
inline void sgemm_pack(Index m, Index k, const float* a, Index lda, bool a_row_major, float* dst,
                       const SgemmBlocking& bl = sgemm_blocking()) {
  if (m <= 0 || k <= 0) return;
  const Index m_pad = (m + kSgemmMr - 1) / kSgemmMr * kSgemmMr;
  for (Index p0 = 0; p0 < k; p0 += bl.kc)
    sgemm_impl::pack_a(a, lda, a_row_major, m, 0, m, p0, std::min(bl.kc, k - p0), dst + p0 * m_pad);
}

/// `sgemm` with A packed beforehand by `sgemm_pack` (same m, k and blocking): no packing here.
inline void sgemm_packed(Index m, Index n, Index k, const float* packed, const float* b, Index ldb,
                         bool b_row_major, float* c, Index ldc, float alpha, const SgemmEpilogue& ep = {},
                         const SgemmBlocking& bl = sgemm_blocking()) {
  if (m <= 0 || n <= 0 || k <= 0) {
    if (m > 0 && n > 0) {  // empty product: the epilogue on its own, as sgemm does it
      float unused = 0.0f;
      sgemm(m, n, k, &unused, 1, false, b, ldb, b_row_major, c, ldc, alpha, &unused, ep, bl);
    }
    return;
  }
  if (b_row_major)
    sgemm_impl::run<true>(m, n, k, nullptr, 0, false, b, ldb, c, ldc, alpha, nullptr, ep, bl, packed);
  else
    sgemm_impl::run<false>(m, n, k, nullptr, 0, false, b, ldb, c, ldc, alpha, nullptr, ep, bl, packed);
}

#endif  // REMARL_HAS_SGEMM_AVX512

}  // namespace remarl::detail

#endif  // REMARL_DETAIL_SGEMM_AVX512_HPP
