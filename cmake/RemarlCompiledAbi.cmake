# The ABI namespace remarl::compiled is built in (core/abi.hpp: it follows the instruction-set
# flags), found at configure time by compiling cmake/compiled_abi_probe.cpp with the library's
# flags, and written to ${PROJECT_BINARY_DIR}/include/remarl/compiled_abi.hpp (installed with the
# library). core/abi.hpp compares it with each including translation unit's, so a translation unit
# compiled for other instruction sets gets a compile-time message naming both instead of a link
# error. Sets REMARL_COMPILED_ABI_NAME.
set(_remarl_abi_config "${CMAKE_BUILD_TYPE}")
if(_remarl_abi_config STREQUAL "")
  set(_remarl_abi_config Release)
endif()
string(TOUPPER "${_remarl_abi_config}" _remarl_abi_config_upper)
set(_remarl_abi_extra "")
if(REMARL_NATIVE)
  set(_remarl_abi_extra "-march=native")
endif()
string(STRIP "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_remarl_abi_config_upper}} ${_remarl_abi_extra}" _remarl_abi_flags)
set(_remarl_abi_key "${CMAKE_CXX_COMPILER} ${CMAKE_CXX_COMPILER_VERSION} ${_remarl_abi_flags}")
if(NOT REMARL_COMPILED_ABI_NAME OR NOT _remarl_abi_key STREQUAL "${REMARL_COMPILED_ABI_KEY_}")
  get_target_property(_remarl_eigen_dirs Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
  set(CMAKE_TRY_COMPILE_CONFIGURATION ${_remarl_abi_config})
  set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
  try_compile(_remarl_abi_ok "${PROJECT_BINARY_DIR}/remarl_compiled_abi_probe"
    SOURCES "${PROJECT_SOURCE_DIR}/cmake/compiled_abi_probe.cpp"
    CMAKE_FLAGS "-DINCLUDE_DIRECTORIES=${PROJECT_SOURCE_DIR}/include;${_remarl_eigen_dirs}"
    COMPILE_DEFINITIONS ${_remarl_abi_extra}
    CXX_STANDARD 20
    OUTPUT_VARIABLE _remarl_abi_out
    COPY_FILE "${PROJECT_BINARY_DIR}/remarl_compiled_abi_probe.a")
  unset(CMAKE_TRY_COMPILE_TARGET_TYPE)
  unset(CMAKE_TRY_COMPILE_CONFIGURATION)
  set(_remarl_abi_name "")
  if(_remarl_abi_ok)
    file(STRINGS "${PROJECT_BINARY_DIR}/remarl_compiled_abi_probe.a" _remarl_abi_name REGEX "REMARL_ABI_NAME=\\[[A-Za-z0-9_]+\\]")
    string(REGEX REPLACE ".*REMARL_ABI_NAME=\\[([A-Za-z0-9_]+)\\].*" "\\1" _remarl_abi_name "${_remarl_abi_name}")
  endif()
  if(_remarl_abi_name STREQUAL "")
    message(FATAL_ERROR "remarl: could not find the ABI namespace of remarl::compiled (cmake/compiled_abi_probe.cpp "
                        "compiled with '${_remarl_abi_flags}'):\n${_remarl_abi_out}")
  endif()
  set(REMARL_COMPILED_ABI_NAME ${_remarl_abi_name} CACHE INTERNAL "the ABI namespace remarl::compiled is built in")
  set(REMARL_COMPILED_ABI_KEY_ "${_remarl_abi_key}" CACHE INTERNAL "the compiler and flags it was found for")
endif()
if(_remarl_abi_flags STREQUAL "")
  set(_remarl_abi_flags_text "the compiler's default flags")
else()
  string(REPLACE "\\" "\\\\" _remarl_abi_flags_text "${_remarl_abi_flags}")
  string(REPLACE "\"" "\\\"" _remarl_abi_flags_text "${_remarl_abi_flags_text}")
endif()
configure_file("${PROJECT_SOURCE_DIR}/cmake/compiled_abi.hpp.in" "${PROJECT_BINARY_DIR}/include/remarl/compiled_abi.hpp" @ONLY)
message(STATUS "remarl: remarl::compiled is built in the ABI namespace ${REMARL_COMPILED_ABI_NAME} (${_remarl_abi_flags_text})")
