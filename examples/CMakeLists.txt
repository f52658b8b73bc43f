# Each example lives in examples/<name>/ with its own CMakeLists.txt.
file(GLOB _remarl_example_dirs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
list(SORT _remarl_example_dirs)
foreach(_f IN LISTS _remarl_example_dirs)
  get_filename_component(_d ${_f} DIRECTORY)
  add_subdirectory(${_d})
endforeach()
