# remarl-bench-recursion: Recursion<K, Learner> levels on Meet-up, snapshot/restore vs parameter count.
add_executable(remarl-bench-recursion recursion_bench.cpp)
target_link_libraries(remarl-bench-recursion PRIVATE remarl::remarl remarl_warnings benchmark::benchmark_main)
