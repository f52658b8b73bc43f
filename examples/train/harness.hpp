// remarl-train: command line, settings resolution, run directories and the per-seed loop.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_HARNESS_HPP
#define REMARL_EXAMPLES_TRAIN_HARNESS_HPP

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "progress.hpp"
#include "registry.hpp"
#include "remarl/train/experiment.hpp"
#include "remarl/version.hpp"
#include "settings.hpp"

namespace remarl_train {

namespace fs = std::filesystem;

/// The harness's own settings (algorithms add theirs through the registry).
inline std::vector<SettingSpec> harness_settings(const Registry& reg) {
  std::vector<std::string> algos = reg.algorithm_names();
  std::string def_algo = algos.empty() ? "" : algos.front();
  for (const auto& a : algos)
    if (a == "remappo") def_algo = a;
  return {
      make_spec("algo", Kind::kChoice, def_algo, "algorithm to train", algos),
      make_spec("k", Kind::kInt, std::int64_t{0}, "recursion levels K (0 = the algorithm's default: remappo 2, others 1)",
           {}, 0, 64),
      make_spec("env", Kind::kString, std::string("smax:3m"), "environment FAMILY:TASK, e.g. smax:3m"),
      make_spec("steps", Kind::kInt, std::int64_t{1'000'000}, "environment steps to train for (2e6 style accepted)", {}, 1,
           1e13),
      make_spec("seeds", Kind::kSeeds, SeedList{0}, "seeds, one run each: 0,1,2 or 0-9"),
      make_spec("num_envs", Kind::kInt, std::int64_t{64}, "environment copies stepped together", {}, 1, 65536),
      make_spec("eval_every", Kind::kInt, std::int64_t{0}, "evaluate every this many env steps (0 = 5% of --steps)", {}, 0,
           1e13),
      make_spec("eval_episodes", Kind::kInt, std::int64_t{32}, "greedy evaluation episodes per evaluation", {}, 1, 1e7),
      make_spec("checkpoint_every", Kind::kInt, std::int64_t{10}, "write a checkpoint every this many updates", {}, 1, 1e9),
      make_spec("threads", Kind::kInt, std::int64_t{1}, "worker threads (results do not depend on it)", {}, 1, 256),
      make_spec("out", Kind::kString, std::string("runs"), "output directory (one run directory per seed below it)"),
      make_spec("distribute", Kind::kChoice, std::string("auto"),
           "under mpirun: seeds (each rank trains its share of the runs), data (every run spread over all ranks: "
           "bit-identical to one process; the PPO, off-policy and value-based families, not happo or pola) or auto "
           "(data for one run, seeds for several)",
           {"auto", "seeds", "data"}),
      make_spec("progress", Kind::kChoice, std::string("auto"),
           "progress on stderr: auto (bar on a terminal, plain lines otherwise), bar, plain, none",
           {"auto", "bar", "plain", "none"}),
  };
}

/// Settings that do not change results (excluded from the resume fingerprint).
inline bool is_cosmetic(const std::string& key) {
  return key == "threads" || key == "progress" || key == "out" || key == "seeds" || key == "distribute";
}

/// Fills derived defaults and checks cross-setting rules (k range per algorithm, env spec).
inline void resolve(Settings& s, const Registry& reg) {
  const AlgorithmInfo& a = reg.algorithm(s.get_string("algo"));
  for (const auto& [key, value] : a.defaults)
    if (!s.is_set(key)) s.put(key, value);
  std::int64_t k = s.get_int("k");
  if (k == 0) k = a.default_k;
  if (k < a.min_k || k > a.max_k)
    remarl::detail::fail("remarl-train: 'k' = ", k, " is invalid for algorithm '", a.name, "'; expected K in [",
                         a.min_k, ", ", a.max_k, "]",
                         a.name == "mappo" ? " (MAPPO is K = 1; use --algo remappo for K >= 2)" : "");
  s.put("k", k);
  if (s.has("recurrent") && s.get_bool("recurrent") && !a.recurrent) {
    std::string supported;
    for (const auto& [n, info] : reg.algorithms())
      if (info.recurrent) supported += (supported.empty() ? "" : ", ") + n;
    remarl::detail::fail("remarl-train: 'recurrent' = true is not supported by algorithm '", a.name,
                         "'; a recurrent (GRU) actor is implemented for: ", supported.empty() ? "none" : supported,
                         " (docs/algorithms/remappo.md#recurrent). Drop --recurrent or choose one of those");
  }
  if (s.get_int("eval_every") == 0) s.put("eval_every", std::max<std::int64_t>(1, s.get_int("steps") / 20));
  const auto [family, task] = reg.parse_env(s.get_string("env"));
  (void)reg.factory(a.name, family);
}

/// Directory name of an algorithm configuration: "mappo", "remappo", "remappo-k3", "mappo-rnn" (--recurrent true), ...
inline std::string run_label(const Settings& s, const Registry& reg) {
  const AlgorithmInfo& a = reg.algorithm(s.get_string("algo"));
  std::string l = a.name;
  if (s.get_int("k") != a.default_k) l += "-k" + std::to_string(s.get_int("k"));
  if (s.has("recurrent") && s.get_bool("recurrent")) l += "-rnn";
  return l;
}

/// `<out>/<family>-<task>/<label>/seed-<seed>`.
inline fs::path run_directory(const Settings& s, const Registry& reg, std::uint64_t seed) {
  std::string env = s.get_string("env");
  std::replace(env.begin(), env.end(), ':', '-');
  return fs::path(s.get_string("out")) / env / run_label(s, reg) / ("seed-" + std::to_string(seed));
}

/// config.json: every resolved setting, the seed, the library version and the run label.
inline nlohmann::json run_config(const Settings& s, const Registry& reg, std::uint64_t seed) {
  nlohmann::json j = s.to_json();
  j["seed"] = seed;
  j["library_version"] = remarl::kVersion;
  j["run_label"] = run_label(s, reg);
  return j;
}

/// The settings that determine results, as one string (stored in checkpoints).
inline std::string fingerprint(const Settings& s, std::uint64_t seed) {
  nlohmann::json j = s.to_json();
  for (const auto& spec : s.specs())
    if (is_cosmetic(spec.key)) j.erase(spec.key);
  j["seed"] = seed;
  return j.dump();
}

/// Creates `dir` (and its checkpoints/ folder) or throws a remarl::Error naming it: called for
/// every seed's run directory before any training starts.
inline void create_run_directory(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir / "checkpoints", ec);
  REMARL_CHECK(!ec, "remarl-train: cannot create the run directory '", dir.string(), "' (", ec.message(),
               "); expected --out to name a directory that can be created and written");
}

