// remarl-env: `remarl-env FAMILY:TASK [--info | --random-episodes N | --record FILE]`.
// SPDX-License-Identifier: MIT
#include <CLI/CLI.hpp>

#include <algorithm>
#include <charconv>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <tuple>
#include <vector>

#include "family.hpp"
#include "remarl/core/error.hpp"

namespace {

std::vector<remarl_env::Family> families() {
  std::vector<remarl_env::Family> out;
#ifdef REMARL_ENV_HAVE_SMAX
  out.push_back(remarl_env::smax_family());
#endif
#ifdef REMARL_ENV_HAVE_MUJOCO
  out.push_back(remarl_env::mujoco_family());
#endif
  return out;
}

/// Parses a flag's text as a whole number in [lo, hi]; anything else is a remarl::Error naming the
/// flag, the text and the expected range (CLI11's own validators print raw texts and odd codes).
template <class Int>
Int parse_whole(const std::string& flag, const std::string& text, Int lo, Int hi) {
  Int v{};
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (ec != std::errc() || ptr != end || v < lo || v > hi)
    remarl::detail::fail("remarl-env: ", flag, " = \"", text, "\" is invalid; expected a whole number in [", lo,
                         ", ", hi, "]");
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"remarl-env: inspect and exercise remarl's bundled environments"};
  std::string spec;
  remarl_env::Options opt;
  app.add_option("task", spec, "FAMILY:TASK, e.g. smax:3m or mujoco:HalfCheetah-2x3")->required();
  app.add_flag("--info", opt.info, "print one JSON object with the task's sizes");
  // Numbers are taken as text and checked below, as remarl-train does (clear errors, exit 2).
  std::string episodes_text = "0", seed_text = "0", threads_text = "1", num_envs_text = "64";
  app.add_option("--random-episodes", episodes_text,
                 "run N episodes of a uniformly random (masked) policy and print statistics")
      ->type_name("N");
  app.add_option("--seed", seed_text, "seed of the run")->default_str("0")->type_name("SEED");
  app.add_option("--record", opt.record, "record one random episode to this JSON Lines file");
  app.add_option("--threads", threads_text, "worker threads")->default_str("1")->type_name("T");
  app.add_option("--num-envs", num_envs_text, "copies stepped together by --random-episodes")
      ->default_str("64")
      ->type_name("E");
  std::signal(SIGXFSZ, SIG_IGN);  // a file-size limit makes --record's write fail (exit 2), not kill the process
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "remarl-env: %s; see remarl-env --help\n", e.what());
    return 2;
  }
  try {
    opt.random_episodes = parse_whole<long>("--random-episodes", episodes_text, 0, 1'000'000'000);
    opt.seed = parse_whole<std::uint64_t>("--seed", seed_text, 0, ~std::uint64_t{0});
    opt.threads = parse_whole<int>("--threads", threads_text, 1, 256);
    opt.num_envs = parse_whole<long>("--num-envs", num_envs_text, 1, 65536);
  } catch (const remarl::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }

  const auto fams = families();
  std::vector<remarl_examples::EnvFamily> infos;
  for (const auto& f : fams) infos.push_back(f.info);
  std::string prefix, task;
  try {
    std::tie(prefix, task) = remarl_examples::parse_env_spec(infos, spec, "remarl-env", "\"" + spec + "\"");
  } catch (const remarl::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  }
  const auto fam = std::find_if(fams.begin(), fams.end(), [&](const auto& f) { return f.info.prefix == prefix; });
  if (!opt.info && opt.random_episodes == 0 && opt.record.empty()) {
    std::fprintf(stderr, "remarl-env: nothing to do; pass --info, --random-episodes N or --record FILE\n");
    return 2;
  }
  try {  // every error exits 2 with the program's prefix (a write failure of --record too)
    return fam->run(task, opt);
  } catch (const remarl::Error& e) {
    const bool own = std::strncmp(e.what(), "remarl-env", 10) == 0;
    std::fprintf(stderr, "%s%s\n", own ? "" : "remarl-env: ", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "remarl-env: %s\n", e.what());
    return 2;
  }
}
