// remarl/train/checkpoint.hpp — versioned, checksummed, atomically written binary checkpoints.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_CHECKPOINT_HPP
#define REMARL_TRAIN_CHECKPOINT_HPP

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// @file
/// A checkpoint is a flat list of named, typed arrays (scalars are 1 × 1 arrays), so any
/// component (learner state, RNG streams, counters, metrics rows) writes itself under its own
/// key prefix and a reader checks every key, type and shape it asks for.
///
/// File layout (version 1, little-endian, as written on x86-64 and AArch64):
/// ```
/// offset  size  field
/// 0       8     magic "REMARLCK"
/// 8       4     format version (uint32, = kCheckpointVersion)
/// 12      4     number of entries (uint32)
/// 16      8     payload size P in bytes (uint64)
/// 24      P     entries: uint16 key length, key bytes, uint8 type, uint64 rows, uint64 cols,
///               rows·cols elements of the type, column-major
/// 24+P    8     FNV-1a 64-bit hash of bytes [0, 24+P)
/// ```
/// Writing is atomic: the bytes go to `<file>.tmp`, which is fsync'ed, renamed over `<file>`,
/// and the directory is fsync'ed, so a crash (or kill -9) at any moment leaves either the old
/// or the new checkpoint, never a torn one. Reading rejects a truncated file, a flipped byte,
/// a foreign file and another format version with a remarl::Error naming the file.

/// Format version written by CheckpointWriter and the only one CheckpointReader accepts.
inline constexpr std::uint32_t kCheckpointVersion = 1;

/// The size bound CheckpointReader::read_file applies when its caller knows no tighter one:
/// 64 GiB, beyond any checkpoint remarl-train writes (its replay buffers are the largest part)
/// and far less than an endless device or FIFO would deliver. The Experiment passes the bound
/// derived from its run's settings instead (Experiment::checkpoint_bound).
inline constexpr std::uint64_t kDefaultMaxCheckpointBytes = std::uint64_t{64} << 30;

/// Element type of one checkpoint entry.
enum class CheckpointType : std::uint8_t { kInt64 = 1, kUint64 = 2, kFloat32 = 3, kFloat64 = 4, kUint8 = 5,
                                            kString = 6, kInt32 = 7 };

namespace detail {

inline constexpr char kCheckpointMagic[8] = {'R', 'E', 'M', 'A', 'R', 'L', 'C', 'K'};
inline constexpr std::size_t kCheckpointHeader = 24;

/// FNV-1a, 64-bit (Fowler–Noll–Vo): detects every single flipped byte.
inline std::uint64_t fnv1a64(const unsigned char* data, std::size_t n,
                             std::uint64_t h = 0xCBF29CE484222325ULL) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    h ^= data[i];
    h *= 0x100000001B3ULL;
  }
  return h;
}

template <class T>
constexpr CheckpointType checkpoint_type_of() {
  if constexpr (std::is_same_v<T, std::int64_t>) return CheckpointType::kInt64;
  else if constexpr (std::is_same_v<T, std::uint64_t>) return CheckpointType::kUint64;
  else if constexpr (std::is_same_v<T, float>) return CheckpointType::kFloat32;
  else if constexpr (std::is_same_v<T, double>) return CheckpointType::kFloat64;
  else if constexpr (std::is_same_v<T, std::uint8_t>) return CheckpointType::kUint8;
  else if constexpr (std::is_same_v<T, std::int32_t>) return CheckpointType::kInt32;
  else static_assert(sizeof(T) == 0, "remarl::Checkpoint: unsupported element type; use int32, int64, "
                                     "uint64, uint8, float or double");
}

inline const char* checkpoint_type_name(CheckpointType t) {
  switch (t) {
    case CheckpointType::kInt64: return "int64";
    case CheckpointType::kUint64: return "uint64";
    case CheckpointType::kFloat32: return "float32";
    case CheckpointType::kFloat64: return "float64";
    case CheckpointType::kUint8: return "uint8";
    case CheckpointType::kString: return "string";
    case CheckpointType::kInt32: return "int32";
  }
  return "unknown";
}

