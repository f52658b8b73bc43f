// remarl/core/abi.hpp — the ABI namespace: remarl compiled for one instruction set gets its own symbol names.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_ABI_HPP
#define REMARL_CORE_ABI_HPP

// Eigen first: its EIGEN_VECTORIZE_* macros say which vector unit its packets (and so every
// Eigen expression inlined into remarl's functions) are compiled for in this translation unit.
#include <Eigen/Core>

/// @file
/// Every remarl declaration lives in an inline namespace named after the instruction sets this
/// translation unit compiles remarl's code for, e.g. `remarl::isa_avx512dq_fma_sgemm::nn::Mlp`
/// under -march=native on an AVX-512 machine, `remarl::isa_sse2::nn::Mlp` with GCC's default
/// x86-64 flags. Users write `remarl::nn::Mlp` as before (the namespace is inline).
///
/// Why: remarl is header-only, so each of its inline functions and templates is compiled again
/// in every translation unit that uses it, and with other flags it is other code: the AVX-512
/// GEMM kernel (detail/sgemm_avx512.hpp) exists only under -mavx512f, and Eigen's packets inside
/// every remarl function are 16, 8 or 4 floats wide. Two translation units of one program built
/// with different -m flags then hold two different definitions of, say,
/// `remarl::nn::detail::gemm<float, 0, 0>` under one mangled name, which the C++ standard calls
/// an ODR violation and the linker resolves silently by keeping one of them for both: the
/// generic translation unit may then run AVX-512 instructions (SIGILL on a CPU without them), or
/// the AVX-512 one may lose its kernel, depending on link order. With the tag the two are
/// distinct symbols and each translation unit runs its own (tests/abi/, ctest abi:*).
///
/// What the tag covers and what it does not: docs/architecture.md#abi-namespace. In short, it
/// covers remarl's own functions, classes and variables; Eigen's (and the standard library's)
/// templates instantiated on Eigen's own types keep one name per program, which Eigen does not
/// support mixing either, and remarl types in the interface between two translation units built
/// with different flags are different types there (a link error, which is the point).
///
/// The name is computed below; a program may define REMARL_ABI_NAMESPACE (an identifier) itself,
/// e.g. to pin one name, but then the same name in translation units compiled with different
/// flags brings the ODR violation back (tests/abi/ does that on purpose, as its control).

// ---- remarl's own AVX-512 GEMM kernel (used by nn/gemm.hpp) -----------------------------------
// Decided here, once, because the kernel's presence is part of the ABI name.
#if defined(__AVX512F__)
#define REMARL_HAS_SGEMM_AVX512 1
#else
#define REMARL_HAS_SGEMM_AVX512 0
#endif
/// Define REMARL_NN_EIGEN_GEMM to route every float product through Eigen's kernel even when the
/// AVX-512 kernel is available (for comparisons); it changes the ABI name too.
#if REMARL_HAS_SGEMM_AVX512 && !defined(REMARL_NN_EIGEN_GEMM)
#define REMARL_NN_OWN_SGEMM 1
#else
#define REMARL_NN_OWN_SGEMM 0
#endif

#ifndef REMARL_ABI_NAMESPACE

// ---- The widest vector unit Eigen's packets use (Eigen/src/Core/util/ConfigureVectorization.h) --
#if !defined(EIGEN_VECTORIZE)
#define REMARL_ABI_ISA_ isa_novec  // EIGEN_DONT_VECTORIZE, or no vector unit Eigen knows
#elif defined(EIGEN_VECTORIZE_AVX512) && defined(EIGEN_VECTORIZE_AVX512DQ)
#define REMARL_ABI_ISA_ isa_avx512dq
#elif defined(EIGEN_VECTORIZE_AVX512)
#define REMARL_ABI_ISA_ isa_avx512
#elif defined(EIGEN_VECTORIZE_AVX2)
#define REMARL_ABI_ISA_ isa_avx2
#elif defined(EIGEN_VECTORIZE_AVX)
#define REMARL_ABI_ISA_ isa_avx
#elif defined(EIGEN_VECTORIZE_SSE4_2)
#define REMARL_ABI_ISA_ isa_sse42
#elif defined(EIGEN_VECTORIZE_SSE4_1)
#define REMARL_ABI_ISA_ isa_sse41
#elif defined(EIGEN_VECTORIZE_SSSE3)
#define REMARL_ABI_ISA_ isa_ssse3
#elif defined(EIGEN_VECTORIZE_SSE3)
#define REMARL_ABI_ISA_ isa_sse3
#elif defined(EIGEN_VECTORIZE_SSE2)
#define REMARL_ABI_ISA_ isa_sse2
#elif defined(EIGEN_VECTORIZE_SVE)
#define REMARL_ABI_ISA_ isa_sve
#elif defined(EIGEN_VECTORIZE_NEON)
#define REMARL_ABI_ISA_ isa_neon
#elif defined(EIGEN_VECTORIZE_VSX)
#define REMARL_ABI_ISA_ isa_vsx
#elif defined(EIGEN_VECTORIZE_ALTIVEC)
#define REMARL_ABI_ISA_ isa_altivec
#elif defined(EIGEN_VECTORIZE_ZVECTOR)
#define REMARL_ABI_ISA_ isa_zvector
#elif defined(EIGEN_VECTORIZE_MSA)
#define REMARL_ABI_ISA_ isa_msa
#else
#define REMARL_ABI_ISA_ isa_vec  // a vector unit this list does not name yet
#endif

