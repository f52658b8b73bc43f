# remarl-bench-offpolicy: one FACMAC / MADDPG training iteration (K = 1, 2) and exploration acting on
# HalfCheetah-2x3 sizes (issue 14 item 5), one recurrent FACMAC / ReFACMAC iteration on
# smax:3s5z_vs_3s6z sizes (issue 36 item 5; the PyTorch peer is benchmarks/peers/offpolicy_torch.py).
add_executable(remarl-bench-offpolicy offpolicy_bench.cpp)
target_link_libraries(remarl-bench-offpolicy PRIVATE remarl::remarl remarl_warnings benchmark::benchmark_main)
