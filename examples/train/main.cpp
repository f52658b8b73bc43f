// remarl-train: `remarl-train --algo remappo --env smax:3m --steps 2e6 --seeds 0-2 --out runs`.
// SPDX-License-Identifier: MIT
#include <cstdio>
#include <cstdlib>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "harness.hpp"
#ifdef REMARL_HAVE_MPI
#include "remarl/mpi.hpp"
#endif

// Algorithms and environment families register themselves into Registry::global() from their
// own source files (ppo_smax_plugin.cpp, ...): this file never changes when one is added.
//
// Under mpirun (a build with the optional remarl::mpi part) the ranks share the work
// (docs/distributed.md). A rank whose command fails ends the whole job (MPI_Abort), so no
// rank waits forever for it in a collective.
namespace {

// The recurrent off-policy learners size their workspaces to each batch's longest episode. Their
// largest ones (up to about 200 MB for recurrent ReFACMAC on smax:3s5z_vs_3s6z) keep their
// largest size (nn::GrowMatrix), but smaller buffers (network outputs, action gradients) still
// change size with every batch. Keeping freed memory in the heap (mmap only above 1 GiB, never
// trim) still saves about 12 % of such a run's CPU time for about 4 % more peak memory (it
// saved 2.5 times before the workspaces kept their size); the arithmetic is unchanged
// (docs/architecture.md#freed-memory).
// A user's own MALLOC_* settings win; REMARL_KEEP_FREED_MEMORY=0 turns this off.
void keep_freed_memory() {
#if defined(__GLIBC__)
  const char* off = std::getenv("REMARL_KEEP_FREED_MEMORY");
  if (off != nullptr && off[0] == '0') return;
  for (const char* var : {"MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "GLIBC_TUNABLES"})
    if (std::getenv(var) != nullptr) return;
  mallopt(M_MMAP_THRESHOLD, 1 << 30);
  mallopt(M_TRIM_THRESHOLD, 0x7fffffff);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  keep_freed_memory();
#ifdef REMARL_HAVE_MPI
  remarl::MpiEnvironment mpi(&argc, &argv);
  remarl::MpiCommunicator world;
  if (world.size() == 1) remarl_train::install_stop_signals();
  const int rc = remarl_train::run_cli(argc, argv, remarl_train::Registry::global(), &world);
  if (rc != 0 && world.size() > 1) remarl::MpiEnvironment::abort(rc);
  return rc;
#else
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"}) {
    const char* v = std::getenv(var);
    if (v != nullptr && std::atoi(v) > 1) {
      std::fprintf(stderr, "remarl-train: started under mpirun (%s=%s) but built without MPI; install Open MPI "
                           "(scripts/deps.sh) and reconfigure, see docs/distributed.md\n", var, v);
      return 2;
    }
  }
  remarl_train::install_stop_signals();
  return remarl_train::run_cli(argc, argv, remarl_train::Registry::global());
#endif
}