/// Writes `dir`/config.json (atomically: a rename), which makes `dir` a run directory.
inline void write_run_config(const Settings& s, const Registry& reg, std::uint64_t seed, const fs::path& dir) {
  const fs::path tmp = dir / "config.json.tmp";
  std::ofstream(tmp) << run_config(s, reg, seed).dump(2) << "\n";
  fs::rename(tmp, dir / "config.json");
}

/// Trains (or resumes) one seed in `dir`. Returns 0 on success. With `comm` (data-parallel), the
/// run is spread over its ranks: rank 0 writes the run's files, every rank takes part.
inline int run_one(const Settings& s, const Registry& reg, std::uint64_t seed, const fs::path& dir, bool resume,
                   bool resume_previous = false, remarl::Communicator* comm = nullptr, bool write_config = true) {
  const auto [family, task] = reg.parse_env(s.get_string("env"));
  const SessionRequest req{s, task, seed, static_cast<int>(s.get_int("threads")), comm};
  auto session = reg.factory(s.get_string("algo"), family)(req);
  const bool primary = comm == nullptr || comm->rank() == 0;
  if (!resume && primary && write_config) {
    create_run_directory(dir);
    write_run_config(s, reg, seed, dir);
  }
  remarl::ExperimentOptions opt;
  opt.total_steps = s.get_int("steps");
  opt.eval_every = s.get_int("eval_every");
  opt.eval_episodes = s.get_int("eval_episodes");
  opt.checkpoint_every = s.get_int("checkpoint_every");
  opt.seed = seed;
  opt.run_dir = dir;
  opt.fingerprint = fingerprint(s, seed);
  opt.resume_previous = resume_previous;
  opt.primary = primary;
  if (comm != nullptr) comm->barrier();  // rank 0's config.json and directories exist
  remarl::Experiment ex(*session, opt);
  ProgressReporter progress(primary ? s.get_string("progress") : std::string("none"),
                            run_label(s, reg) + " seed " + std::to_string(seed));
  ex.on_progress([&](const remarl::ExperimentProgress& p) { progress(p); });
  if (ex.run(resume)) {
    if (progress.mode() != "none")
      std::fprintf(stderr, "remarl-train: %s is already complete\n", dir.string().c_str());
  } else if (progress.mode() != "none") {
    std::fprintf(stderr, "remarl-train: %s done: %s\n", dir.string().c_str(), (dir / "metrics.csv").string().c_str());
  }
  return 0;
}

