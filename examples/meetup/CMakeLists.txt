# meetup: recursive vs plain simultaneous gradient ascent on the paper's Meet-up game (appendix B).
find_package(CLI11 REQUIRED)
add_executable(meetup main.cpp)
target_link_libraries(meetup PRIVATE remarl::remarl remarl_warnings CLI11::CLI11)
# The plots are drawn by tools/plot.py of this source tree (override with --plot-script).
target_compile_definitions(meetup PRIVATE REMARL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(REMARL_BUILD_TESTS)
  # Smoke runs of the real program (label "example"): exit code 0, header line and row count.
  add_test(NAME example:meetup:csv
    COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:meetup> "-DARGS=--csv;--steps;3"
            "-DHEADER=step,theta1,theta2,j1,j2,ne_distance" -DROWS=4
            -P ${CMAKE_CURRENT_SOURCE_DIR}/smoke.cmake)
  add_test(NAME example:meetup:trace-levels
    COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:meetup> "-DARGS=--trace-levels;--k;3"
            "-DHEADER=level,theta1,theta2,ne_distance" -DROWS=4
            -P ${CMAKE_CURRENT_SOURCE_DIR}/smoke.cmake)
  add_test(NAME example:meetup:csv-sequential
    COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:meetup> "-DARGS=--csv;--steps;3;--sequential"
            "-DHEADER=step,theta1,theta2,j1,j2,ne_distance" -DROWS=4
            -P ${CMAKE_CURRENT_SOURCE_DIR}/smoke.cmake)
  # An invalid setting must fail (remarl::Error -> exit code != 0).
  add_test(NAME example:meetup:bad-k COMMAND meetup --csv --k 0)
  set_tests_properties(example:meetup:csv example:meetup:csv-sequential example:meetup:trace-levels example:meetup:bad-k
    PROPERTIES LABELS example)
  set_tests_properties(example:meetup:bad-k PROPERTIES WILL_FAIL TRUE)
endif()
