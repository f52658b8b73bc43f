# remarl's libFuzzer targets: a project of its own, configured with clang (libFuzzer is clang's;
# the main build uses g++), on top of the main project's targets (added below with its tests,
# examples and benchmarks off). tests/fuzz/run.sh configures, builds and runs it; scripts/test.sh
# calls that as its fuzz stage. See tests/fuzz/README.md.
#   cmake -S tests/fuzz -B build/ci-fuzz -DCMAKE_CXX_COMPILER=clang++-16
cmake_minimum_required(VERSION 3.25)
project(remarl_fuzz LANGUAGES CXX)

if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "remarl fuzz targets: libFuzzer needs clang (configure with -DCMAKE_CXX_COMPILER=clang++-16; "
                      "Debian: apt-get install clang-16 libfuzzer-16-dev); got ${CMAKE_CXX_COMPILER_ID}")
endif()
include(CheckCXXSourceCompiles)
set(CMAKE_REQUIRED_FLAGS "-fsanitize=fuzzer")
check_cxx_source_compiles("
  #include <cstddef>
  #include <cstdint>
  extern \"C\" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }" REMARL_HAVE_LIBFUZZER)
unset(CMAKE_REQUIRED_FLAGS)
if(NOT REMARL_HAVE_LIBFUZZER)
  message(FATAL_ERROR "remarl fuzz targets: ${CMAKE_CXX_COMPILER} cannot link -fsanitize=fuzzer "
                      "(Debian: apt-get install libfuzzer-16-dev)")
endif()
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# The main project's library targets only (remarl::remarl, remarl::mujoco); MPI is not fuzzed.
set(REMARL_BUILD_TESTS OFF CACHE BOOL "" FORCE)
set(REMARL_BUILD_EXAMPLES OFF CACHE BOOL "" FORCE)
set(REMARL_BUILD_BENCHMARKS OFF CACHE BOOL "" FORCE)
set(REMARL_WITH_MPI OFF CACHE BOOL "" FORCE)
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../.. remarl EXCLUDE_FROM_ALL)
# The main project's REMARL_HAVE_MUJOCO is set in its own directory scope: test its target here.
if(TARGET remarl::mujoco)
  set(REMARL_FUZZ_MUJOCO ON)
  message(STATUS "remarl fuzz: MuJoCo found: mujoco_replay and the MuJoCo plug-in of the train targets ON")
else()
  set(REMARL_FUZZ_MUJOCO OFF)
  message(STATUS "remarl fuzz: no MuJoCo: mujoco_replay and the MuJoCo plug-in of the train targets OFF")
