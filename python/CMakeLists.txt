# The optional Python module: `import remarl` (docs/python.md). On when pybind11 and a Python
# interpreter with numpy are found; the rest of the build never needs them.
#
# The interpreter: -DPython_EXECUTABLE=... if given, else the first of Debian's /usr/bin/python3
# and the python3 programs on PATH that can import numpy and pybind11 (a pyenv or venv python3
# first on PATH often has neither).
option(REMARL_WITH_PYTHON "The Python module (needs pybind11-dev python3-pybind11 python3-numpy python3-dev)"
       ${PROJECT_IS_TOP_LEVEL})
if(NOT REMARL_WITH_PYTHON)
  message(STATUS "remarl: REMARL_WITH_PYTHON=OFF: Python module OFF")
  return()
endif()
if(NOT Python_EXECUTABLE)
  set(_candidates /usr/bin/python3)
  find_program(_remarl_path_python3 NAMES python3 NO_CACHE)
  if(_remarl_path_python3)
    list(APPEND _candidates ${_remarl_path_python3})
  endif()
  foreach(_py IN LISTS _candidates)
    if(EXISTS ${_py})
      execute_process(COMMAND ${_py} -c "import numpy, pybind11; print(pybind11.get_cmake_dir())"
                      RESULT_VARIABLE _rc OUTPUT_VARIABLE _pybind11_dir ERROR_QUIET OUTPUT_STRIP_TRAILING_WHITESPACE)
      if(_rc EQUAL 0)
        set(Python_EXECUTABLE ${_py} CACHE FILEPATH "The Python interpreter the remarl module is built for")
        set(_remarl_pybind11_hint ${_pybind11_dir})
        break()
      endif()
    endif()
  endforeach()
endif()
if(NOT Python_EXECUTABLE)
  message(STATUS "remarl: no python3 with numpy and pybind11 found (apt-get install python3-numpy python3-pybind11 pybind11-dev python3-dev): Python module OFF")
  return()
endif()
find_package(Python 3.8 QUIET COMPONENTS Interpreter Development.Module)
if(NOT Python_Development.Module_FOUND)
  message(STATUS "remarl: ${Python_EXECUTABLE} has no development headers (apt-get install python3-dev): Python module OFF")
  return()
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.10 CONFIG QUIET HINTS ${_remarl_pybind11_hint})
if(NOT pybind11_FOUND)
  message(STATUS "remarl: pybind11 not found (apt-get install pybind11-dev python3-pybind11): Python module OFF")
  return()
endif()

# remarl.train compiles remarl-train's harness, which needs CLI11 and nlohmann-json.
find_package(CLI11 QUIET)
find_package(nlohmann_json 3 QUIET)
if(NOT CLI11_FOUND OR NOT nlohmann_json_FOUND)
  message(STATUS "remarl: CLI11 or nlohmann-json not found (apt-get install libcli11-dev nlohmann-json3-dev): Python module OFF")
  return()
endif()

# Where `cmake --install` puts the package: the prefix's Python path (Debian's python3 reads
# <prefix>/lib/python3.X/dist-packages for prefix /usr/local; other interpreters site-packages).
execute_process(COMMAND ${Python_EXECUTABLE} -c
  "import sys; v='%d.%d' % sys.version_info[:2]; d='dist-packages' if any(p.endswith('/python'+v+'/dist-packages') for p in sys.path) else 'site-packages'; print('lib/python'+v+'/'+d)"
  OUTPUT_VARIABLE _remarl_py_dir OUTPUT_STRIP_TRAILING_WHITESPACE)
set(REMARL_PYTHON_INSTALL_DIR ${_remarl_py_dir} CACHE STRING "Install directory of the remarl Python package, relative to the prefix")
message(STATUS "remarl: Python ${Python_VERSION} (${Python_EXECUTABLE}), pybind11 ${pybind11_VERSION}: Python module ON "
               "(import from ${CMAKE_CURRENT_BINARY_DIR}; installs into <prefix>/${REMARL_PYTHON_INSTALL_DIR})")