// Fused multiply-add changes results (one rounding instead of two), so it is its own part.
#if defined(EIGEN_VECTORIZE_FMA)
#define REMARL_ABI_FMA_ _fma
#else
#define REMARL_ABI_FMA_
#endif
#if REMARL_NN_OWN_SGEMM
#define REMARL_ABI_GEMM_ _sgemm
#else
#define REMARL_ABI_GEMM_
#endif

#define REMARL_ABI_CAT_(a, b) a##b
#define REMARL_ABI_CAT(a, b) REMARL_ABI_CAT_(a, b)
/// The inline namespace that holds all of remarl: `namespace remarl::inline REMARL_ABI_NAMESPACE`.
#define REMARL_ABI_NAMESPACE REMARL_ABI_CAT(REMARL_ABI_CAT(REMARL_ABI_ISA_, REMARL_ABI_FMA_), REMARL_ABI_GEMM_)

#endif  // REMARL_ABI_NAMESPACE

#define REMARL_ABI_STRINGIZE_(x) #x
#define REMARL_ABI_STRINGIZE(x) REMARL_ABI_STRINGIZE_(x)

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The name of the ABI namespace this translation unit compiles remarl into (e.g.
/// "isa_avx512dq_fma_sgemm"); for diagnostics and tests.
inline constexpr const char* kAbiNamespace = REMARL_ABI_STRINGIZE(REMARL_ABI_NAMESPACE);

}  // namespace remarl::REMARL_ABI_NAMESPACE

// ---- Compiled mode: the translation unit's ABI namespace must be the library's ----------------
// remarl::compiled (REMARL_COMPILED) holds its instantiations in the ABI namespace of the flags it
// was built with, recorded by remarl's CMake build in remarl/compiled_abi.hpp; a translation unit
// compiled for other instruction sets would declare them in another namespace and fail to link.
#ifdef REMARL_COMPILED
#if !__has_include("remarl/compiled_abi.hpp")
#error "REMARL_COMPILED is defined but remarl/compiled_abi.hpp (written by remarl's CMake build of remarl::compiled) is not on the include path: link the CMake target remarl::compiled rather than defining REMARL_COMPILED"
#else
#include "remarl/compiled_abi.hpp"
namespace remarl::inline REMARL_ABI_NAMESPACE::detail {
constexpr bool same_abi_name(const char* a, const char* b) noexcept {
  for (; *a != '\0' && *a == *b; ++a, ++b) {
  }
  return *a == *b;
}
}  // namespace remarl::REMARL_ABI_NAMESPACE::detail
static_assert(remarl::detail::same_abi_name(remarl::kAbiNamespace, REMARL_COMPILED_ABI_NAME),
              "remarl::compiled was built for the ABI namespace " REMARL_COMPILED_ABI_NAME
              ", but this translation unit compiles remarl into " REMARL_ABI_STRINGIZE(REMARL_ABI_NAMESPACE)
              " (other instruction-set flags, core/abi.hpp), so it would not link: compile it with the flags the "
              "library was built with (" REMARL_COMPILED_ABI_FLAGS "), or build remarl::compiled with your flags "
              "(cmake -DCMAKE_CXX_FLAGS=..., -DREMARL_NATIVE=OFF for the compiler's default instruction sets)");
#endif
#endif  // REMARL_COMPILED

#endif  // REMARL_CORE_ABI_HPP
