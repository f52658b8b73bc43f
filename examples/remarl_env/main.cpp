// remarl-env: `remarl-env FAMILY:TASK [--info | --random-episodes N | --record FILE]`.
// SPDX-License-Identifier: MIT
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <string>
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

void list_known(const std::vector<remarl_env::Family>& fams, const std::string& only_prefix) {
  for (const auto& f : fams) {
    if (!only_prefix.empty() && f.prefix != only_prefix) continue;
    std::fprintf(stderr, "known %s tasks:", f.prefix.c_str());
    for (const auto& t : f.tasks()) std::fprintf(stderr, " %s:%s", f.prefix.c_str(), t.c_str());
    std::fprintf(stderr, "\n");
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"remarl-env: inspect and exercise remarl's bundled environments"};
  std::string spec;
  remarl_env::Options opt;
  app.add_option("task", spec, "FAMILY:TASK, e.g. smax:3m or mujoco:HalfCheetah-2x3")->required();
  app.add_flag("--info", opt.info, "print one JSON object with the task's sizes");
  app.add_option("--random-episodes", opt.random_episodes,
                 "run N episodes of a uniformly random (masked) policy and print statistics")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--seed", opt.seed, "seed of the run")->capture_default_str();
  app.add_option("--record", opt.record, "record one random episode to this JSON Lines file");
  app.add_option("--threads", opt.threads, "worker threads")->capture_default_str()->check(CLI::PositiveNumber);
  app.add_option("--num-envs", opt.num_envs, "copies stepped together by --random-episodes")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);

  const auto fams = families();
  const auto colon = spec.find(':');
  const std::string prefix = colon == std::string::npos ? spec : spec.substr(0, colon);
  const std::string task = colon == std::string::npos ? std::string() : spec.substr(colon + 1);
  const auto fam = std::find_if(fams.begin(), fams.end(), [&](const auto& f) { return f.prefix == prefix; });
  if (fam == fams.end()) {
    std::fprintf(stderr, "remarl-env: unknown environment family '%s' in '%s'\n", prefix.c_str(), spec.c_str());
    list_known(fams, "");
    return 2;
  }
  const auto tasks = fam->tasks();
  if (std::find(tasks.begin(), tasks.end(), task) == tasks.end()) {
    std::fprintf(stderr, "remarl-env: unknown %s task '%s'\n", prefix.c_str(), task.c_str());
    list_known(fams, prefix);
    return 2;
  }
  if (!opt.info && opt.random_episodes == 0 && opt.record.empty()) {
    std::fprintf(stderr, "remarl-env: nothing to do; pass --info, --random-episodes N or --record FILE\n");
    return 2;
  }
  try {
    return fam->run(task, opt);
  } catch (const remarl::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "remarl-env: %s\n", e.what());
    return 1;
  }
}
