// Tests of remarl/train/checkpoint.hpp: round trip, corruption, version and atomic replacement.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "remarl/train/checkpoint.hpp"

namespace fs = std::filesystem;

namespace {

fs::path scratch_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("remarl_ckpt_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::vector<unsigned char> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::vector<unsigned char>& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

// FNV-1a 64 written out again from its published constants (offset basis, prime).
std::uint64_t reference_fnv1a(const std::vector<unsigned char>& b, std::size_t n) {
  std::uint64_t h = 14695981039346656037ULL;
  for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ULL;
  return h;
}

remarl::CheckpointWriter sample_writer() {
  remarl::CheckpointWriter w;
  w.put("counters/updates", std::int64_t{-12345678901});
  w.put("counters/seed", std::uint64_t{0xFFFFFFFFFFFFFFF1ULL});
  w.put("x/float", 1.5f);
  w.put("x/double", 0.1);
  remarl::Matrix m(3, 2);
  m << 1.f, -2.f, 3.5f, 1e-30f, -0.f, 7.f;
  w.put("x/matrix", m);
  remarl::VectorD v(4);
  v << 1.0 / 3.0, -2.0, 1e300, 0.0;
  w.put("x/vectord", v);
  remarl::VectorI vi(3);
  vi << 7, -1, 2147483647;
  w.put("x/vectori", vi);
  w.put("x/list", std::vector<double>{2.5, -1.0});
  w.put_string("x/text", "hello, checkpoint");
  remarl::Rng rng(42);
  for (int i = 0; i < 5; ++i) (void)rng();
  w.put("rng/sampler", rng);
  return w;
}

}  // namespace

TEST_CASE("checkpoint round trip restores every entry bit for bit", "[unit][train][checkpoint]") {
  const fs::path dir = scratch_dir("roundtrip");
  const fs::path file = dir / "sub" / "a.ckpt";
  sample_writer().write_file(file);
  const auto r = remarl::CheckpointReader::read_file(file);
  CHECK(r.size() == 10);
  CHECK(r.get<std::int64_t>("counters/updates") == -12345678901);
  CHECK(r.get<std::uint64_t>("counters/seed") == 0xFFFFFFFFFFFFFFF1ULL);
  CHECK(r.get<float>("x/float") == 1.5f);
  CHECK(r.get<double>("x/double") == 0.1);
  remarl::Matrix m;
  r.get("x/matrix", m, 3, 2);
  REQUIRE(m.rows() == 3);
  REQUIRE(m.cols() == 2);
  // The comma initializer fills row by row; storage (and the file) is column-major.
  CHECK(m(0, 1) == -2.f);
  CHECK(m(1, 0) == 3.5f);
  CHECK(m(1, 1) == 1e-30f);
  CHECK(std::signbit(m(2, 0)));  // -0.f kept
  CHECK(m(2, 1) == 7.f);
  remarl::VectorD v;
  r.get("x/vectord", v);
  CHECK(v(0) == 1.0 / 3.0);
  CHECK(v(2) == 1e300);
  remarl::VectorI vi;
  r.get("x/vectori", vi);
  CHECK(vi(2) == 2147483647);
  CHECK(r.get_vector<double>("x/list") == std::vector<double>{2.5, -1.0});
  CHECK(r.get_string("x/text") == "hello, checkpoint");
  remarl::Rng expected(42);
  for (int i = 0; i < 5; ++i) (void)expected();
  remarl::Rng restored = r.get_rng("rng/sampler");
  CHECK(restored == expected);
  for (int i = 0; i < 100; ++i) REQUIRE(restored() == expected());
  fs::remove_all(dir);
}

TEST_CASE("checkpoint file layout matches the documented header and checksum", "[unit][train][checkpoint]") {
  const fs::path dir = scratch_dir("layout");
  remarl::CheckpointWriter w;
  w.put("a", std::int64_t{1});
  w.write_file(dir / "x.ckpt");
  const auto b = read_bytes(dir / "x.ckpt");
  // 24-byte header + one entry (2 + 1 key + 1 type + 8 rows + 8 cols + 8 data) + 8 checksum.
  REQUIRE(b.size() == 24 + 28 + 8);
  CHECK(std::memcmp(b.data(), "REMARLCK", 8) == 0);
  std::uint32_t version, count;
  std::uint64_t payload, sum;
  std::memcpy(&version, b.data() + 8, 4);
  std::memcpy(&count, b.data() + 12, 4);
  std::memcpy(&payload, b.data() + 16, 8);
  std::memcpy(&sum, b.data() + b.size() - 8, 8);
  CHECK(version == 1);
  CHECK(count == 1);
  CHECK(payload == 28);
  CHECK(sum == reference_fnv1a(b, b.size() - 8));
  fs::remove_all(dir);
}

TEST_CASE("a truncated checkpoint is rejected naming the file", "[unit][train][checkpoint]") {
  const fs::path dir = scratch_dir("truncated");
  const fs::path file = dir / "t.ckpt";
  sample_writer().write_file(file);
  const auto full = read_bytes(file);
  for (std::size_t n : {std::size_t{0}, std::size_t{5}, std::size_t{24}, full.size() / 2, full.size() - 1}) {
    write_bytes(file, std::vector<unsigned char>(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(n)));
    INFO("truncated to " << n << " bytes");
    REQUIRE_THROWS_AS(remarl::CheckpointReader::read_file(file), remarl::Error);
    REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(file), Catch::Contains(file.string()));
  }
  // Trailing garbage is as wrong as a missing tail.
  auto longer = full;
  longer.push_back(0);
  write_bytes(file, longer);
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(file), Catch::Contains("trailing"));
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(dir / "missing.ckpt"), Catch::Contains("missing.ckpt"));
  fs::remove_all(dir);
}

