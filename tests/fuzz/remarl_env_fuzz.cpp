// libFuzzer target: remarl-env's command line (examples/remarl_env/main.cpp, compiled here with its
// main renamed). The input is argv[1..], NUL-separated. So that an input stays fast and harmless,
// the target rewrites three things before calling main: --record's file is always this process's
// scratch file, and the numbers of --random-episodes, --num-envs and --threads are capped (4, 4
// and 2) when they are plain decimal numbers larger than that (the range checks of larger values
// are the same code, exercised by the cap's inputs that are not plain numbers).
// SPDX-License-Identifier: MIT
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "fuzz_util.hpp"

int remarl_env_main(int argc, char** argv);

namespace {

/// `text` with its value capped at `cap` when it is a plain decimal number above it.
std::string capped(const std::string& text, unsigned long long cap) {
  unsigned long long v = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (p == text.data() + text.size() && (ec == std::errc::result_out_of_range || (ec == std::errc() && v > cap)))
    return std::to_string(cap);
  return text;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::vector<std::string> args = remarl_fuzz::split(std::string_view(reinterpret_cast<const char*>(data), size), '\0');
  const std::string record = (remarl_fuzz::scratch_dir() / "env.jsonl").string();
  const std::vector<std::pair<std::string, unsigned long long>> caps = {
      {"--random-episodes", 4}, {"--num-envs", 4}, {"--threads", 2}};
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string& a = args[i];
    if (a == "--record" && i + 1 < args.size()) args[i + 1] = record;
    else if (a.rfind("--record=", 0) == 0) a = "--record=" + record;
    for (const auto& [flag, cap] : caps) {
      if (a == flag && i + 1 < args.size()) args[i + 1] = capped(args[i + 1], cap);
      else if (a.rfind(flag + "=", 0) == 0) a = flag + "=" + capped(a.substr(flag.size() + 1), cap);
    }
  }
  std::vector<char*> argv{const_cast<char*>("remarl-env")};
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  (void)remarl_env_main(static_cast<int>(argv.size()) - 1, argv.data());
  return 0;
}