inline std::size_t checkpoint_type_size(CheckpointType t) {
  switch (t) {
    case CheckpointType::kInt64:
    case CheckpointType::kUint64:
    case CheckpointType::kFloat64: return 8;
    case CheckpointType::kFloat32:
    case CheckpointType::kInt32: return 4;
    case CheckpointType::kUint8:
    case CheckpointType::kString: return 1;
  }
  return 0;
}

/// Writes all of `data` to `fd`, retrying short writes and EINTR.
inline void write_all(int fd, const unsigned char* data, std::size_t n, const std::string& file) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0 && errno == EINTR) continue;
    REMARL_CHECK(w > 0, "remarl::Checkpoint: cannot write '", file, "': ", std::strerror(errno));
    data += w;
    n -= static_cast<std::size_t>(w);
  }
}

}  // namespace detail

/// Accumulates named entries, then writes them to a file atomically.
/// @code
/// CheckpointWriter w;
/// w.put("counters/updates", std::int64_t{12});
/// w.put("learner/actor", actor_params);   // any Eigen dense float/double/int matrix
/// w.put("rng/sampler", rng);
/// w.write_file(dir / "latest.ckpt");
/// @endcode
class CheckpointWriter {
 public:
  /// Stores one scalar (int32, int64, uint64, uint8, float or double).
  template <class T>
    requires std::is_arithmetic_v<T>
  void put(std::string_view key, T value) {
    add(key, detail::checkpoint_type_of<T>(), 1, 1, &value, sizeof(T));
  }
  /// Stores a dense Eigen matrix or vector with its shape (column-major element order).
  template <class Derived>
  void put(std::string_view key, const Eigen::DenseBase<Derived>& m) {
    using T = typename Derived::Scalar;
    const auto rows = static_cast<std::uint64_t>(m.rows()), cols = static_cast<std::uint64_t>(m.cols());
    const std::size_t nbytes = sizeof(T) * static_cast<std::size_t>(m.size());
    // Contiguous column-major storage (a Matrix, a Vector, a whole-column Map or block) is copied
    // straight into the payload: no temporary of the entry's size (a replay buffer's columns
    // are gigabytes). Anything else goes through a column-major copy.
    if constexpr (requires { m.derived().data(); m.derived().innerStride(); m.derived().outerStride(); }) {
      const auto& d = m.derived();
      // Element (i, j) sits at i·si + j·sj; column-major contiguous is si = 1 and sj = rows.
      const Eigen::Index si = Derived::IsRowMajor ? d.outerStride() : d.innerStride();
      const Eigen::Index sj = Derived::IsRowMajor ? d.innerStride() : d.outerStride();
      if (d.size() <= 1 || ((d.rows() == 1 || si == 1) && (d.cols() == 1 || sj == d.rows()))) {
        add(key, detail::checkpoint_type_of<T>(), rows, cols, d.data(), nbytes);
        return;
      }
    }
    const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> dense = m;  // column-major copy
    add(key, detail::checkpoint_type_of<T>(), rows, cols, dense.data(), nbytes);
  }
  /// Stores a std::vector of scalars as an n × 1 array.
  template <class T>
    requires std::is_arithmetic_v<T>
  void put(std::string_view key, const std::vector<T>& v) {
    add(key, detail::checkpoint_type_of<T>(), v.size(), 1, v.data(), sizeof(T) * v.size());
  }
  /// Stores a string (UTF-8 bytes).
  void put_string(std::string_view key, std::string_view s) {
    add(key, CheckpointType::kString, s.size(), 1, s.data(), s.size());
  }
  /// Stores an Rng's full state and seed (so it continues bit for bit after `get_rng`).
  void put(std::string_view key, const Rng& rng) {
    std::uint64_t words[5];
    for (int i = 0; i < 4; ++i) words[i] = rng.state()[static_cast<std::size_t>(i)];
    words[4] = rng.seed();
    add(key, CheckpointType::kUint64, 5, 1, words, sizeof(words));
  }

