// tests/abi/main.cpp — two translation units built with different -m flags call remarl's GEMM.
// SPDX-License-Identifier: MIT
//
// `remarl_abi_tagged`: each translation unit must have its own definition of
// remarl::nn::detail::gemm<float, ColMajor, ColMajor> (distinct addresses, distinct ABI
// namespaces, the AVX-512 one with remarl's kernel), and both must compute the product.
// `remarl_abi_control`: the same sources with REMARL_ABI_NAMESPACE pinned to one name in both,
// i.e. remarl without the tag: the linker keeps one definition for both translation units (one
// address), which shows that the tagged run's check could fail. Exit 77 (skipped) on a CPU without
// AVX-512F, where the AVX-512 translation unit cannot run.
//
// Only plain types cross between the translation units (tu.hpp): remarl types differ between them
// by design, and Eigen's own templates are merged by the linker whatever remarl does.
#include <cstdio>
#include <cstring>

#include "tu.hpp"

namespace {

void print(const char* who, const remarl_abi_test::TuReport& r) {
  std::printf("%-8s abi namespace %-28s own AVX-512 kernel %-3s gemm<float,0,0> at %p, max |error| %.2e\n", who,
              r.abi_namespace, r.own_kernel ? "yes" : "no", r.gemm_address, r.max_error);
  if (r.failure != nullptr) std::printf("         its gemm call threw: %s\n", r.failure);
}

int check(bool ok, const char* what) {
  std::printf("%s: %s\n", ok ? "ok  " : "FAIL", what);
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const bool control = argc > 1 && std::strcmp(argv[1], "--control") == 0;
  // Checked before either translation unit runs: inline code outside remarl's namespace (Eigen's,
  // the standard library's) may be the AVX-512 translation unit's copy in both.
  if (!__builtin_cpu_supports("avx512f")) {
    std::printf("skipped: this CPU has no AVX-512F, so the AVX-512 translation unit cannot run\n");
    return 77;
  }
  const auto generic = remarl_abi_test::generic_tu();
  print("generic", generic);
  const auto avx512 = remarl_abi_test::avx512_tu();
  print("avx512", avx512);
  int failures = 0;
  const bool computed = generic.max_error < 1e-4 && avx512.max_error < 1e-4;
  if (control) {
    // Informational: what the merged definition did to the translation unit that lost its own
    // (depends on link order and flags; with tu_generic.cpp first, the AVX-512 one runs the
    // generic gemm on a workspace sized for its own kernel, and the size check throws).
    std::printf("info: both translation units computed A·B correctly: %s\n", computed ? "yes" : "no");
    failures += check(std::strcmp(generic.abi_namespace, avx512.abi_namespace) == 0,
                      "control: both translation units use the one pinned namespace");
    failures += check(generic.gemm_address == avx512.gemm_address,
                      "control: without the tag the linker kept one gemm definition for both (the ODR "
                      "violation the tag prevents)");
  } else {
    failures += check(computed, "both translation units compute A·B");
    failures += check(std::strcmp(generic.abi_namespace, avx512.abi_namespace) != 0,
                      "the two translation units compile remarl into different ABI namespaces");
    failures += check(std::strncmp(avx512.abi_namespace, "isa_avx512", 10) == 0 && avx512.own_kernel,
                      "the AVX-512 translation unit's namespace names AVX-512 and it has remarl's kernel");
    failures += check(!generic.own_kernel, "the generic translation unit has no AVX-512 kernel");
    failures += check(generic.gemm_address != avx512.gemm_address,
                      "each translation unit runs its own gemm<float, ColMajor, ColMajor> (two definitions)");
  }
  return failures == 0 ? 0 : 1;
}