endif()
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# Every object is instrumented for coverage (fuzzer-no-link), ASan and UBSan (any UB report is
# fatal); the targets link libFuzzer's main. -g1: stacks with lines. NDEBUG stays undefined, so
# REMARL_ASSERT and Eigen's range assertions are checked too.
# The small targets (checkpoint_reader and the replay writers) are built -O1 with all of UBSan.
# REMARL_FUZZ_QUICK_BUILD (CI's default) builds the heavy objects (remarl-train's plug-ins and the
# train and remarl-env harnesses: 11 of the 14 objects, over 4/5 of the build's CPU time) -O0, without
# debug info (stacks name functions, not lines) and without UBSan's alignment, null,
# pointer-overflow, object-size, vptr and function checks: that cuts the build, most of the fuzz
# stage's time, to under half. ASan still catches what those checks would reach through a bad
# pointer (null, out of bounds) when it is dereferenced; every check of values (integer overflow,
# float-to-int casts, shifts, division, enums, bools, bounds) stays. OFF: those objects -O1 -g1
# with all of UBSan, for long runs and for reproducing a finding with line numbers (README.md).
option(REMARL_FUZZ_QUICK_BUILD "Heavy fuzz objects -O0 with UBSan's value checks only (CI)" ON)
set(_san -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
add_library(remarl_fuzz_flags INTERFACE)
target_compile_options(remarl_fuzz_flags INTERFACE -g1 -UNDEBUG -fsanitize=fuzzer-no-link ${_san})
target_link_options(remarl_fuzz_flags INTERFACE ${_san})
target_link_libraries(remarl_fuzz_flags INTERFACE remarl::remarl CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_features(remarl_fuzz_flags INTERFACE cxx_std_20)
add_library(remarl_fuzz_light INTERFACE)
target_compile_options(remarl_fuzz_light INTERFACE -O1)
add_library(remarl_fuzz_heavy INTERFACE)
if(REMARL_FUZZ_QUICK_BUILD)
  target_compile_options(remarl_fuzz_heavy INTERFACE -O0 -g0 -fno-sanitize=alignment,null,pointer-overflow,object-size,vptr,function)
  message(STATUS "remarl fuzz: REMARL_FUZZ_QUICK_BUILD=ON: plug-ins and harnesses -O0 -g0 with UBSan's value checks (CI)")
else()
  target_compile_options(remarl_fuzz_heavy INTERFACE -O1)
  message(STATUS "remarl fuzz: REMARL_FUZZ_QUICK_BUILD=OFF: every object -O1 with all of UBSan")
endif()

set(_examples ${CMAKE_CURRENT_SOURCE_DIR}/../../examples)
function(remarl_fuzz_target name weight)
  add_executable(${name}_fuzz ${name}_fuzz.cpp ${ARGN})
  target_link_libraries(${name}_fuzz PRIVATE remarl_fuzz_flags remarl_fuzz_${weight})
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
endfunction()

remarl_fuzz_target(checkpoint_reader light)
remarl_fuzz_target(smax_replay light)

# remarl-train's plug-ins, compiled once for both train targets (they register themselves).
file(GLOB _plugins ${_examples}/train/*_plugin.cpp)
if(NOT REMARL_FUZZ_MUJOCO)
  list(FILTER _plugins EXCLUDE REGEX "_mujoco_plugin\\.cpp$")
endif()
add_library(remarl_fuzz_train_plugins OBJECT ${_plugins})
target_link_libraries(remarl_fuzz_train_plugins PRIVATE remarl_fuzz_flags remarl_fuzz_heavy $<$<BOOL:${REMARL_FUZZ_MUJOCO}>:remarl::mujoco>)
foreach(_t train_resume train_config)
  remarl_fuzz_target(${_t} heavy $<TARGET_OBJECTS:remarl_fuzz_train_plugins>)
  if(REMARL_FUZZ_MUJOCO)
    target_link_libraries(${_t}_fuzz PRIVATE remarl::mujoco)
  endif()
endforeach()
target_compile_definitions(train_resume_fuzz PRIVATE REMARL_FUZZ_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/configs")

# remarl-env's main() renamed, with its families.
set(_env ${_examples}/remarl_env)
set(_env_sources ${_env}/main.cpp ${_env}/smax_family.cpp)
if(REMARL_FUZZ_MUJOCO)
  list(APPEND _env_sources ${_env}/mujoco_family.cpp)
endif()
remarl_fuzz_target(remarl_env heavy ${_env_sources})
set_source_files_properties(${_env}/main.cpp PROPERTIES COMPILE_DEFINITIONS main=remarl_env_main)
target_compile_definitions(remarl_env_fuzz PRIVATE REMARL_ENV_HAVE_SMAX=1 $<$<BOOL:${REMARL_FUZZ_MUJOCO}>:REMARL_ENV_HAVE_MUJOCO=1>)
if(REMARL_FUZZ_MUJOCO)
  target_link_libraries(remarl_env_fuzz PRIVATE remarl::mujoco)
  remarl_fuzz_target(mujoco_replay light)
  target_link_libraries(mujoco_replay_fuzz PRIVATE remarl::mujoco)
endif()
