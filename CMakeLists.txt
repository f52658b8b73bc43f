cmake_minimum_required(VERSION 3.25)
project(remarl VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Recursive reasoning for multi-agent policy gradients (header-only C++20)")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# ---- The library: header-only, needs Eigen alone ---------------------------------------------
add_library(remarl INTERFACE)
add_library(remarl::remarl ALIAS remarl)
target_include_directories(remarl INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(remarl INTERFACE cxx_std_20)
target_link_libraries(remarl INTERFACE Eigen3::Eigen)

option(REMARL_BUILD_TESTS "Build the Catch2 tests" ${PROJECT_IS_TOP_LEVEL})
option(REMARL_BUILD_EXAMPLES "Build the example programs" ${PROJECT_IS_TOP_LEVEL})
option(REMARL_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(REMARL_WITH_MUJOCO "Multi-agent MuJoCo environments (needs libmujoco-dev)" ON)
option(REMARL_WITH_MPI "MPI data-parallel training and sweeps (needs libopenmpi-dev openmpi-bin)" ON)
option(REMARL_NATIVE "Compile the project's own programs for this host's vector units (-march=native)" ON)
option(REMARL_WERROR "Treat warnings as errors in the project's own programs" OFF)
option(REMARL_SANITIZE "Build the project's own programs with AddressSanitizer and UBSan" OFF)

# ---- Optional MuJoCo part (remarl::mujoco) -----------------------------------------------------
include(cmake/RemarlMujoco.cmake)

# ---- Optional MPI part (remarl::mpi) -----------------------------------------------------------
include(cmake/RemarlMpi.cmake)

# ---- Optional JSON config reader (remarl::json): algorithms/config_json.hpp needs nlohmann-json --
find_package(nlohmann_json 3 QUIET)
set(REMARL_HAVE_JSON ${nlohmann_json_FOUND})
if(REMARL_HAVE_JSON)
  add_library(remarl_json INTERFACE)
  add_library(remarl::json ALIAS remarl_json)
  set_target_properties(remarl_json PROPERTIES EXPORT_NAME json)
  target_link_libraries(remarl_json INTERFACE remarl nlohmann_json::nlohmann_json)
  install(TARGETS remarl_json EXPORT remarlJsonTargets)
  install(EXPORT remarlJsonTargets NAMESPACE remarl:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/remarl)
  message(STATUS "remarl: nlohmann-json ${nlohmann_json_VERSION} found: configs from JSON (remarl::json) ON")
else()
  message(STATUS "remarl: nlohmann-json not found (apt-get install nlohmann-json3-dev): configs from JSON (remarl::json) OFF")
endif()

# ---- Flags for the project's own programs only (never exported) --------------------------------
add_library(remarl_warnings INTERFACE)
target_compile_options(remarl_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  $<$<BOOL:${REMARL_WERROR}>:-Werror>
  $<$<BOOL:${REMARL_NATIVE}>:-march=native>
  $<$<BOOL:${REMARL_SANITIZE}>:-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined>
  # GCC 12's -Wmaybe-uninitialized gives false positives under the sanitizers' instrumentation at
  # -O1 (inside Catch2 and Eigen's AVX-512 reductions); the Release build keeps the warning.
  $<$<AND:$<BOOL:${REMARL_SANITIZE}>,$<CXX_COMPILER_ID:GNU>>:-Wno-maybe-uninitialized>
  # GCC < 13 reports _mm512_undefined_ps() inside its own avx512fintrin.h as "used uninitialized"
  # once Eigen's AVX-512 kernels are inlined (GCC bug 105593, fixed in GCC 13).
  $<$<AND:$<BOOL:${REMARL_NATIVE}>,$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-uninitialized -Wno-maybe-uninitialized>)
target_link_options(remarl_warnings INTERFACE
  $<$<BOOL:${REMARL_SANITIZE}>:-fsanitize=address,undefined>)
# ---- Optional compiled mode (remarl::compiled), in the manner of fmt ----------------------------
# Header-only stays the default. With REMARL_COMPILED=ON, remarl::compiled is a static library
# holding explicit instantiations of the default learners (src/*.cpp); it defines REMARL_COMPILED
# for its users, whose translation units then see `extern template` declarations of them and
# compile their declarations only (docs/architecture.md#compiled-mode). Its code is compiled for
# one instruction set, so it passes -march=native to its users when REMARL_NATIVE is ON (their
# translation units must compile remarl into the same ABI namespace, core/abi.hpp).
option(REMARL_COMPILED "Also build remarl::compiled: the default learners compiled once (faster user builds)" OFF)
if(REMARL_COMPILED)
  add_library(remarl_compiled STATIC src/ppo_learner.cpp src/recurrent_ppo_learner.cpp src/value_based.cpp)
  add_library(remarl::compiled ALIAS remarl_compiled)
  set_target_properties(remarl_compiled PROPERTIES EXPORT_NAME compiled POSITION_INDEPENDENT_CODE ON)
  target_link_libraries(remarl_compiled PUBLIC remarl PRIVATE $<BUILD_INTERFACE:remarl_warnings>)
  target_compile_definitions(remarl_compiled PUBLIC REMARL_COMPILED=1)
  target_compile_options(remarl_compiled PUBLIC $<$<BOOL:${REMARL_NATIVE}>:-march=native>)
  # remarl/compiled_abi.hpp (cmake/RemarlCompiledAbi.cmake, below): the library's ABI namespace.
  target_include_directories(remarl_compiled PUBLIC $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
endif()
message(STATUS "remarl: compiled mode (remarl::compiled) ${REMARL_COMPILED}")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES AND PROJECT_IS_TOP_LEVEL)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
if(REMARL_COMPILED)
  include(cmake/RemarlCompiledAbi.cmake)
endif()

if(REMARL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(REMARL_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(REMARL_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
add_subdirectory(python)  # the optional Python module (docs/python.md)

# ---- Install and package config ----------------------------------------------------------------
install(TARGETS remarl EXPORT remarlTargets)
if(REMARL_COMPILED)
  install(TARGETS remarl_compiled EXPORT remarlTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(FILES ${PROJECT_BINARY_DIR}/include/remarl/compiled_abi.hpp DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/remarl)
endif()
# The optional parts' headers are installed only with their components (they need MuJoCo / MPI).
set(_remarl_header_excludes "")
if(NOT REMARL_HAVE_MUJOCO)
  list(APPEND _remarl_header_excludes PATTERN "mujoco.hpp" EXCLUDE PATTERN "mujoco" EXCLUDE)
endif()
if(NOT REMARL_HAVE_MPI)
  list(APPEND _remarl_header_excludes PATTERN "mpi.hpp" EXCLUDE PATTERN "mpi" EXCLUDE)
endif()
if(NOT REMARL_HAVE_JSON)
  list(APPEND _remarl_header_excludes PATTERN "config_json.hpp" EXCLUDE)
endif()
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} ${_remarl_header_excludes})
install(EXPORT remarlTargets NAMESPACE remarl:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/remarl)
configure_package_config_file(cmake/remarlConfig.cmake.in
  ${PROJECT_BINARY_DIR}/remarlConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/remarl)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/remarlConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/remarlConfig.cmake ${PROJECT_BINARY_DIR}/remarlConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/remarl)
