// remarl/train/memory_budget.hpp — the machine's memory, and a check that a run's estimate fits it.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_MEMORY_BUDGET_HPP
#define REMARL_TRAIN_MEMORY_BUDGET_HPP

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Physical memory of this machine in bytes (sysconf(_SC_PHYS_PAGES) × page size), or 0 when
/// the system does not say.
[[nodiscard]] inline std::uint64_t physical_memory_bytes() noexcept {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return 0;
  return static_cast<std::uint64_t>(pages) * static_cast<std::uint64_t>(page);
}

/// Memory available to a new process now (MemAvailable of /proc/meminfo: free memory plus the
/// page cache the kernel can reclaim), or 0 when the system does not say.
[[nodiscard]] inline std::uint64_t available_memory_bytes() {
  std::FILE* f = std::fopen("/proc/meminfo", "r");
  if (f == nullptr) return 0;
  char line[256];
  unsigned long long kb = 0;
  while (std::fgets(line, sizeof(line), f) != nullptr)
    if (std::sscanf(line, "MemAvailable: %llu kB", &kb) == 1) break;
  std::fclose(f);
  return static_cast<std::uint64_t>(kb) * 1024;
}

/// Weights and biases of a dense network `in` -> `hidden`... -> `out` (the parameter part of a
/// memory estimate; `hidden` is any range of layer widths).
template <class Layers>
[[nodiscard]] double mlp_parameters(double in, const Layers& hidden, double out) {
  double n = 0.0, prev = in;
  for (const auto h : hidden) {
    n += (prev + 1.0) * static_cast<double>(h);
    prev = static_cast<double>(h);
  }
  return n + (prev + 1.0) * out;
}

/// Parameters of a Dense(in -> g)-GRU(g)-Dense(g -> out) network (the recurrent actors and agent networks).
[[nodiscard]] inline double dense_gru_dense_parameters(double in, double g, double out) {
  return (in + 1.0) * g + 6.0 * g * g + 6.0 * g + (g + 1.0) * out;
}

/// A run's memory estimate: named parts (the setting that sizes each, its bytes), summed with
/// saturation so that absurd settings cannot wrap around.
class MemoryEstimate {
 public:
  /// Adds `count` elements of `element_bytes` each for the part sized by `setting`.
  void add(std::string_view setting, double count, double element_bytes) {
    const double b = count * element_bytes;
    parts_.emplace_back(std::string(setting), b);
    total_ += b;
  }
  [[nodiscard]] double total() const noexcept { return total_; }
  [[nodiscard]] const std::vector<std::pair<std::string, double>>& parts() const noexcept { return parts_; }

  /// Throws remarl::Error when the estimate exceeds `fraction` of `physical` bytes or of the
  /// `available` ones (defaults: this machine's, physical_memory_bytes and
  /// available_memory_bytes; 0 = unknown, not checked), naming the largest part's setting, its
  /// size and the limit. `where` is the message prefix (e.g. "remarl-train").
  void check_fits(std::string_view where, double fraction = 0.8, std::uint64_t physical = physical_memory_bytes(),
                  std::uint64_t available = available_memory_bytes()) const {
    if (parts_.empty()) return;
    double limit = physical > 0 ? fraction * static_cast<double>(physical) : 0.0;
    const char* of = "physical memory";
    if (available > 0 && (limit == 0.0 || fraction * static_cast<double>(available) < limit)) {
      limit = fraction * static_cast<double>(available);
      physical = available;
      of = "memory available now";
    }
    if (limit == 0.0 || total_ <= limit) return;
    std::size_t big = 0;
    for (std::size_t i = 1; i < parts_.size(); ++i)
      if (parts_[i].second > parts_[big].second) big = i;
    constexpr double gib = 1024.0 * 1024.0 * 1024.0;
    detail::fail(where, ": this configuration needs about ", total_ / gib, " GiB (", parts_[big].first, ": ",
                 parts_[big].second / gib, " GiB), more than ", limit / gib, " GiB (", static_cast<int>(fraction * 100),
                 "% of this machine's ", static_cast<double>(physical) / gib, " GiB of ", of, "); reduce ",
                 parts_[big].first);
  }

 private:
  std::vector<std::pair<std::string, double>> parts_;
  double total_ = 0.0;
};

}  // namespace remarl

#endif  // REMARL_TRAIN_MEMORY_BUDGET_HPP
