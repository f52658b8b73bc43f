# cmake -DNM=... -DTAGGED=... -DCONTROL=... -P check_symbols.cmake: the tagged program holds one
# remarl::<isa>::nn::detail::gemm<float, 0, 0> per ISA namespace (two), the control holds one.
# Eigen's weak symbols are listed for information: they have one name per program whatever the
# flags (what the tag does not cover; docs/architecture.md#abi-namespace).
function(gemm_symbols binary out_var)
  execute_process(COMMAND ${NM} -C ${binary} OUTPUT_VARIABLE _syms RESULT_VARIABLE _rc)
  if(NOT _rc EQUAL 0)
    message(FATAL_ERROR "${NM} -C ${binary} failed (${_rc})")
  endif()
  string(REGEX MATCHALL "[^\n]*remarl::[A-Za-z0-9_]+::nn::detail::gemm<float, 0, 0>\\([^\n]*" _lines "${_syms}")
  set(${out_var} "${_lines}" PARENT_SCOPE)
  # Eigen's weak (W) symbols: one definition per program, shared by both translation units,
  # whatever the tag does (the optimiser's local clones, "t", are per translation unit).
  string(REGEX MATCHALL "[^\n]* W [^\n]*Eigen::[^\n(]*" _eigen "${_syms}")
  list(LENGTH _eigen _ne)
  message(STATUS "${binary}: ${_ne} weak symbol(s) of namespace Eigen, one definition each for both translation units:")
  foreach(_l IN LISTS _eigen)
    string(REGEX REPLACE "^[0-9a-f]+ W " "" _l "${_l}")
    message(STATUS "    ${_l}")
  endforeach()
endfunction()

gemm_symbols(${TAGGED} _tagged)
set(_namespaces "")
foreach(_l IN LISTS _tagged)
  message(STATUS "tagged:  ${_l}")
  string(REGEX REPLACE ".*remarl::([A-Za-z0-9_]+)::nn::detail::gemm.*" "\\1" _ns "${_l}")
  list(APPEND _namespaces ${_ns})
endforeach()
list(REMOVE_DUPLICATES _namespaces)
list(LENGTH _namespaces _n)
if(NOT _n EQUAL 2)
  message(FATAL_ERROR "expected gemm<float, 0, 0> in two ABI namespaces in ${TAGGED}, found ${_n}: ${_namespaces}")
endif()

gemm_symbols(${CONTROL} _control)
list(LENGTH _control _nc)
foreach(_l IN LISTS _control)
  message(STATUS "control: ${_l}")
endforeach()
if(NOT _nc EQUAL 1)
  message(FATAL_ERROR "expected one gemm<float, 0, 0> in the control ${CONTROL} (the linker keeps one), found ${_nc}")
endif()
message(STATUS "two definitions with the tag (${_namespaces}), one without")
