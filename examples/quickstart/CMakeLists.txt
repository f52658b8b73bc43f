# quickstart: ReMAPPO<2> on smax:3m through the library API alone (the first program to read).
add_executable(quickstart main.cpp)
target_link_libraries(quickstart PRIVATE remarl::remarl remarl_warnings)

if(REMARL_BUILD_TESTS)
  # Smoke run with a tiny budget: it trains, evaluates and prints the greedy win rate.
  add_test(NAME example:quickstart COMMAND quickstart --iterations 2)
  set_tests_properties(example:quickstart PROPERTIES LABELS example TIMEOUT 300
                       PASS_REGULAR_EXPRESSION "greedy win rate [01]\\.[0-9]+ \\+- [0-9.]+ over 64 episodes")
  add_test(NAME example:quickstart:bad-iterations COMMAND quickstart --iterations 0)
  set_tests_properties(example:quickstart:bad-iterations PROPERTIES LABELS example WILL_FAIL TRUE)
endif()

# The same program against remarl::compiled (REMARL_COMPILED=ON): its translation unit sees the
# learners' extern template declarations and compiles their declarations only.
if(TARGET remarl::compiled)
  add_executable(quickstart_compiled main.cpp)
  target_link_libraries(quickstart_compiled PRIVATE remarl::compiled remarl_warnings)
  if(REMARL_BUILD_TESTS)
    add_test(NAME example:quickstart:compiled COMMAND quickstart_compiled --iterations 2)
    set_tests_properties(example:quickstart:compiled PROPERTIES LABELS example TIMEOUT 300
                         PASS_REGULAR_EXPRESSION "greedy win rate [01]\\.[0-9]+ \\+- [0-9.]+ over 64 episodes")
    # The point of the mode: the program's object file defines none of PpoLearner's out-of-line
    # members (they come from the library), while the header-only build's does.
    add_test(NAME example:quickstart:compiled-instantiates-nothing
      COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} "-DOBJECTS=$<TARGET_OBJECTS:quickstart_compiled>"
              "-DHEADER_ONLY_OBJECTS=$<TARGET_OBJECTS:quickstart>"
              -P ${PROJECT_SOURCE_DIR}/cmake/RemarlCheckNoInstantiation.cmake)
    set_tests_properties(example:quickstart:compiled-instantiates-nothing PROPERTIES LABELS example)
  endif()
endif()