/// Run directories under `dir` (itself if it holds config.json), sorted.
inline std::vector<fs::path> find_run_dirs(const fs::path& dir) {
  std::vector<fs::path> out;
  if (fs::exists(dir / "config.json")) return {dir};
  REMARL_CHECK(fs::is_directory(dir), "remarl-train: --resume '", dir.string(), "' is not a directory");
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename() == "config.json") out.push_back(e.path().parent_path());
  std::sort(out.begin(), out.end());
  REMARL_CHECK(!out.empty(), "remarl-train: --resume '", dir.string(),
               "' holds no run directory (no config.json found below it)");
  return out;
}

inline constexpr const char* kAbout =
    "remarl-train: train a (recursive) multi-agent learner, log its evaluations and checkpoints.\n"
    "Settings come from their defaults, then --config FILE (JSON), then flags.";

/// The CLI11 application: one option per setting (help shows its default and allowed values),
/// plus --config and --resume. `raw` receives each flag's text, `options` maps keys to options.
struct Cli {
  explicit Cli(const std::string& about) : app(about) {}
  CLI::App app;
  std::map<std::string, std::string> raw;
  std::vector<std::pair<std::string, CLI::Option*>> options;
  std::string config_file, resume_dir, play_dir, record_file, episodes_text = "100";
  bool resume_previous = false;
};

/// The resolved settings and the seed of the run in `d` (its config.json); the flags given on
/// the command line (only --threads and --progress with --play, and --distribute with --resume) override.
inline std::pair<Settings, std::uint64_t> load_run_settings(const fs::path& d, const Registry& reg, Cli& cli) {
  Settings s(reg.all_settings(harness_settings(reg)));
  const fs::path file = d / "config.json";
  std::ifstream in(file);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    remarl::detail::fail("remarl-train: '", file.string(), "' is not valid JSON: ", e.what());
  }
  REMARL_CHECK(j.contains("seed") && j["seed"].is_number_unsigned(), "remarl-train: '", file.string(),
               "' has no 'seed'");
  s.load_json(j, "'" + file.string() + "':", {"seed", "library_version", "run_label"});
  for (const auto& [key, o] : cli.options)
    if (o->count() > 0) s.set_text(key, cli.raw[key], "flag " + flag_name(key) + ":");
  resolve(s, reg);
  return {std::move(s), j["seed"].get<std::uint64_t>()};
}

/// The --help footer: every algorithm, its K range and the shared settings it defaults otherwise.
inline std::string algorithms_footer(const Registry& reg) {
  std::string f = "Algorithms (--algo):\n";
  for (const auto& [name, a] : reg.algorithms()) {
    f += "  " + name + ": " + a.description + " (K " + std::to_string(a.min_k) +
         (a.max_k > a.min_k ? "-" + std::to_string(a.max_k) : std::string()) + ", default " +
         std::to_string(a.default_k) + ")";
    if (!a.defaults.empty()) {
      f += "; its defaults:";
      for (const auto& [key, value] : a.defaults) f += " " + flag_name(key) + " " + value_text(value);
    }
    f += "\n";
  }
  return f;
}

