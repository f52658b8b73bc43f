// remarl/mpi.hpp — umbrella header of the MPI part: the Communicator over MPI.
// SPDX-License-Identifier: MIT
#ifndef REMARL_MPI_HPP
#define REMARL_MPI_HPP

/// @file
/// The MPI part of remarl (needs `<mpi.h>`, Debian's libopenmpi-dev). It is not part of the
/// umbrella `remarl/remarl.hpp`; link `remarl::mpi` (CMake) to use it. The library proper only
/// sees remarl::Communicator (core/communicator.hpp); no learner includes MPI.

#include "remarl/mpi/mpi_communicator.hpp"

#endif  // REMARL_MPI_HPP