  /// Number of entries added so far.
  [[nodiscard]] std::size_t size() const noexcept { return count_; }
  /// Bytes of the file `write_file` would write now (header, entries, checksum).
  [[nodiscard]] std::uint64_t file_size() const noexcept {
    return detail::kCheckpointHeader + payload_size_ + 8;
  }

  /// The complete file image (header, entries, checksum).
  [[nodiscard]] std::vector<unsigned char> bytes() const {
    std::vector<unsigned char> out;
    out.reserve(static_cast<std::size_t>(file_size()));
    emit([&](const unsigned char* p, std::size_t n) { out.insert(out.end(), p, p + n); });
    return out;
  }

  /// Writes the checkpoint to `file` atomically: `<file>.tmp`, fsync, rename, fsync(directory).
  /// With `previous`, an existing `file` is first renamed to `previous` (after the new bytes are
  /// on disk), so `previous` is always a whole older checkpoint and never the same file as
  /// `file`. Creates the parent directory if needed. Throws remarl::Error naming the file and
  /// the system's error (e.g. "File too large" under a file-size limit) on failure; no `.tmp`
  /// is left behind.
  void write_file(const std::filesystem::path& file, const std::filesystem::path& previous = {}) const {
    const std::string name = file.string();
    const std::filesystem::path dir = file.has_parent_path() ? file.parent_path() : std::filesystem::path(".");
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    REMARL_CHECK(!ec, "remarl::Checkpoint: cannot create directory '", dir.string(), "': ", ec.message());
    const std::string tmp = name + ".tmp";
    ::unlink(tmp.c_str());  // a stale one (even a FIFO or a symbolic link) is never written through
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_TRUNC | O_CLOEXEC, 0644);
    REMARL_CHECK(fd >= 0, "remarl::Checkpoint: cannot open '", tmp, "' for writing: ", std::strerror(errno));
    try {
      // Header, payload blocks and checksum go to the file as they are: no image of the whole
      // file is built, so writing takes no memory beyond the payload already held.
      emit([&](const unsigned char* p, std::size_t n) { detail::write_all(fd, p, n, tmp); });
      REMARL_CHECK(::fsync(fd) == 0, "remarl::Checkpoint: fsync of '", tmp, "' failed: ", std::strerror(errno));
    } catch (...) {
      ::close(fd);
      ::unlink(tmp.c_str());
      throw;
    }
    if (::close(fd) != 0) {
      const int err = errno;
      ::unlink(tmp.c_str());
      detail::fail("remarl::Checkpoint: close of '", tmp, "' failed: ", std::strerror(err));
    }
    if (!previous.empty() && ::rename(name.c_str(), previous.c_str()) != 0 && errno != ENOENT) {
      const int err = errno;
      ::unlink(tmp.c_str());
      detail::fail("remarl::Checkpoint: cannot rename '", name, "' to '", previous.string(), "': ", std::strerror(err));
    }
    if (::rename(tmp.c_str(), name.c_str()) != 0) {
      const int err = errno;
      ::unlink(tmp.c_str());
      detail::fail("remarl::Checkpoint: cannot rename '", tmp, "' to '", name, "': ", std::strerror(err));
    }
    // The rename is durable only once the directory entry is on disk.
    const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    REMARL_CHECK(dfd >= 0, "remarl::Checkpoint: cannot open directory '", dir.string(), "': ", std::strerror(errno));
    const int rc = ::fsync(dfd);
    ::close(dfd);
    REMARL_CHECK(rc == 0, "remarl::Checkpoint: fsync of directory '", dir.string(), "' failed: ",
                 std::strerror(errno));
  }

 private:
  void add(std::string_view key, CheckpointType type, std::uint64_t rows, std::uint64_t cols, const void* data,
           std::size_t nbytes) {
    REMARL_CHECK(!key.empty() && key.size() < 65536, "remarl::CheckpointWriter: key length ", key.size(),
                 " is out of range (expected 1..65535)");
    REMARL_CHECK(keys_.emplace(std::string(key)).second, "remarl::CheckpointWriter: key '", key,
                 "' was written twice; every entry needs its own key");
    const std::uint16_t klen = static_cast<std::uint16_t>(key.size());
    const auto t = static_cast<std::uint8_t>(type);
    append(&klen, 2);
    append(key.data(), key.size());
    append(&t, 1);
    append(&rows, 8);
    append(&cols, 8);
    append(data, nbytes);
    ++count_;
  }
  /// The payload lives in blocks of at least kBlock bytes (an entry larger than that gets a
  /// block of its own size): growing it never copies what is already there, so a checkpoint of
  /// P payload bytes holds P bytes, not the up to 3P of a doubling vector's reallocation.
  static constexpr std::size_t kBlock = std::size_t{1} << 26;  // 64 MiB

  void append(const void* p, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(p);
    if (blocks_.empty() || blocks_.back().capacity() - blocks_.back().size() < n) {
      blocks_.emplace_back();
      blocks_.back().reserve(std::max(kBlock, n));
    }
    blocks_.back().insert(blocks_.back().end(), b, b + n);
    payload_size_ += n;
  }

  /// Hands the file's bytes in order to `out(const unsigned char*, std::size_t)`: the header,
  /// the payload blocks, then the FNV-1a checksum of everything before it.
  template <class Out>
  void emit(Out&& out) const {
    unsigned char header[detail::kCheckpointHeader];
    std::memcpy(header, detail::kCheckpointMagic, 8);
    const std::uint32_t version = kCheckpointVersion, count = static_cast<std::uint32_t>(count_);
    const std::uint64_t payload = payload_size_;
    std::memcpy(header + 8, &version, 4);
    std::memcpy(header + 12, &count, 4);
    std::memcpy(header + 16, &payload, 8);
    std::uint64_t h = detail::fnv1a64(header, sizeof(header));
    out(header, sizeof(header));
    for (const auto& block : blocks_) {
      if (block.empty()) continue;
      h = detail::fnv1a64(block.data(), block.size(), h);
      out(block.data(), block.size());
    }
    unsigned char tail[8];
    std::memcpy(tail, &h, 8);
    out(tail, 8);
  }

  std::vector<std::vector<unsigned char>> blocks_;
  std::uint64_t payload_size_ = 0;
  std::set<std::string, std::less<>> keys_;
  std::size_t count_ = 0;
};

