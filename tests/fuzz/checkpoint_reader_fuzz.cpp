// libFuzzer target: remarl::CheckpointReader on arbitrary bytes, as read and with the header's
// payload size and checksum fixed up (so mutations reach the entry parser), then every entry
// handed out through each getter its type and shape allow.
// SPDX-License-Identifier: MIT
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_util.hpp"
#include "remarl/core/error.hpp"
#include "remarl/train/checkpoint.hpp"

namespace {

template <class T>
void read_as(const remarl::CheckpointReader& r, const std::string& key, const remarl::CheckpointReader::Entry& e) {
  Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> m;
  r.get(key, m);
  if (e.rows == 1 && e.cols == 1) (void)r.get<T>(key);
  if (e.cols == 1) (void)r.get_vector<T>(key);
}

void parse_and_read(std::vector<unsigned char> image) {
  try {
    const remarl::CheckpointReader r(std::move(image), "fuzz.ckpt");
    for (const std::string& key : r.keys()) {
      const auto& e = r.entry(key);
      try {
        switch (e.type) {
          case remarl::CheckpointType::kInt64: read_as<std::int64_t>(r, key, e); break;
          case remarl::CheckpointType::kUint64:
            read_as<std::uint64_t>(r, key, e);
            if (e.rows == 5 && e.cols == 1) (void)r.get_rng(key)();
            break;
          case remarl::CheckpointType::kFloat32: read_as<float>(r, key, e); break;
          case remarl::CheckpointType::kFloat64: read_as<double>(r, key, e); break;
          case remarl::CheckpointType::kUint8: read_as<std::uint8_t>(r, key, e); break;
          case remarl::CheckpointType::kInt32: read_as<std::int32_t>(r, key, e); break;
          case remarl::CheckpointType::kString: (void)r.get_string(key); break;
        }
      } catch (const remarl::Error& e) {
        remarl_fuzz::rejected(e);
      }
    }
  } catch (const remarl::Error& e) {
    remarl_fuzz::rejected(e);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  parse_and_read(std::vector<unsigned char>(data, data + size));
  parse_and_read(remarl_fuzz::fix_checkpoint(data, size));
  return 0;
}
