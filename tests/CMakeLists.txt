find_package(Catch2 2.13 REQUIRED)
include(Catch)

# ---- How the tests are compiled (CI time: docs/architecture.md#build-time) ----------------------
# Catch2's runner (its whole implementation, ~25 s of CPU per compile) and the allocation counter
# are compiled once and linked into every test binary.
add_library(remarl_test_main OBJECT main.cpp alloc_counter.cpp)
target_link_libraries(remarl_test_main PUBLIC remarl::remarl remarl_warnings Catch2::Catch2)
target_include_directories(remarl_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The runner is the test framework's code, not remarl's: unoptimised (and, in the sanitizer build,
# uninstrumented) it compiles in half the time; the tests themselves keep every flag.
set_source_files_properties(main.cpp PROPERTIES COMPILE_OPTIONS "-O0;$<$<BOOL:${REMARL_SANITIZE}>:-fno-sanitize=all>")

# One translation unit per test area (CMake unity groups): the heavy headers a test area shares
# (the PPO learner, the MLP and its GEMM kernel, the remarl-train harness, Catch2's macros) are
# parsed, instantiated and optimised once per area instead of once per file. A file joins the
# first area whose pattern matches its name; a file that matches none compiles on its own.
# -DREMARL_UNITY_TESTS=OFF compiles every file on its own (quicker rebuilds while editing one).
option(REMARL_UNITY_TESTS "Compile each test area as one translation unit" ON)
set(REMARL_TEST_AREAS
  "nn:^nn_"
  "train:^train_"
  "learning:^(ppo_coordination|smax_statistics|value_based_coordination)_"
  "smax:^smax_"
  "mujoco:^(models|dynamics)_"
  "ppo:^(ppo|happo)_learner_"
  "recurrent:^recurrent_ppo_"
  "offpolicy:^(episode_buffer|value_based|replay_buffer|deterministic_joint_critic|mixer|off_policy_learner|off_policy_runner)_"
  "core:^(core|concepts|gae|importance_ratio|ppo_loss|pola_gradient|meetup|recursion|runner|checkpoint|evaluate)_")
function(remarl_test_binary target prefix label)
  add_executable(${target} ${ARGN})
  target_link_libraries(${target} PRIVATE remarl_test_main)
  if(REMARL_UNITY_TESTS)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE GROUP)
    foreach(_src IN LISTS ARGN)
      get_filename_component(_name ${_src} NAME)
      foreach(_area IN LISTS REMARL_TEST_AREAS)
        string(REPLACE ":" ";" _pair "${_area}")
        list(GET _pair 0 _group)
        list(GET _pair 1 _regex)
        if(_name MATCHES "${_regex}")
          set_source_files_properties(${_src} PROPERTIES UNITY_GROUP ${_group})
          break()
        endif()
      endforeach()
    endforeach()
  endif()
  catch_discover_tests(${target} TEST_PREFIX "${prefix}:" PROPERTIES LABELS ${label})
endfunction()

# Unit tests: every tests/*_test.cpp joins one binary.
file(GLOB REMARL_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(NOT REMARL_HAVE_JSON)  # the configs' JSON reader is optional (remarl::json)
  list(FILTER REMARL_UNIT_TESTS EXCLUDE REGEX "config_json_test\\.cpp$")
endif()
remarl_test_binary(remarl_tests unit unit ${REMARL_UNIT_TESTS})
if(REMARL_HAVE_JSON)
  target_link_libraries(remarl_tests PRIVATE remarl::json)
endif()
# Lets [no-malloc] tests forbid Eigen heap allocation with set_is_malloc_allowed(false); active
# where eigen_assert is (the Debug/sanitizer build). Defined for the whole binary (ODR; the shared
# runner objects use no Eigen function).
target_compile_definitions(remarl_tests PRIVATE EIGEN_RUNTIME_NO_MALLOC)

# Code blocks of docs/ marked `<!-- snippet:NAME -->` become doc_snippets/NAME.inc, compiled by the
# unit tests that include them (tests/off_policy_user_network_test.cpp): a snippet that stops
# compiling fails the build, and editing the doc re-extracts it.
function(remarl_doc_snippet md name)
  file(READ ${PROJECT_SOURCE_DIR}/${md} _text)
  set(_open "<!-- snippet:${name} -->\n```cpp\n")
  string(FIND "${_text}" "${_open}" _begin)
  if(_begin LESS 0)
    message(FATAL_ERROR "${md} has no code block marked <!-- snippet:${name} -->")
  endif()
  string(LENGTH "${_open}" _len)
  math(EXPR _begin "${_begin} + ${_len}")
  string(SUBSTRING "${_text}" ${_begin} -1 _rest)
  string(FIND "${_rest}" "\n```" _end)
  string(SUBSTRING "${_rest}" 0 ${_end} _code)
  file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/doc_snippets/${name}.inc
       CONTENT "// Extracted from ${md} by tests/CMakeLists.txt: edit it there.\n${_code}\n" @ONLY)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/${md})