inline void build_cli(Cli& cli, const Settings& settings, const Registry& reg) {
  auto& app = cli.app;
  app.footer(algorithms_footer(reg));
  auto& raw = cli.raw;
  auto& options = cli.options;
  app.get_formatter()->column_width(34);
  for (const auto& spec : settings.specs()) {
    std::string help = spec.help + " [" + allowed_text(spec) + "]";
    if (spec.group != "harness") help += " (" + spec.group + ")";
    auto* o = app.add_option(flag_name(spec.key), raw[spec.key], help)->default_str(value_text(spec.default_value));
    o->type_name(type_name(spec.kind));
    o->group(spec.group == "harness" ? "Settings" : "Algorithm settings");
    options.emplace_back(spec.key, o);
  }
  app.add_option("--config", cli.config_file, "JSON file holding any of the settings below (flags override it)")
      ->type_name("FILE");
  app.add_option("--resume", cli.resume_dir,
                 "continue the killed run(s) in DIR (a run directory or a parent of run directories); "
                 "settings come from DIR's config.json, only --threads, --progress and --distribute may be given too")
      ->type_name("DIR");
  app.add_option("--play", cli.play_dir,
                 "load the latest checkpoint of the run directory DIR and play greedy episodes: prints one JSON "
                 "object with the win rate and mean return and their standard errors (see --episodes, --record)")
      ->type_name("DIR");
  app.add_option("--episodes", cli.episodes_text, "with --play: greedy episodes to score")
      ->default_str("100")
      ->type_name("N");
  app.add_option("--record", cli.record_file,
                 "with --play: also record one greedy episode to FILE (JSON Lines, read by tools/render_smax.py or tools/render_mujoco.py)")
      ->type_name("FILE");
  app.add_flag("--resume-previous", cli.resume_previous,
               "with --resume: continue from each run's previous checkpoint (checkpoints/previous.ckpt) instead "
               "of the latest, e.g. when the latest fails its checksum");
}


/// A run's session rebuilt from its config.json with its latest checkpoint loaded (--play, and
/// remarl.load_policy in Python), and what the checkpoint holds.
struct TrainedSession {
  Settings settings;
  std::uint64_t seed = 0;
  std::unique_ptr<remarl::TrainingSession> session;
  remarl::CheckpointReader checkpoint;
};
inline TrainedSession load_trained_session(const fs::path& dir, const Registry& reg, Cli& cli,
                                           const std::string& who = "remarl-train: --play") {
  auto [s, seed] = load_run_settings(dir, reg, cli);
  const auto [family, task] = reg.parse_env(s.get_string("env"));
  auto session = reg.factory(s.get_string("algo"), family)(
      SessionRequest{s, task, seed, static_cast<int>(s.get_int("threads"))});
  const fs::path ckpt = remarl::Experiment::checkpoint_path(dir);
  REMARL_CHECK(fs::exists(ckpt), who, " '", dir.string(), "' has no checkpoint at '", ckpt.string(), "' yet");
  auto r = remarl::CheckpointReader::read_file(ckpt);
  REMARL_CHECK(r.get_string("experiment/fingerprint") == fingerprint(s, seed), "remarl-train: checkpoint '",
               ckpt.string(), "' was written with other settings than '", (dir / "config.json").string(), "'");
  session->load(r, "session/");
  return {std::move(s), seed, std::move(session), std::move(r)};
}

