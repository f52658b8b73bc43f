find_package(Catch2 2.13 REQUIRED)
include(Catch)

# Unit tests: every tests/*_test.cpp joins one binary (one TU per file, so builds parallelise).
file(GLOB REMARL_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
add_executable(remarl_tests main.cpp alloc_counter.cpp ${REMARL_UNIT_TESTS})
target_link_libraries(remarl_tests PRIVATE remarl::remarl remarl_warnings Catch2::Catch2)
target_include_directories(remarl_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# Lets [no-malloc] tests forbid Eigen heap allocation with set_is_malloc_allowed(false); active
# where eigen_assert is (the Debug/sanitizer build). Defined for the whole binary (ODR).
target_compile_definitions(remarl_tests PRIVATE EIGEN_RUNTIME_NO_MALLOC)
catch_discover_tests(remarl_tests TEST_PREFIX "unit:" PROPERTIES LABELS unit)

# MuJoCo tests only when the optional part is on.
file(GLOB REMARL_MUJOCO_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mujoco/*_test.cpp)
if(REMARL_HAVE_MUJOCO AND REMARL_MUJOCO_TESTS)
  add_executable(remarl_mujoco_tests main.cpp alloc_counter.cpp ${REMARL_MUJOCO_TESTS})
  target_link_libraries(remarl_mujoco_tests PRIVATE remarl::mujoco remarl_warnings Catch2::Catch2)
  target_include_directories(remarl_mujoco_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  catch_discover_tests(remarl_mujoco_tests TEST_PREFIX "mujoco:" PROPERTIES LABELS mujoco)
endif()

# Short learning runs (seconds each, fixed seeds, generous thresholds): label "learning".
file(GLOB REMARL_LEARNING_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/learning/*_test.cpp)
if(REMARL_LEARNING_TESTS)
  add_executable(remarl_learning_tests main.cpp alloc_counter.cpp ${REMARL_LEARNING_TESTS})
  target_link_libraries(remarl_learning_tests PRIVATE remarl::remarl remarl_warnings Catch2::Catch2)
  target_include_directories(remarl_learning_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  catch_discover_tests(remarl_learning_tests TEST_PREFIX "learning:" PROPERTIES LABELS learning)
endif()

# Every public header compiles on its own (one generated TU per header, as fmt's header-only test).
option(REMARL_HEADER_CHECK "Compile every public header alone" ON)
if(REMARL_HEADER_CHECK)
  file(GLOB_RECURSE REMARL_HEADERS CONFIGURE_DEPENDS RELATIVE ${PROJECT_SOURCE_DIR}/include
       ${PROJECT_SOURCE_DIR}/include/remarl/*.hpp)
  set(_header_tus "")
  foreach(_h IN LISTS REMARL_HEADERS)
    if(_h MATCHES "/detail/" OR (_h MATCHES "mujoco" AND NOT REMARL_HAVE_MUJOCO))
      continue()
    endif()
    string(MAKE_C_IDENTIFIER "${_h}" _id)
    set(_tu ${CMAKE_CURRENT_BINARY_DIR}/headers/${_id}.cpp)
    file(CONFIGURE OUTPUT ${_tu} CONTENT "#include \"${_h}\"\n#include \"${_h}\"\n")
    list(APPEND _header_tus ${_tu})
  endforeach()
  add_library(remarl_header_check OBJECT ${_header_tus})
  target_link_libraries(remarl_header_check PRIVATE remarl::remarl remarl_warnings)
  if(REMARL_HAVE_MUJOCO)
    target_link_libraries(remarl_header_check PRIVATE remarl::mujoco)
  endif()
endif()

# Package consumer: install remarl into a scratch prefix, then configure, build and run a tiny
# project that uses find_package(remarl) (how users take the library in); and the same project
# through add_subdirectory.
set(_pkg_prefix ${CMAKE_CURRENT_BINARY_DIR}/package/prefix)
add_test(NAME package:install
  COMMAND ${CMAKE_COMMAND} --install ${PROJECT_BINARY_DIR} --prefix ${_pkg_prefix})
set_tests_properties(package:install PROPERTIES FIXTURES_SETUP remarl_installed LABELS package)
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
set_tests_properties(package:add_subdirectory PROPERTIES LABELS package)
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