endfunction()
remarl_doc_snippet(docs/algorithms/refacmac.md refacmac_networks)
remarl_doc_snippet(docs/algorithms/value_based.md value_based_networks)
target_include_directories(remarl_tests PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/doc_snippets)

# MuJoCo tests only when the optional part is on.
file(GLOB REMARL_MUJOCO_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mujoco/*_test.cpp)
if(REMARL_HAVE_MUJOCO AND REMARL_MUJOCO_TESTS)
  remarl_test_binary(remarl_mujoco_tests mujoco mujoco ${REMARL_MUJOCO_TESTS})
  target_link_libraries(remarl_mujoco_tests PRIVATE remarl::mujoco)
endif()

# Short learning runs (seconds each, fixed seeds, generous thresholds): label "learning". The
# sanitizer stage of scripts/test.sh does not run them, so it does not build them either.
option(REMARL_BUILD_LEARNING_TESTS "Build the short learning runs (label learning)" ON)
file(GLOB REMARL_LEARNING_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/learning/*_test.cpp)
if(REMARL_BUILD_LEARNING_TESTS AND REMARL_LEARNING_TESTS)
  remarl_test_binary(remarl_learning_tests learning learning ${REMARL_LEARNING_TESTS})
endif()

# The ABI namespace: two translation units built with different -m flags (tests/abi/).
add_subdirectory(abi)

# Compile-fail tests of the concepts' messages (tests/compile_fail/; label compile_fail).
add_subdirectory(compile_fail)

# Every public header compiles on its own (one generated TU per header, as fmt's header-only test).
option(REMARL_HEADER_CHECK "Compile every public header alone" ON)
if(REMARL_HEADER_CHECK)
  file(GLOB_RECURSE REMARL_HEADERS CONFIGURE_DEPENDS RELATIVE ${PROJECT_SOURCE_DIR}/include
       ${PROJECT_SOURCE_DIR}/include/remarl/*.hpp)
  # The MuJoCo headers get their own target, so the others' flags do not depend on whether
  # MuJoCo is on (the no-MuJoCo stage of scripts/test.sh then rebuilds none of them).
  # Most of a header TU's time is parsing Eigen (1.5-2 s of 2-4 s): a header whose includes pull
  # in <Eigen/...> anyway (directly or through other remarl headers) is checked with <Eigen/Core>
  # precompiled, which changes nothing it can see (its own code still comes after all of its
  # includes). A header that pulls in no Eigen is checked without, so the precompiled header
  # cannot hide a standard include it forgot (docs/architecture.md#build-time).
  function(remarl_header_pulls_eigen _h _out)
    string(MAKE_C_IDENTIFIER "${_h}" _key)
    get_property(_known GLOBAL PROPERTY remarl_pulls_eigen_${_key} SET)
    if(_known)
      get_property(_v GLOBAL PROPERTY remarl_pulls_eigen_${_key})
      set(${_out} ${_v} PARENT_SCOPE)
      return()
    endif()
    set_property(GLOBAL PROPERTY remarl_pulls_eigen_${_key} OFF)  # guards against include cycles
    set(_v OFF)
    if(EXISTS ${PROJECT_SOURCE_DIR}/include/${_h})
      file(STRINGS ${PROJECT_SOURCE_DIR}/include/${_h} _lines REGEX "^#include")
      foreach(_l IN LISTS _lines)
        if(_l MATCHES "^#include <Eigen/")
          set(_v ON)
        elseif(_l MATCHES "^#include \"(remarl/[^\"]+)\"")
          remarl_header_pulls_eigen(${CMAKE_MATCH_1} _sub)
          if(_sub)
            set(_v ON)
          endif()
        endif()
        if(_v)
          break()
        endif()
      endforeach()
    endif()
    set_property(GLOBAL PROPERTY remarl_pulls_eigen_${_key} ${_v})
    set(${_out} ${_v} PARENT_SCOPE)
  endfunction()

  set(_header_tus "")
  set(_header_tus_plain "")
  set(_header_tus_mujoco "")
  set(_header_tus_mpi "")
  foreach(_h IN LISTS REMARL_HEADERS)
    if(_h MATCHES "/detail/" OR (_h MATCHES "mujoco" AND NOT REMARL_HAVE_MUJOCO)
       OR (_h MATCHES "remarl/mpi" AND NOT REMARL_HAVE_MPI) OR (_h MATCHES "config_json" AND NOT REMARL_HAVE_JSON))
      continue()
    endif()
    string(MAKE_C_IDENTIFIER "${_h}" _id)
    set(_tu ${CMAKE_CURRENT_BINARY_DIR}/headers/${_id}.cpp)
    file(CONFIGURE OUTPUT ${_tu} CONTENT "#include \"${_h}\"\n#include \"${_h}\"\n")
    remarl_header_pulls_eigen(${_h} _eigen)
    if(_h MATCHES "mujoco")
      list(APPEND _header_tus_mujoco ${_tu})
    elseif(_h MATCHES "remarl/mpi")
      list(APPEND _header_tus_mpi ${_tu})
    elseif(_eigen)
      list(APPEND _header_tus ${_tu})
    else()
      list(APPEND _header_tus_plain ${_tu})
    endif()
  endforeach()
  add_library(remarl_header_check OBJECT ${_header_tus})
  target_link_libraries(remarl_header_check PRIVATE remarl::remarl remarl_warnings)
  target_precompile_headers(remarl_header_check PRIVATE <Eigen/Core>)
  if(_header_tus_plain)
    add_library(remarl_header_check_plain OBJECT ${_header_tus_plain})
    target_link_libraries(remarl_header_check_plain PRIVATE remarl::remarl remarl_warnings)
  endif()
  if(REMARL_HAVE_MUJOCO AND _header_tus_mujoco)
    add_library(remarl_header_check_mujoco OBJECT ${_header_tus_mujoco})
    target_link_libraries(remarl_header_check_mujoco PRIVATE remarl::mujoco remarl_warnings)
  endif()
  if(REMARL_HAVE_MPI AND _header_tus_mpi)
    add_library(remarl_header_check_mpi OBJECT ${_header_tus_mpi})
    target_link_libraries(remarl_header_check_mpi PRIVATE remarl::mpi remarl_warnings)
  endif()
endif()

# Package consumer: install remarl into a scratch prefix, then configure, build and run a tiny
# project that uses find_package(remarl) (how users take the library in); and the same project
# through add_subdirectory.
# Every run starts from an empty scratch folder, so a build tree reconfigured with other options
# (scripts/test.sh's third stage) never finds files of its earlier configuration there.
set(_pkg_prefix ${CMAKE_CURRENT_BINARY_DIR}/package/prefix)
add_test(NAME package:clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_CURRENT_BINARY_DIR}/package)
set_tests_properties(package:clean PROPERTIES FIXTURES_SETUP remarl_package_clean LABELS package)
add_test(NAME package:install
  COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${_pkg_prefix})
set_tests_properties(package:install PROPERTIES FIXTURES_SETUP remarl_installed FIXTURES_REQUIRED remarl_package_clean
                     LABELS package)
add_test(NAME package:find_package
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
    ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer ${CMAKE_CURRENT_BINARY_DIR}/package/find_package
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DCMAKE_PREFIX_PATH=${_pkg_prefix} -DCMAKE_BUILD_TYPE=Release
                    -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    --test-command remarl_consumer)
set_tests_properties(package:find_package PROPERTIES FIXTURES_REQUIRED remarl_installed LABELS package)
add_test(NAME package:add_subdirectory
  COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
    ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer ${CMAKE_CURRENT_BINARY_DIR}/package/add_subdirectory
    --build-generator ${CMAKE_GENERATOR}
    --build-options -DREMARL_CONSUMER_SOURCE_DIR=${PROJECT_SOURCE_DIR} -DCMAKE_BUILD_TYPE=Release
                    -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    --test-command remarl_consumer)
set_tests_properties(package:add_subdirectory PROPERTIES FIXTURES_REQUIRED remarl_package_clean LABELS package)
if(TARGET remarl::compiled)
  add_test(NAME package:find_package_compiled
    COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
      ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer_compiled ${CMAKE_CURRENT_BINARY_DIR}/package/find_package_compiled
      --build-generator ${CMAKE_GENERATOR}
      --build-options -DCMAKE_PREFIX_PATH=${_pkg_prefix} -DCMAKE_BUILD_TYPE=Release
                      -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
                      -DREMARL_QUICKSTART_SOURCE=${PROJECT_SOURCE_DIR}/examples/quickstart/main.cpp
      --test-command remarl_consumer_compiled --iterations 1)
  set_tests_properties(package:find_package_compiled PROPERTIES FIXTURES_REQUIRED remarl_installed LABELS package
                       PASS_REGULAR_EXPRESSION "greedy win rate [01]\\.[0-9]+")
endif()
if(REMARL_HAVE_MUJOCO)
  add_test(NAME package:find_package_mujoco
    COMMAND ${CMAKE_CTEST_COMMAND} --build-and-test
      ${CMAKE_CURRENT_SOURCE_DIR}/package/consumer_mujoco ${CMAKE_CURRENT_BINARY_DIR}/package/find_package_mujoco
      --build-generator ${CMAKE_GENERATOR}
      --build-options -DCMAKE_PREFIX_PATH=${_pkg_prefix} -DCMAKE_BUILD_TYPE=Release
                      -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
      --test-command remarl_consumer_mujoco)
  set_tests_properties(package:find_package_mujoco PROPERTIES FIXTURES_REQUIRED remarl_installed LABELS package)
endif()