/// `--play DIR`: rebuilds the run's session from its config.json, loads its latest checkpoint
/// (the learner through remarl::load_learner) and scores `episodes` greedy episodes on fresh env
/// copies seeded from the run seed (the same every call, never a training or evaluation stream).
inline int play(const fs::path& dir, const Registry& reg, Cli& cli) {
  REMARL_CHECK(fs::exists(dir / "config.json"), "remarl-train: --play '", dir.string(),
               "' is not a run directory (no config.json); expected e.g. runs/smax-3m/remappo/seed-0");
  const std::string& text = cli.episodes_text;
  std::int64_t episodes = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), episodes);
  REMARL_CHECK(ec == std::errc() && ptr == text.data() + text.size() && episodes >= 1 && episodes <= 10'000'000,
               "remarl-train: --episodes = \"", text, "\" is invalid; expected a whole number in [1, 10000000]");
  const auto [s, seed, session, r] = load_trained_session(dir, reg, cli);
  const std::uint64_t play_seed = remarl::Rng::stream(seed, 0x9A7ULL)();
  const remarl::EvalReport e = session->evaluate(episodes, play_seed);
  nlohmann::json j{{"run", dir.string()},
                   {"updates", r.get<std::int64_t>("experiment/updates")},
                   {"env_steps", r.get<std::int64_t>("experiment/env_steps")},
                   {"episodes", e.episodes},
                   {"win_rate", e.win_rate},
                   {"win_rate_sem", std::isnan(e.win_rate_sem) ? nlohmann::json() : nlohmann::json(e.win_rate_sem)},
                   {"draw_rate", e.draw_rate},
                   {"mean_return", e.mean_return},
                   {"mean_return_sem", std::isnan(e.return_sem) ? nlohmann::json() : nlohmann::json(e.return_sem)}};
  std::printf("%s\n", j.dump().c_str());
  if (!cli.record_file.empty()) {
    session->record_episode(cli.record_file, play_seed);
    std::fprintf(stderr, "remarl-train: recorded one greedy episode to %s\n", cli.record_file.c_str());
  }
  return 0;
}

/// The --help text.
inline std::string help_text(const Registry& reg) {
  Settings settings(reg.all_settings(harness_settings(reg)));
  Cli cli(kAbout);
  build_cli(cli, settings, reg);
  return cli.app.help();
}

/// How the runs of one command are spread over the ranks of `world` (docs/distributed.md):
/// one run over all of them (data), or run i on rank i mod P (seeds).
struct Distribution {
  remarl::Communicator* world = nullptr;
  bool data = false;
  [[nodiscard]] int ranks() const { return world == nullptr ? 1 : world->size(); }
  [[nodiscard]] int rank() const { return world == nullptr ? 0 : world->rank(); }
  /// Whether this rank trains run `i` of a sweep.
  [[nodiscard]] bool mine(std::size_t i) const { return data || static_cast<int>(i % static_cast<std::size_t>(ranks())) == rank(); }
  /// The communicator a run gets (data-parallel) or nullptr (one process per run).
  [[nodiscard]] remarl::Communicator* run_comm() const { return data ? world : nullptr; }
};

/// The distribution for `runs` runs of algorithm `algo` with --distribute `mode`.
inline Distribution distribution(remarl::Communicator* world, const std::string& mode, std::size_t runs,
                                 const AlgorithmInfo& algo) {
  Distribution d{world, false};
  if (d.ranks() == 1) return d;
  d.data = mode == "data" || (mode == "auto" && runs == 1);
  if (d.data)
    REMARL_CHECK(algo.data_parallel, "remarl-train: --algo ", algo.name, " cannot spread one run over ", d.ranks(),
                 " ranks (data-parallel training is implemented for the PPO family: mappo, remappo, ippo; the "
                 "off-policy family: maddpg, remaddpg, facmac, refacmac; and the value-based family: iql, vdn, qmix; "
                 "see docs/distributed.md); give several --seeds and --distribute seeds to spread the runs instead");
  return d;
}

