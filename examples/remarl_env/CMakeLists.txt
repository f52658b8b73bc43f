# remarl-env: inspect and exercise the bundled environments from the command line.
# Each environment family lives in its own source file; the MuJoCo family only when MuJoCo is on.
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# The SMAX family compiles in an object library of its own, with no MuJoCo flags, so that the test
# command's third stage (reconfigured without MuJoCo) rebuilds only main.cpp.
set(_env_libs remarl::remarl remarl_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
add_executable(remarl-env main.cpp)
target_link_libraries(remarl-env PRIVATE ${_env_libs})
set(_defs "")
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/smax_family.cpp)
  add_library(remarl_env_smax OBJECT smax_family.cpp)
  target_link_libraries(remarl_env_smax PRIVATE ${_env_libs})
  target_compile_definitions(remarl_env_smax PRIVATE REMARL_ENV_HAVE_SMAX=1)
  target_sources(remarl-env PRIVATE $<TARGET_OBJECTS:remarl_env_smax>)
  list(APPEND _defs REMARL_ENV_HAVE_SMAX=1)
endif()
if(REMARL_HAVE_MUJOCO AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/mujoco_family.cpp)
  target_sources(remarl-env PRIVATE mujoco_family.cpp)
  target_link_libraries(remarl-env PRIVATE remarl::mujoco)
  list(APPEND _defs REMARL_ENV_HAVE_MUJOCO=1)
endif()
target_compile_definitions(remarl-env PRIVATE ${_defs})
install(TARGETS remarl-env)

if(REMARL_BUILD_TESTS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/smax_family.cpp)
  add_test(NAME example:remarl-env:cli_errors
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_errors_test.sh $<TARGET_FILE:remarl-env>)
  set_tests_properties(example:remarl-env:cli_errors PROPERTIES LABELS unit TIMEOUT 60)
endif()
