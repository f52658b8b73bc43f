# The ABI namespace (include/remarl/core/abi.hpp; docs/architecture.md#abi-namespace): one program
# whose two translation units are compiled with different -m flags, each calling remarl's GEMM.
# x86-64 with GCC or Clang only (the flags and __builtin_cpu_supports are theirs).
include(CheckCXXCompilerFlag)
set(_abi_avx512_flags -mavx512f -mavx512dq -mavx512bw -mavx512vl -mavx2 -mfma)
list(JOIN _abi_avx512_flags " " _abi_avx512_flags_text)
check_cxx_compiler_flag("${_abi_avx512_flags_text}" REMARL_CXX_ACCEPTS_AVX512_FLAGS)

# Every public header opens remarl's namespace through the tag (a header that wrote a plain
# `namespace remarl {` would put its inline functions back under one name for every ISA).
add_test(NAME abi:headers_use_the_tag
  COMMAND ${CMAKE_COMMAND} -DINCLUDE_DIR=${PROJECT_SOURCE_DIR}/include -P ${CMAKE_CURRENT_SOURCE_DIR}/check_headers.cmake)
set_tests_properties(abi:headers_use_the_tag PROPERTIES LABELS unit)

if(NOT (CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang"
        AND REMARL_CXX_ACCEPTS_AVX512_FLAGS))
  return()
endif()

# Not linked to remarl_warnings: its -march=native would give both translation units the host's
# ISA. The generic one gets the compiler's defaults (x86-64: SSE2), the other one AVX-512.
set_source_files_properties(tu_avx512.cpp PROPERTIES COMPILE_OPTIONS
  "${_abi_avx512_flags};$<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-uninitialized;-Wno-maybe-uninitialized>")
foreach(_variant tagged control)
  # tu_generic.cpp is linked before tu_avx512.cpp: where one definition is kept (the control), it
  # is the generic one, which runs on any x86-64 CPU.
  add_executable(remarl_abi_${_variant} main.cpp tu_generic.cpp tu_avx512.cpp)
  target_link_libraries(remarl_abi_${_variant} PRIVATE remarl::remarl)
  target_compile_options(remarl_abi_${_variant} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                         $<$<BOOL:${REMARL_WERROR}>:-Werror>)
endforeach()
# The control: remarl without the tag, i.e. one namespace name whatever the flags.
target_compile_definitions(remarl_abi_control PRIVATE REMARL_ABI_NAMESPACE=remarl_abi_control)

add_test(NAME abi:two_isas_two_definitions COMMAND remarl_abi_tagged)
add_test(NAME abi:control_without_tag_one_definition COMMAND remarl_abi_control --control)
# The same seen in the symbol tables (nm -C): two gemm<float, 0, 0> symbols, one per ISA
# namespace, in the tagged program; one in the control.
add_test(NAME abi:symbols
  COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DTAGGED=$<TARGET_FILE:remarl_abi_tagged>
          -DCONTROL=$<TARGET_FILE:remarl_abi_control> -P ${CMAKE_CURRENT_SOURCE_DIR}/check_symbols.cmake)
set_tests_properties(abi:two_isas_two_definitions abi:control_without_tag_one_definition abi:symbols
                     PROPERTIES LABELS unit SKIP_RETURN_CODE 77)
