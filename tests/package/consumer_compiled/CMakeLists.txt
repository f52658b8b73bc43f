cmake_minimum_required(VERSION 3.25)
project(remarl_consumer_compiled LANGUAGES CXX)
# The quickstart (REMARL_QUICKSTART_SOURCE: examples/quickstart/main.cpp) built against the
# installed compiled mode, as a user would take it in.
find_package(remarl 0.1 REQUIRED COMPONENTS compiled)
add_executable(remarl_consumer_compiled ${REMARL_QUICKSTART_SOURCE})
target_link_libraries(remarl_consumer_compiled PRIVATE remarl::compiled)
