# remarl-bench-nn: flat-parameter MLP forward/backward (with GFLOP/s next to plain Eigen GEMMs of
# the same shapes), Adam, and the distributions.
add_executable(remarl-bench-nn nn_bench.cpp)
target_link_libraries(remarl-bench-nn PRIVATE remarl::remarl remarl_warnings benchmark::benchmark_main)
