# remarl-bench-mpi: one ReMAPPO update (collection + learner) on P ranks, run under mpirun
# (only with the optional MPI part; benchmarks/README.md#data-parallel).
if(NOT REMARL_HAVE_MPI)
  return()
endif()
add_executable(remarl-bench-mpi mpi_bench.cpp)
target_link_libraries(remarl-bench-mpi PRIVATE remarl::mpi remarl_warnings)
