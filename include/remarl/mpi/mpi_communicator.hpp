// remarl/mpi/mpi_communicator.hpp — the Communicator over MPI (the optional remarl::mpi component).
// SPDX-License-Identifier: MIT
#ifndef REMARL_MPI_MPI_COMMUNICATOR_HPP
#define REMARL_MPI_MPI_COMMUNICATOR_HPP

#include <mpi.h>

#include <climits>
#include <cstddef>
#include <cstdlib>
#include <string>

#include "remarl/core/abi.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/core/error.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// MPI_Init / MPI_Finalize for the life of the object (one per process, in main). Does nothing
/// when MPI was already initialised by someone else (then it does not finalise either).
class MpiEnvironment {
 public:
  MpiEnvironment(int* argc, char*** argv) {
    int done = 0;
    MPI_Initialized(&done);
    if (done == 0) {
      MPI_Init(argc, argv);
      owner_ = true;
    }
  }
  MpiEnvironment(const MpiEnvironment&) = delete;
  MpiEnvironment& operator=(const MpiEnvironment&) = delete;
  ~MpiEnvironment() {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (owner_ && finalized == 0) MPI_Finalize();
  }

  /// Ends every rank of the job with `code` (MPI_Abort): what a rank calls on an error the others
  /// cannot know about, so that no rank waits forever in a collective.
  [[noreturn]] static void abort(int code) {
    MPI_Abort(MPI_COMM_WORLD, code);
    std::abort();
  }

 private:
  bool owner_ = false;
};

/// remarl::Communicator over an MPI communicator (a duplicate of MPI_COMM_WORLD by default,
/// so the library's messages never mix with the caller's). Gathers and broadcasts are
/// MPI_Allgather / MPI_Bcast of bytes; the reductions are the base class's fixed-order sums of
/// a gather, so every rank and every network gives the same bits. Errors come back as
/// remarl::Error naming the operation and the rank (the communicator uses MPI_ERRORS_RETURN);
/// a rank that dies is reported by mpirun, which then ends the job.
class MpiCommunicator final : public Communicator {
 public:
  /// Needs an initialised MPI (MpiEnvironment). @throws remarl::Error when MPI is not initialised.
  explicit MpiCommunicator(MPI_Comm base = MPI_COMM_WORLD) {
    int done = 0;
    MPI_Initialized(&done);
    REMARL_CHECK(done != 0, "remarl::MpiCommunicator: MPI is not initialised; construct a remarl::MpiEnvironment "
                 "in main first");
    check(MPI_Comm_dup(base, &comm_), "MPI_Comm_dup");
    MPI_Comm_set_errhandler(comm_, MPI_ERRORS_RETURN);
    MPI_Comm_rank(comm_, &rank_);
    MPI_Comm_size(comm_, &size_);
  }
  MpiCommunicator(const MpiCommunicator&) = delete;
  MpiCommunicator& operator=(const MpiCommunicator&) = delete;
  ~MpiCommunicator() override {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (finalized == 0) MPI_Comm_free(&comm_);
  }

  [[nodiscard]] int rank() const noexcept override { return rank_; }
  [[nodiscard]] int size() const noexcept override { return size_; }
  void barrier() override { check(MPI_Barrier(comm_), "MPI_Barrier"); }
  void all_gather_bytes(const void* in, std::size_t bytes, void* out) override {
    check_count(bytes, "all_gather");
    check(MPI_Allgather(in, static_cast<int>(bytes), MPI_BYTE, out, static_cast<int>(bytes), MPI_BYTE, comm_),
          "MPI_Allgather");
  }
  void broadcast_bytes(void* data, std::size_t bytes, int root) override {
    check_count(bytes, "broadcast");
    check(MPI_Bcast(data, static_cast<int>(bytes), MPI_BYTE, root, comm_), "MPI_Bcast");
  }

 private:
  void check(int code, const char* what) const {
    if (code == MPI_SUCCESS) return;
    char text[MPI_MAX_ERROR_STRING];
    int len = 0;
    MPI_Error_string(code, text, &len);
    detail::fail("remarl::MpiCommunicator: ", what, " failed on rank ", rank_, " of ", size_, ": ",
                 std::string(text, static_cast<std::size_t>(len)));
  }
  void check_count(std::size_t bytes, const char* what) const {
    REMARL_CHECK(bytes <= static_cast<std::size_t>(INT_MAX), "remarl::MpiCommunicator::", what, ": ", bytes,
                 " bytes per rank, expected at most ", INT_MAX, " (MPI counts are int)");
  }

  MPI_Comm comm_ = MPI_COMM_NULL;
  int rank_ = 0, size_ = 1;
};

}  // namespace remarl

#endif  // REMARL_MPI_MPI_COMMUNICATOR_HPP
