// tests/abi/tu.hpp — what each translation unit of the ABI-namespace test reports about itself.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_ABI_TU_HPP
#define REMARL_TESTS_ABI_TU_HPP

// Deliberately free of remarl and Eigen types: the two translation units behind these
// declarations are compiled with different -m flags, so nothing of remarl may cross between them.
namespace remarl_abi_test {

/// One translation unit's view of remarl.
struct TuReport {
  const char* abi_namespace;  ///< remarl::kAbiNamespace as this translation unit sees it
  bool own_kernel;            ///< REMARL_NN_OWN_SGEMM in this translation unit
  const void* gemm_address;   ///< &remarl::nn::detail::gemm<float, ColMajor, ColMajor>, as an address
  double max_error;           ///< |C - A·B| of one 40 × 24 × 36 product through that gemm, vs double
  const char* failure;        ///< what the gemm call threw (then max_error is infinite), or null
};

/// Built with AVX-512 flags (tu_avx512.cpp); call only on a CPU that has AVX-512F.
TuReport avx512_tu();
/// Built with the compiler's default flags (tu_generic.cpp).
TuReport generic_tu();

}  // namespace remarl_abi_test

#endif  // REMARL_TESTS_ABI_TU_HPP