/// Reads and validates a checkpoint, then hands out entries by key with type and shape checks.
class CheckpointReader {
 public:
  /// One entry's type, shape and bytes (a view into the reader's buffer).
  struct Entry {
    CheckpointType type;
    std::uint64_t rows, cols;
    std::size_t offset, nbytes;
  };

  /// Parses an in-memory image; `name` is used in error messages.
  CheckpointReader(std::vector<unsigned char> image, std::string name) : image_(std::move(image)), name_(std::move(name)) {
    parse();
  }

  /// Reads `file`; throws remarl::Error naming the file when it is missing, not a regular file
  /// (a FIFO, a device, a directory; a symbolic link is followed to what it names), larger than
  /// `max_bytes` (checked before any byte is read; `bound_source`, when given, says what sets the
  /// bound and is quoted in that message), truncated, corrupt, not a checkpoint or of another format version. The file
  /// is opened non-blocking (a FIFO cannot stall the open) and read no further than its size at
  /// open time + 1 byte (a file that grows while read is rejected, not read without end).
  [[nodiscard]] static CheckpointReader read_file(const std::filesystem::path& file,
                                                  std::uint64_t max_bytes = kDefaultMaxCheckpointBytes,
                                                  std::string_view bound_source = {}) {
    const std::string name = file.string();
    const int fd = ::open(name.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
    REMARL_CHECK(fd >= 0, "remarl::Checkpoint: cannot open '", name, "': ", std::strerror(errno));
    struct FdGuard {
      int fd;
      ~FdGuard() { ::close(fd); }
    } guard{fd};
    struct stat st{};
    REMARL_CHECK(::fstat(fd, &st) == 0, "remarl::Checkpoint: cannot stat '", name, "': ", std::strerror(errno));
    REMARL_CHECK(S_ISREG(st.st_mode), "remarl::Checkpoint: '", name, "' is not a regular file (",
                 S_ISFIFO(st.st_mode) ? "a FIFO" : S_ISCHR(st.st_mode) || S_ISBLK(st.st_mode) ? "a device"
                 : S_ISDIR(st.st_mode) ? "a directory" : "a special file",
                 "); a checkpoint is a regular file written by remarl");
    const auto size = static_cast<std::uint64_t>(st.st_size);
    REMARL_CHECK(size <= max_bytes, "remarl::Checkpoint: '", name, "' is ", size, " bytes, more than the ",
                 max_bytes, " bytes a checkpoint of this run can hold",
                 bound_source.empty() ? std::string() : " (" + std::string(bound_source) + ")",
                 "; it is not this run's checkpoint");
    std::vector<unsigned char> image(static_cast<std::size_t>(size) + 1);
    std::size_t got = 0;
    while (got < image.size()) {
      const ssize_t r = ::read(fd, image.data() + got, image.size() - got);
      if (r < 0 && errno == EINTR) continue;
      REMARL_CHECK(r >= 0, "remarl::Checkpoint: cannot read '", name, "': ", std::strerror(errno));
      if (r == 0) break;
      got += static_cast<std::size_t>(r);
    }
    REMARL_CHECK(got <= size, "remarl::Checkpoint: '", name, "' grew while it was read (more than its ", size,
                 " bytes); another process is writing it");
    image.resize(got);
    return CheckpointReader(std::move(image), name);
  }

  /// Keys no `get`, `entry` or `has` asked for yet: after a whole load, an entry nobody read
  /// is a section the loading program does not have (e.g. a buffer the run's settings do not
  /// checkpoint), which the Experiment rejects.
  [[nodiscard]] std::vector<std::string> unread_keys() const {
    std::vector<std::string> out;
    for (const auto& [k, e] : entries_)
      if (read_.find(k) == read_.end()) out.push_back(k);
    return out;
  }

  [[nodiscard]] const std::string& name() const noexcept { return name_; }
  [[nodiscard]] bool has(std::string_view key) const {
    const auto it = entries_.find(key);
    if (it == entries_.end()) return false;
    read_.insert(it->first);
    return true;
  }
  [[nodiscard]] std::size_t size() const noexcept { return entries_.size(); }
  /// All keys, sorted.
  [[nodiscard]] std::vector<std::string> keys() const {
    std::vector<std::string> out;
    for (const auto& [k, e] : entries_) out.push_back(k);
    return out;
  }
  [[nodiscard]] const Entry& entry(std::string_view key) const {
    const auto it = entries_.find(key);
    REMARL_CHECK(it != entries_.end(), "remarl::Checkpoint: '", name_, "' has no entry '", key,
                 "'; it was written by a program with other components (resume with the same settings)");
    read_.insert(it->first);
    return it->second;
  }

  /// A scalar entry of type T.
  template <class T>
    requires std::is_arithmetic_v<T>
  [[nodiscard]] T get(std::string_view key) const {
    const Entry& e = typed(key, detail::checkpoint_type_of<T>(), 1, 1);
    T v;
    std::memcpy(&v, image_.data() + e.offset, sizeof(T));
    return v;
  }
  /// A matrix entry into `out` (resized); `rows`/`cols` >= 0 also check the stored shape.
  template <class T, int R, int C, int O, int MR, int MC>
  void get(std::string_view key, Eigen::Matrix<T, R, C, O, MR, MC>& out, Index rows = -1, Index cols = -1) const {
    const Entry& e = typed(key, detail::checkpoint_type_of<T>(), rows, cols);
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> dense(static_cast<Index>(e.rows), static_cast<Index>(e.cols));
    if (e.nbytes > 0) std::memcpy(dense.data(), image_.data() + e.offset, e.nbytes);
    out = dense;
  }
  /// A vector-of-scalars entry.
  template <class T>
    requires std::is_arithmetic_v<T>
  [[nodiscard]] std::vector<T> get_vector(std::string_view key) const {
    const Entry& e = typed(key, detail::checkpoint_type_of<T>(), -1, 1);
    std::vector<T> v(static_cast<std::size_t>(e.rows));
    if (e.nbytes > 0) std::memcpy(v.data(), image_.data() + e.offset, e.nbytes);
    return v;
  }
  [[nodiscard]] std::string get_string(std::string_view key) const {
    const Entry& e = typed(key, CheckpointType::kString, -1, 1);
    return std::string(reinterpret_cast<const char*>(image_.data() + e.offset), e.nbytes);
  }
  [[nodiscard]] Rng get_rng(std::string_view key) const {
    const Entry& e = typed(key, CheckpointType::kUint64, 5, 1);
    std::uint64_t words[5];
    std::memcpy(words, image_.data() + e.offset, sizeof(words));
    // xoshiro256** never leaves the all-zero state nor reaches it: such a stream is not one remarl wrote.
    REMARL_CHECK((words[0] | words[1] | words[2] | words[3]) != 0, "remarl::Checkpoint: '", name_, "' entry '", key,
                 "' is an all-zero RNG state (a generator stuck at 0), expected a state remarl's Rng can reach");
    Rng rng;
    rng.set_state({words[0], words[1], words[2], words[3]}, words[4]);
    return rng;
  }

 private:
  const Entry& typed(std::string_view key, CheckpointType type, Index rows, Index cols) const {
    const Entry& e = entry(key);
    REMARL_CHECK(e.type == type, "remarl::Checkpoint: '", name_, "' entry '", key, "' holds ",
                 detail::checkpoint_type_name(e.type), " (expected ", detail::checkpoint_type_name(type), ")");
    REMARL_CHECK((rows < 0 || e.rows == static_cast<std::uint64_t>(rows)) &&
                     (cols < 0 || e.cols == static_cast<std::uint64_t>(cols)),
                 "remarl::Checkpoint: '", name_, "' entry '", key, "' has shape ", e.rows, " x ", e.cols,
                 " (expected ", rows, " x ", cols,
                 "; -1 = any). Resume with the same settings as the run that wrote it");
    return e;
  }

  void parse() {
    const std::size_t n = image_.size();
    REMARL_CHECK(n >= detail::kCheckpointHeader + 8, "remarl::Checkpoint: '", name_, "' is truncated (", n,
                 " bytes vs at least ", detail::kCheckpointHeader + 8, " for an empty checkpoint)");
    REMARL_CHECK(std::memcmp(image_.data(), detail::kCheckpointMagic, 8) == 0, "remarl::Checkpoint: '", name_,
                 "' is not a remarl checkpoint (bad magic bytes)");
    std::uint32_t version = 0, count = 0;
    std::uint64_t payload = 0;
    std::memcpy(&version, image_.data() + 8, 4);
    std::memcpy(&count, image_.data() + 12, 4);
    std::memcpy(&payload, image_.data() + 16, 8);
    REMARL_CHECK(version == kCheckpointVersion, "remarl::Checkpoint: '", name_, "' has format version ", version,
                 " (vs ", kCheckpointVersion, ", the only version this build reads)");
    REMARL_CHECK(payload <= n && n == detail::kCheckpointHeader + payload + 8, "remarl::Checkpoint: '", name_,
                 "' is truncated or has trailing bytes (", n, " bytes vs ",
                 detail::kCheckpointHeader + static_cast<std::size_t>(payload <= n ? payload : 0) + 8,
                 " declared in its header)");
    const std::size_t body = detail::kCheckpointHeader + static_cast<std::size_t>(payload);
    std::uint64_t stored = 0;
    std::memcpy(&stored, image_.data() + body, 8);
    REMARL_CHECK(detail::fnv1a64(image_.data(), body) == stored, "remarl::Checkpoint: '", name_,
                 "' is corrupt (checksum mismatch); delete it or resume from an intact copy");
    std::size_t pos = detail::kCheckpointHeader;
    auto need = [&](std::size_t k) {
      REMARL_CHECK(k <= body - pos, "remarl::Checkpoint: '", name_, "' has a malformed entry at byte ", pos);
    };
    for (std::uint32_t i = 0; i < count; ++i) {
      std::uint16_t klen = 0;
      need(2);
      std::memcpy(&klen, image_.data() + pos, 2);
      pos += 2;
      need(klen);
      std::string key(reinterpret_cast<const char*>(image_.data() + pos), klen);
      pos += klen;
      need(17);
      Entry e{};
      std::uint8_t t = 0;
      std::memcpy(&t, image_.data() + pos, 1);
      std::memcpy(&e.rows, image_.data() + pos + 1, 8);
      std::memcpy(&e.cols, image_.data() + pos + 9, 8);
      pos += 17;
      e.type = static_cast<CheckpointType>(t);
      const std::size_t es = detail::checkpoint_type_size(e.type);
      REMARL_CHECK(es > 0, "remarl::Checkpoint: '", name_, "' entry '", key, "' has unknown type ", int{t});
      // An empty entry (rows or cols 0) passes the payload bound below with any other extent:
      // bound both by the payload so neither wraps to a negative Index (fuzz finding F1).
      REMARL_CHECK(e.rows <= body && e.cols <= body, "remarl::Checkpoint: '", name_, "' entry '", key,
                   "' has shape ", e.rows, " x ", e.cols, ", expected each extent at most the payload's ", body,
                   " bytes");
      REMARL_CHECK(e.cols == 0 || e.rows <= (body - pos) / es / e.cols, "remarl::Checkpoint: '", name_,
                   "' entry '", key, "' overruns the payload");
      e.nbytes = static_cast<std::size_t>(e.rows * e.cols) * es;
      need(e.nbytes);
      e.offset = pos;
      pos += e.nbytes;
      REMARL_CHECK(entries_.emplace(std::move(key), e).second, "remarl::Checkpoint: '", name_,
                   "' holds a duplicate key");
    }
    REMARL_CHECK(pos == body, "remarl::Checkpoint: '", name_, "' has ", body - pos,
                 " unparsed payload bytes after ", count, " entries");
  }

  std::vector<unsigned char> image_;
  std::string name_;
  std::map<std::string, Entry, std::less<>> entries_;
  mutable std::set<std::string, std::less<>> read_;  // keys asked for (unread_keys)
};

/// A learner whose whole state (every network, optimiser, counter, normalisation statistic and
/// RNG its future updates depend on) writes itself under a key prefix: `save(writer, prefix)`
/// and `load(reader, prefix)` (PpoLearner models it).
template <class L>
concept SavableLearner = requires(const L& cl, L& l, CheckpointWriter& w, const CheckpointReader& r,
                                  std::string_view prefix) {
  cl.save(w, prefix);
  l.load(r, prefix);
};

/// Writes a learner's whole state under `prefix`. A Recursion (or an algorithm built on one,
/// such as ReMappo) saves its owned learner: the levels keep no state between updates.
template <class L>
void save_learner(CheckpointWriter& w, std::string_view prefix, const L& learner) {
  if constexpr (SavableLearner<L>) {
    learner.save(w, prefix);
  } else {
    static_assert(requires { learner.learner(); } && SavableLearner<std::decay_t<decltype(learner.learner())>>,
                  "remarl::save_learner: the learner has no `save(CheckpointWriter&, std::string_view) const` "
                  "and `load(const CheckpointReader&, std::string_view)`; add them (see PpoLearner), or pass a "
                  "Recursion over such a learner.");
    learner.learner().save(w, prefix);
  }
}

/// Loads what save_learner wrote under `prefix` into a learner built with the same config
/// (every key, type and shape is checked; a mismatch throws remarl::Error naming the key).
template <class L>
void load_learner(const CheckpointReader& r, std::string_view prefix, L& learner) {
  if constexpr (SavableLearner<L>) {
    learner.load(r, prefix);
  } else {
    static_assert(requires { learner.learner(); } && SavableLearner<std::decay_t<decltype(learner.learner())>>,
                  "remarl::load_learner: the learner has no `save` / `load` pair; see save_learner.");
    learner.learner().load(r, prefix);
  }
}

}  // namespace remarl

#endif  // REMARL_TRAIN_CHECKPOINT_HPP