TEST_CASE("every single flipped byte of a checkpoint is detected", "[unit][train][checkpoint]") {
  const fs::path dir = scratch_dir("flipped");
  const fs::path file = dir / "f.ckpt";
  sample_writer().write_file(file);
  const auto full = read_bytes(file);
  REQUIRE_NOTHROW(remarl::CheckpointReader(full, "f"));
  for (std::size_t i = 0; i < full.size(); ++i) {
    auto bad = full;
    bad[i] ^= 0x10;
    INFO("byte " << i << " of " << full.size());
    REQUIRE_THROWS_AS(remarl::CheckpointReader(bad, file.string()), remarl::Error);
  }
  auto bad = full;
  bad[full.size() / 2] ^= 0x01;
  write_bytes(file, bad);
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(file),
                      Catch::Contains(file.string()) && Catch::Contains("corrupt"));
  fs::remove_all(dir);
}

TEST_CASE("a checkpoint of another format version is rejected even with a valid checksum", "[unit][train][checkpoint]") {
  const fs::path dir = scratch_dir("version");
  const fs::path file = dir / "v.ckpt";
  sample_writer().write_file(file);
  auto b = read_bytes(file);
  const std::uint32_t v2 = 2;
  std::memcpy(b.data() + 8, &v2, 4);
  const std::uint64_t sum = reference_fnv1a(b, b.size() - 8);  // a well-formed version-2 file
  std::memcpy(b.data() + b.size() - 8, &sum, 8);
  write_bytes(file, b);
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(file),
                      Catch::Contains(file.string()) && Catch::Contains("format version 2"));
  // Another program's file.
  write_bytes(file, std::vector<unsigned char>(64, 'x'));
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(file), Catch::Contains("not a remarl checkpoint"));
  fs::remove_all(dir);
}

TEST_CASE("checkpoint entries are checked for key and type and shape", "[unit][train][checkpoint]") {
  const auto w = sample_writer();
  const remarl::CheckpointReader r(w.bytes(), "mem");
  REQUIRE_THROWS_WITH(r.get<double>("nope"), Catch::Contains("no entry 'nope'"));
  REQUIRE_THROWS_WITH(r.get<float>("x/double"), Catch::Contains("float64"));
  remarl::Matrix m;
  REQUIRE_THROWS_WITH(r.get("x/matrix", m, 2, 3), Catch::Contains("shape 3 x 2"));
  remarl::CheckpointWriter dup;
  dup.put("k", 1.0);
  REQUIRE_THROWS_AS(dup.put("k", 2.0), remarl::Error);
}

