# remarl-bench-ppo: the canonical PPO update workload (MAPPO / ReMAPPO K = 1, 2, 3) and rollout inference.
add_executable(remarl-bench-ppo ppo_bench.cpp)
target_link_libraries(remarl-bench-ppo PRIVATE remarl::remarl remarl_warnings benchmark::benchmark_main)
