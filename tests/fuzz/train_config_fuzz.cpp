// libFuzzer target: remarl-train's settings layer (examples/train/settings.hpp, harness.hpp,
// registry.hpp) with every algorithm's settings registered by the real plug-ins. The input is a
// JSON config file, then a NUL byte, then command-line tokens separated by NUL bytes. It goes
// through what a fresh run and a --resume do before any training: --config FILE, CLI11's parse of
// the flags, the flags over the file, resolve (derived defaults, K ranges, FAMILY:TASK, the
// factory), the run directory, config.json and the fingerprint; then the same JSON as a run's
// config.json (load_run_settings, what --resume and --play read). No session is built.
// A remarl::Error (or CLI11's own parse error, which run_cli turns into an exit code) is a
// correct answer; any other exception escaping, and every crash, is a finding.
// SPDX-License-Identifier: MIT
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "../../examples/train/harness.hpp"
#include "fuzz_util.hpp"

namespace {

namespace fs = std::filesystem;
using remarl_train::Registry;

void fresh_run(const fs::path& config, const std::vector<std::string>& flags) {
  const Registry& reg = Registry::global();
  remarl_train::Settings settings(reg.all_settings(remarl_train::harness_settings(reg)));
  remarl_train::Cli cli(remarl_train::kAbout);
  remarl_train::build_cli(cli, settings, reg);
  std::vector<const char*> argv{"remarl-train"};
  for (const auto& f : flags) argv.push_back(f.c_str());
  try {
    cli.app.parse(static_cast<int>(argv.size()), argv.data());
  } catch (const CLI::Error&) {
  }
  try {
    settings.load_json_file(config);
    for (const auto& [key, o] : cli.options)
      if (o->count() > 0) settings.set_text(key, cli.raw[key], "flag " + remarl_train::flag_name(key) + ":");
    remarl_train::resolve(settings, reg);
    const auto& seeds = settings.get_seeds("seeds");  // up to 100000 of them: the first few do
    for (std::size_t i = 0; i < seeds.size() && i < 3; ++i) {
      const std::uint64_t seed = seeds[i];
      (void)remarl_train::run_directory(settings, reg, seed);
      (void)remarl_train::run_config(settings, reg, seed).dump(2);
      (void)remarl_train::fingerprint(settings, seed);
    }
  } catch (const remarl::Error& e) {
    remarl_fuzz::rejected(e);
  }
}

void resumed_run(const fs::path& dir) {
  const Registry& reg = Registry::global();
  remarl_train::Settings settings(reg.all_settings(remarl_train::harness_settings(reg)));
  remarl_train::Cli cli(remarl_train::kAbout);
  remarl_train::build_cli(cli, settings, reg);
  try {
    const auto [s, seed] = remarl_train::load_run_settings(dir, reg, cli);
    (void)remarl_train::fingerprint(s, seed);
  } catch (const remarl::Error& e) {
    remarl_fuzz::rejected(e);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<std::string> parts =
      remarl_fuzz::split(std::string_view(reinterpret_cast<const char*>(data), size), '\0');
  const fs::path dir = remarl_fuzz::scratch_dir() / "config";
  fs::create_directories(dir);
  const fs::path config = dir / "config.json";
  remarl_fuzz::write_bytes(config, parts[0].data(), parts[0].size());
  fresh_run(config, std::vector<std::string>(parts.begin() + 1, parts.end()));
  resumed_run(dir);
  return 0;
}
