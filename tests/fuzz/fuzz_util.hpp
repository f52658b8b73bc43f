// tests/fuzz/fuzz_util.hpp — what the libFuzzer targets share: checkpoint fix-ups, a scratch
// directory per process, input splitting, and the rule that a remarl::Error is a pass.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_FUZZ_FUZZ_UTIL_HPP
#define REMARL_TESTS_FUZZ_FUZZ_UTIL_HPP

#include <unistd.h>

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/train/checkpoint.hpp"

namespace remarl_fuzz {

/// The image with its header's payload size set to what the bytes hold and its FNV-1a checksum
/// recomputed, so that mutated bytes pass the file-level checks and reach the entry parser and
/// the loaders behind it (the format: include/remarl/train/checkpoint.hpp). Inputs shorter than
/// an empty checkpoint come back unchanged.
inline std::vector<unsigned char> fix_checkpoint(const std::uint8_t* data, std::size_t n) {
  std::vector<unsigned char> img(data, data + n);
  constexpr std::size_t header = remarl::detail::kCheckpointHeader;
  if (n < header + 8) return img;
  const std::uint64_t payload = n - header - 8;
  std::memcpy(img.data() + 16, &payload, 8);
  const std::uint64_t h = remarl::detail::fnv1a64(img.data(), n - 8);
  std::memcpy(img.data() + n - 8, &h, 8);
  return img;
}

/// A directory of this process's own below $TMPDIR (or /tmp), created once, for the files a
/// target has to write (a run directory, a replay, a config file).
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    const char* t = std::getenv("TMPDIR");
    std::filesystem::path d = std::filesystem::path(t != nullptr && *t != '\0' ? t : "/tmp") /
                              ("remarl-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline void write_bytes(const std::filesystem::path& file, const void* data, std::size_t n) {
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(static_cast<const char*>(data), static_cast<std::streamsize>(n));
}

/// With REMARL_FUZZ_VERBOSE set, prints the remarl::Error an input was answered with (to see how
/// far an input got when reproducing it; libFuzzer's own runs leave it unset).
inline void rejected(const std::exception& e) {
  static const bool verbose = std::getenv("REMARL_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "remarl fuzz: rejected: %s\n", e.what());
}

/// Splits the input at `sep` (the last piece may be empty).
inline std::vector<std::string> split(std::string_view text, char sep) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = text.find(sep, start);
    out.emplace_back(text.substr(start, end == std::string_view::npos ? std::string_view::npos : end - start));
    if (end == std::string_view::npos) break;
    start = end + 1;
  }
  return out;
}

/// Consumes bytes from the front of an input: small numbers for choices, the rest as text.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t n) : p_(data), n_(n) {}
  [[nodiscard]] bool empty() const noexcept { return n_ == 0; }
  [[nodiscard]] std::size_t size() const noexcept { return n_; }
  std::uint8_t byte() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  std::uint64_t u64() {
    std::uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v = (v << 8) | byte();
    return v;
  }
  double f64() {
    const std::uint64_t bits = u64();
    double d;
    std::memcpy(&d, &bits, 8);
    return d;
  }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
};

}  // namespace remarl_fuzz

#endif  // REMARL_TESTS_FUZZ_FUZZ_UTIL_HPP