/// The whole command line. Returns the process exit code (0 ok, 2 bad settings or files).
/// `world` is the processes this command runs on (remarl-train's main passes MPI's under
/// mpirun; nullptr is one process).
inline int run_cli(int argc, const char* const* argv, const Registry& reg, remarl::Communicator* world = nullptr) {
  Settings settings(reg.all_settings(harness_settings(reg)));
  Cli cli(kAbout);
  build_cli(cli, settings, reg);
  auto& app = cli.app;
  auto& raw = cli.raw;
  auto& options = cli.options;
  auto& config_file = cli.config_file;
  auto& resume_dir = cli.resume_dir;
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  const int ranks = world == nullptr ? 1 : world->size();
  try {
    if (!cli.play_dir.empty()) {
      REMARL_CHECK(ranks == 1, "remarl-train: --play runs in one process, not under mpirun with ", ranks, " ranks");
      for (const auto& [key, o] : options)
        if (o->count() > 0 && key != "threads" && key != "progress")
          remarl::detail::fail("remarl-train: ", flag_name(key),
                               " cannot be combined with --play: the run's settings come from its config.json");
      REMARL_CHECK(config_file.empty() && resume_dir.empty() && !cli.resume_previous,
                   "remarl-train: --play cannot be combined with --config, --resume or --resume-previous");
      return play(cli.play_dir, reg, cli);
    }
    REMARL_CHECK(cli.record_file.empty() && cli.episodes_text == "100",
                 "remarl-train: --episodes and --record need --play DIR");
    if (!resume_dir.empty()) {
      for (const auto& [key, o] : options)
        if (o->count() > 0 && key != "threads" && key != "progress" && key != "distribute")
          remarl::detail::fail("remarl-train: ", flag_name(key),
                               " cannot be combined with --resume: a resumed run keeps the settings in its "
                               "config.json (only --threads, --progress and --distribute may be given)");
      REMARL_CHECK(config_file.empty(), "remarl-train: --config cannot be combined with --resume");
      const auto dirs = find_run_dirs(resume_dir);
      struct Job {
        Settings s;
        std::uint64_t seed;
        fs::path dir;
      };
      std::vector<Job> jobs;
      for (const auto& d : dirs) {  // validate every run before resuming any
        auto [s, seed] = load_run_settings(d, reg, cli);
        jobs.push_back({std::move(s), seed, d});
      }
      const Distribution d = distribution(world, jobs.front().s.get_string("distribute"), jobs.size(),
                                          reg.algorithm(jobs.front().s.get_string("algo")));
      // A sweep's run that never reached its first checkpoint (its rank was busy with an earlier
      // run when the sweep was killed) starts from scratch in its directory.
      for (std::size_t i = 0; i < jobs.size(); ++i)
        if (d.mine(i)) {
          const bool started = cli.resume_previous || fs::exists(remarl::Experiment::checkpoint_path(jobs[i].dir));
          run_one(jobs[i].s, reg, jobs[i].seed, jobs[i].dir, started, cli.resume_previous, d.run_comm());
        }
      if (world != nullptr) world->barrier();
      return 0;
    }
    REMARL_CHECK(!cli.resume_previous, "remarl-train: --resume-previous needs --resume DIR");
    if (!config_file.empty()) settings.load_json_file(config_file);
    for (const auto& [key, o] : options)
      if (o->count() > 0) settings.set_text(key, raw[key], "flag " + flag_name(key) + ":");
    resolve(settings, reg);
    const auto& seeds = settings.get_seeds("seeds");
    const Distribution d =
        distribution(world, settings.get_string("distribute"), seeds.size(), reg.algorithm(settings.get_string("algo")));
    for (auto seed : seeds) {
      const fs::path dir = run_directory(settings, reg, seed);
      std::error_code ec;
      REMARL_CHECK(!fs::exists(dir / "config.json", ec), "remarl-train: run directory '", dir.string(),
                   "' already holds a run; continue it with --resume ", dir.string(),
                   " or choose another --out");
    }
    if (world != nullptr) world->barrier();  // every rank checked before any writes a config.json
    if (d.rank() == 0)  // every run directory and config.json before any work: --resume finds them all
      for (auto seed : seeds) {
        create_run_directory(run_directory(settings, reg, seed));
        write_run_config(settings, reg, seed, run_directory(settings, reg, seed));
      }
    if (world != nullptr) world->barrier();
    for (std::size_t i = 0; i < seeds.size(); ++i)
      if (d.mine(i)) run_one(settings, reg, seeds[i], run_directory(settings, reg, seeds[i]), false, false, d.run_comm(), false);
    if (world != nullptr) world->barrier();
    return 0;
  } catch (const remarl::Error& e) {
    if (ranks > 1) std::fprintf(stderr, "remarl-train (rank %d of %d): %s\n", world->rank(), ranks, e.what());
    else std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const fs::filesystem_error& e) {  // a file-system failure the checks above did not foresee
    if (ranks > 1) std::fprintf(stderr, "remarl-train (rank %d of %d): %s\n", world->rank(), ranks, e.what());
    else std::fprintf(stderr, "remarl-train: %s\n", e.what());
    return 2;
  }
}

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_HARNESS_HPP