# The package in the build tree: <build>/python/remarl/{__init__.py, ..., _remarl*.so}, so that
# PYTHONPATH=<build>/python finds it.
set(_pkg ${CMAKE_CURRENT_BINARY_DIR}/remarl)
file(GLOB _remarl_py_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/remarl/*.py)
set(_srcs src/module.cpp src/env_bindings.cpp src/train_bindings.cpp src/py_env_sessions.cpp)
if(REMARL_HAVE_MUJOCO)
  list(APPEND _srcs src/mujoco_bindings.cpp)
endif()
# NO_EXTRAS: no link-time optimisation (it doubled the build time and gained nothing measurable).
pybind11_add_module(remarl_python MODULE NO_EXTRAS ${_srcs})
set_target_properties(remarl_python PROPERTIES OUTPUT_NAME _remarl LIBRARY_OUTPUT_DIRECTORY ${_pkg})
target_link_libraries(remarl_python PRIVATE remarl::remarl remarl_warnings)
target_include_directories(remarl_python PRIVATE ${PROJECT_SOURCE_DIR}/examples)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(remarl_python PRIVATE -Wno-maybe-uninitialized)
endif()
if(REMARL_HAVE_MUJOCO)
  target_link_libraries(remarl_python PRIVATE remarl::mujoco)
  set_source_files_properties(src/module.cpp PROPERTIES COMPILE_DEFINITIONS REMARL_PYTHON_MUJOCO=1)
endif()
# remarl.train: remarl-train's harness (examples/train/harness.hpp) and its plug-in objects, the
# very objects the remarl-train binary links (made position-independent for the module), so
# training from Python compiles nothing twice and runs the same code as the CLI.
target_link_libraries(remarl_python PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json)
foreach(_lib remarl_train_plugins remarl_train_mujoco_plugins)
  if(TARGET ${_lib})
    set_property(TARGET ${_lib} PROPERTY POSITION_INDEPENDENT_CODE ON)
    target_sources(remarl_python PRIVATE $<TARGET_OBJECTS:${_lib}>)
  endif()
endforeach()
foreach(_f IN LISTS _remarl_py_files)
  get_filename_component(_n ${_f} NAME)
  configure_file(${_f} ${_pkg}/${_n} COPYONLY)
endforeach()
install(TARGETS remarl_python LIBRARY DESTINATION ${REMARL_PYTHON_INSTALL_DIR}/remarl)
install(FILES ${_remarl_py_files} DESTINATION ${REMARL_PYTHON_INSTALL_DIR}/remarl)

# pytest suites (label python): the package from the build tree, Debian's pytest.
if(REMARL_BUILD_TESTS)
  execute_process(COMMAND ${Python_EXECUTABLE} -c "import pytest" RESULT_VARIABLE _no_pytest OUTPUT_QUIET ERROR_QUIET)
  if(_no_pytest)
    message(STATUS "remarl: ${Python_EXECUTABLE} has no pytest (apt-get install python3-pytest): Python tests OFF")
  else()
    file(GLOB _remarl_py_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
    foreach(_t IN LISTS _remarl_py_tests)
      get_filename_component(_n ${_t} NAME_WE)
      string(REGEX REPLACE "^test_" "" _n ${_n})
      add_test(NAME python:${_n} COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${_t}
               WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      set_tests_properties(python:${_n} PROPERTIES LABELS python TIMEOUT 600
        ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};REMARL_TEST_SCRATCH=${CMAKE_CURRENT_BINARY_DIR}/test_scratch;REMARL_TRAIN_BINARY=$<$<TARGET_EXISTS:remarl-train>:$<TARGET_FILE:remarl-train>>")
    endforeach()
  endif()
endif()
# `cmake --install` puts an importable package into the prefix (tests/CMakeLists.txt's
# package:install fixture installs into its scratch prefix).
if(REMARL_BUILD_TESTS)
  add_test(NAME package:python_import
    COMMAND ${Python_EXECUTABLE} -c "import remarl, sys; e = remarl.make('smax:3m', 2); assert remarl.__file__.startswith(sys.argv[1]), remarl.__file__; print(remarl.__file__, e)"
            ${PROJECT_BINARY_DIR}/tests/package/prefix/${REMARL_PYTHON_INSTALL_DIR}
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(package:python_import PROPERTIES FIXTURES_REQUIRED remarl_installed LABELS "package;python"
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/tests/package/prefix/${REMARL_PYTHON_INSTALL_DIR}")
endif()
