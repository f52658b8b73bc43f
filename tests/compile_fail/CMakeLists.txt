# Compile-fail tests: small wrong programs, each including one concept header (or the class that
# checks the concept), must fail with the concept's own static_assert message as the FIRST error
# line (`// expect: REGEX` in the file). Each is one -fsyntax-only run (about 1.5 s of CPU).
file(GLOB _cases CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
get_target_property(_eigen_dirs Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
list(GET _eigen_dirs 0 _eigen)
foreach(_case IN LISTS _cases)
  get_filename_component(_name ${_case} NAME_WE)
  add_test(NAME compile_fail:${_name}
           COMMAND ${CMAKE_COMMAND} -D CXX=${CMAKE_CXX_COMPILER} -D SOURCE=${_case}
                   -D INCLUDE=${PROJECT_SOURCE_DIR}/include -D EIGEN=${_eigen}
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/run_case.cmake)
  set_tests_properties(compile_fail:${_name} PROPERTIES LABELS compile_fail)
endforeach()
# Compiled mode: a translation unit in another ABI namespace than remarl::compiled's is told so
# by core/abi.hpp, which reads the build's remarl/compiled_abi.hpp (cmake/RemarlCompiledAbi.cmake).
if(REMARL_COMPILED)
  add_test(NAME compile_fail:compiled_abi_mismatch
           COMMAND ${CMAKE_COMMAND} -D CXX=${CMAKE_CXX_COMPILER}
                   -D SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/compiled/compiled_abi_mismatch.cpp
                   -D INCLUDE=${PROJECT_SOURCE_DIR}/include -D EIGEN=${_eigen}
                   -D EXTRA_INCLUDE=${PROJECT_BINARY_DIR}/include -P ${CMAKE_CURRENT_SOURCE_DIR}/run_case.cmake)
  set_tests_properties(compile_fail:compiled_abi_mismatch PROPERTIES LABELS compile_fail)
endif()
