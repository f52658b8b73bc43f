// remarl/train/stop_request.hpp — a process-wide "stop at the next update boundary" request.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_STOP_REQUEST_HPP
#define REMARL_TRAIN_STOP_REQUEST_HPP

#include <atomic>

#include "remarl/core/abi.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A running Experiment checks this request after every update: when it is set, the run
/// writes a checkpoint at that update boundary and returns (Experiment::stopped() is then
/// true), so `--resume` continues it exactly as if it had never stopped. `request_stop` is
/// async-signal-safe (one lock-free atomic store), so a SIGINT/SIGTERM handler may call it
/// (remarl-train does), and so may a binding's own interrupt check (e.g. Python's
/// PyErr_CheckSignals turning Ctrl-C into `request_stop(SIGINT)`), or another thread.
/// @code
/// extern "C" void on_signal(int sig) { remarl::request_stop(sig); }
/// std::signal(SIGINT, on_signal);
/// experiment.run(false);
/// if (experiment.stopped()) std::printf("stopped by signal %d\n", remarl::stop_requested());
/// @endcode

namespace detail {
inline std::atomic<int> stop_request{0};  // constant-initialised: safe in a signal handler
static_assert(std::atomic<int>::is_always_lock_free);
}  // namespace detail

/// Asks every running Experiment of this process to stop at its next update boundary.
/// `reason` (non-zero) is returned by stop_requested(): remarl-train passes the signal number.
inline void request_stop(int reason = -1) noexcept {
  detail::stop_request.store(reason == 0 ? -1 : reason, std::memory_order_relaxed);
}
/// The pending request's reason (a signal number, or -1), or 0 when none is pending.
[[nodiscard]] inline int stop_requested() noexcept { return detail::stop_request.load(std::memory_order_relaxed); }
/// Withdraws a pending request (before starting another run in the same process).
inline void clear_stop_request() noexcept { detail::stop_request.store(0, std::memory_order_relaxed); }

}  // namespace remarl

#endif  // REMARL_TRAIN_STOP_REQUEST_HPP
