// libFuzzer target: remarl-train's resume path on a hostile checkpoint. The input is a checkpoint
// image (its payload size and checksum are fixed up, so every mutation reaches the loaders); the
// run's settings are those of the configs/*.json file whose fingerprint the checkpoint carries
// (the seed corpus holds one real checkpoint per config, corpus/README.md). Each input builds a
// small real session of that algorithm through remarl-train's registry and plug-ins, resumes an
// Experiment from the checkpoint (the experiment counters, metrics rows, the learner, its
// optimisers, the runner's RNGs and credit, the replay or episode buffer), trains at most two
// updates on what was loaded and then plays one greedy episode, as --play does.
// A remarl::Error is a correct answer to a bad checkpoint; anything else is a finding.
// SPDX-License-Identifier: MIT
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "../../examples/train/harness.hpp"
#include "fuzz_util.hpp"

namespace {

namespace fs = std::filesystem;
using remarl_train::Registry;
using remarl_train::Settings;

struct RunConfig {
  Settings settings;
  std::string fingerprint, family, task;
};

/// Every configs/*.json resolved as remarl-train resolves a --config file (seed 0).
const std::vector<RunConfig>& configs() {
  static const std::vector<RunConfig> all = [] {
    const Registry& reg = Registry::global();
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(REMARL_FUZZ_CONFIG_DIR))
      if (e.path().extension() == ".json") files.push_back(e.path());
    std::sort(files.begin(), files.end());
    std::vector<RunConfig> out;
    for (const auto& f : files) {
      Settings s(reg.all_settings(remarl_train::harness_settings(reg)));
      s.load_json_file(f);
      const std::string env = s.get_string("env");
      if (reg.families().count(env.substr(0, env.find(':'))) == 0) continue;  // mujoco:* in a build without MuJoCo
      remarl_train::resolve(s, reg);
      const auto [family, task] = reg.parse_env(env);
      std::string fp = remarl_train::fingerprint(s, 0);
      out.push_back({std::move(s), std::move(fp), family, task});
    }
    return out;
  }();
  return all;
}

struct StopAfterTwoUpdates {};  // thrown from the progress callback to end the run

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::vector<unsigned char> image = remarl_fuzz::fix_checkpoint(data, size);
  const RunConfig* config = nullptr;
  try {
    const remarl::CheckpointReader r(image, "fuzz.ckpt");
    const std::string fp = r.get_string("experiment/fingerprint");
    for (const auto& c : configs())
      if (c.fingerprint == fp) config = &c;
  } catch (const remarl::Error& e) {
    remarl_fuzz::rejected(e);
  }
  if (config == nullptr) {  // not one of the configs' checkpoints: the reader target's business
    // run.sh replays the seeds and regressions with REMARL_FUZZ_REQUIRE_CONFIG=1: a seed that
    // matches no config (a stale corpus: make_corpus.sh) would otherwise test nothing silently.
    static const bool require = std::getenv("REMARL_FUZZ_REQUIRE_CONFIG") != nullptr;
    if (require) {
      std::fprintf(stderr, "remarl fuzz: this checkpoint's fingerprint matches no tests/fuzz/configs/*.json "
                           "(regenerate the corpus: tests/fuzz/make_corpus.sh)\n");
      std::abort();
    }
    return 0;
  }
  const fs::path run = remarl_fuzz::scratch_dir() / "run";
  std::error_code ec;
  fs::remove_all(run, ec);
  fs::create_directories(run / "checkpoints");
  remarl_fuzz::write_bytes(remarl::Experiment::checkpoint_path(run), image.data(), image.size());
  const Settings& s = config->settings;
  try {
    auto session = Registry::global().factory(s.get_string("algo"), config->family)(
        remarl_train::SessionRequest{s, config->task, 0, 1, nullptr});
    const remarl::ExperimentOptions opt = remarl_train::experiment_options(s, 0, run);  // config->fingerprint's
    remarl::Experiment ex(*session, opt);
    int calls = 0;  // after the resumed one: one per update, one more per evaluation
    ex.on_progress([&calls](const remarl::ExperimentProgress& p) {
      if (!p.resumed && ++calls >= 2) throw StopAfterTwoUpdates{};
    });
    try {
      (void)ex.run(true);
    } catch (const StopAfterTwoUpdates&) {
    }
    (void)session->evaluate(1, 7);
  } catch (const remarl::Error& e) {
    remarl_fuzz::rejected(e);
  }
  return 0;
}
