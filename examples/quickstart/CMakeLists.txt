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