TEST_CASE("checkpoint writes replace the old file atomically", "[unit][train][checkpoint]") {
  const fs::path dir = scratch_dir("atomic");
  const fs::path file = dir / "latest.ckpt";
  remarl::CheckpointWriter a, b;
  a.put("gen", std::int64_t{1});
  b.put("gen", std::int64_t{2});
  a.write_file(file);
  // A writer killed mid-write leaves only a stale temporary; the checkpoint itself is intact.
  write_bytes(fs::path(file.string() + ".tmp"), {1, 2, 3});
  CHECK(remarl::CheckpointReader::read_file(file).get<std::int64_t>("gen") == 1);
  b.write_file(file);
  CHECK(remarl::CheckpointReader::read_file(file).get<std::int64_t>("gen") == 2);
  CHECK_FALSE(fs::exists(file.string() + ".tmp"));
  // Only the one checkpoint file remains in the directory.
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file() ? 1 : 0;
  CHECK(files == 1);
  // A directory that cannot be created is an error naming it, not a crash.
  write_bytes(dir / "plainfile", {0});
  REQUIRE_THROWS_AS(a.write_file(dir / "plainfile" / "x.ckpt"), remarl::Error);
  fs::remove_all(dir);
}

TEST_CASE("checkpoint entries of views keep their values: strided, row-major, blocks, maps", "[unit][train][checkpoint]") {
  // put() copies contiguous column-major storage straight into the payload and everything else
  // through a column-major copy: each view must read back as the dense matrix it shows.
  Eigen::Matrix<float, 4, 5> base;
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 4; ++i) base(i, j) = static_cast<float>(10 * i + j);
  const remarl::Matrix full = base;
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> row_major = full;
  const Eigen::Map<const remarl::Matrix, 0, Eigen::OuterStride<>> strided(full.data(), 2, 3, Eigen::OuterStride<>(4));
  remarl::CheckpointWriter w;
  w.put("full", full);
  w.put("row_major", row_major);
  w.put("row_major_row", row_major.row(1));
  w.put("row_major_col", row_major.col(2));
  w.put("inner_block", full.block(1, 1, 2, 3));  // not contiguous: outer stride 4, not 2
  w.put("columns", full.middleCols(1, 3));       // contiguous
  w.put("row", full.row(2));                     // stride 4 between entries
  w.put("transposed", full.transpose());
  w.put("strided_map", strided);
  const remarl::CheckpointReader r(w.bytes(), "views");
  const auto back = [&](const char* key, Eigen::Index rows, Eigen::Index cols) {
    remarl::Matrix m;
    r.get(key, m, rows, cols);
    return m;
  };
  CHECK(back("full", 4, 5) == full);
  CHECK(back("row_major", 4, 5) == full);
  CHECK(back("row_major_row", 1, 5) == full.row(1));
  CHECK(back("row_major_col", 4, 1) == full.col(2));
  CHECK(back("inner_block", 2, 3) == full.block(1, 1, 2, 3));
  CHECK(back("columns", 4, 3) == full.middleCols(1, 3));
  CHECK(back("row", 1, 5) == full.row(2));
  CHECK(back("transposed", 5, 4) == full.transpose());
  CHECK(back("strided_map", 2, 3) == full.block(0, 0, 2, 3));
}

TEST_CASE("a checkpoint larger than one payload block writes the same bytes as its image", "[unit][train][checkpoint]") {
  // The payload is kept in 64 MiB blocks (an entry larger than that gets its own): entries
  // before, across and after a block boundary, written to a file and as bytes(), must be one
  // image, and read back bit for bit.
  const fs::path dir = scratch_dir("blocks");
  remarl::VectorI small(1000), large((std::size_t{1} << 26) / sizeof(int) + 17);  // > 64 MiB
  for (Eigen::Index i = 0; i < small.size(); ++i) small(i) = static_cast<int>(3 * i + 1);
  for (Eigen::Index i = 0; i < large.size(); ++i) large(i) = static_cast<int>(i ^ 0x5A5A5A);
  remarl::CheckpointWriter w;
  w.put("a/small", small);
  w.put("b/large", large);
  w.put("c/small", small);
  w.put("d/count", std::int64_t{7});
  w.write_file(dir / "x.ckpt");
  const auto file = read_bytes(dir / "x.ckpt");
  const auto image = w.bytes();
  REQUIRE(file.size() == w.file_size());
  CHECK(file == image);
  std::uint64_t sum;
  std::memcpy(&sum, file.data() + file.size() - 8, 8);
  CHECK(sum == reference_fnv1a(file, file.size() - 8));
  const auto r = remarl::CheckpointReader::read_file(dir / "x.ckpt");
  remarl::VectorI got;
  r.get("b/large", got);
  CHECK(got == large);
  r.get("c/small", got);
  CHECK(got == small);
  CHECK(r.get<std::int64_t>("d/count") == 7);
  fs::remove_all(dir);
}
