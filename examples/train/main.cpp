// remarl-train: `remarl-train --algo remappo --env smax:3m --steps 2e6 --seeds 0-2 --out runs`.
// SPDX-License-Identifier: MIT
#include <cstdio>
#include <cstdlib>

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
int main(int argc, char** argv) {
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
