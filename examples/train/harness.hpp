// remarl-train: command line, settings resolution, run directories and the per-seed loop.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_HARNESS_HPP
#define REMARL_EXAMPLES_TRAIN_HARNESS_HPP

#include <CLI/CLI.hpp>
#include <fcntl.h>
#include <nlohmann/json.hpp>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <new>
#include <optional>
#include <set>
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

/// The settings in which a checkpoint's fingerprint (`stored`) differs from this run's (`ours`),
/// as "key: <checkpoint's> vs <this run's>; ...", or "" when they are not both JSON objects.
inline std::string fingerprint_diff(const std::string& stored, const std::string& ours) {
  nlohmann::json a, b;
  try {
    a = nlohmann::json::parse(stored);
    b = nlohmann::json::parse(ours);
  } catch (const nlohmann::json::exception&) {
    return "";
  }
  if (!a.is_object() || !b.is_object()) return "";
  std::set<std::string> keys;
  for (const auto& [k, v] : a.items()) keys.insert(k);
  for (const auto& [k, v] : b.items()) keys.insert(k);
  std::string out;
  for (const auto& k : keys) {
    const std::string x = a.contains(k) ? a[k].dump() : "(absent)", y = b.contains(k) ? b[k].dump() : "(absent)";
    if (x != y) out += (out.empty() ? "" : "; ") + k + ": " + x + " in the checkpoint vs " + y + " in config.json";
  }
  return out.empty() ? "" : "settings that differ: " + out;
}

/// Whether `dir` holds a run that started training: a checkpoint or a metrics.csv (anything at
/// those paths, even a broken link). A directory with only config.json is an aborted start
/// (e.g. a configuration refused before its first update): a new run may replace it and
/// `--resume` starts it from 0.
inline bool run_started(const fs::path& dir) {
  std::error_code ec;
  for (const fs::path& p : {remarl::Experiment::checkpoint_path(dir), remarl::Experiment::previous_checkpoint_path(dir),
                            dir / "metrics.csv"})
    if (fs::symlink_status(p, ec).type() != fs::file_type::not_found) return true;
  return false;
}

/// An exclusive lock (flock) on a run directory, held while one process trains it, so that a
/// second remarl-train on the same directory is refused rather than interleaving its writes.
class RunLock {
 public:
  explicit RunLock(const fs::path& dir) {
    fd_ = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    REMARL_CHECK(fd_ >= 0, "remarl-train: cannot open the run directory '", dir.string(), "': ", std::strerror(errno));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      ::close(fd_);
      REMARL_CHECK(err != EWOULDBLOCK, "remarl-train: run directory '", dir.string(),
                   "' is in use by another remarl-train process (it holds the directory's lock); wait for it to "
                   "finish or stop it (Ctrl-C) before resuming");
      remarl::detail::fail("remarl-train: cannot lock the run directory '", dir.string(), "': ", std::strerror(err));
    }
  }
  RunLock(const RunLock&) = delete;
  RunLock& operator=(const RunLock&) = delete;
  ~RunLock() { ::close(fd_); }

 private:
  int fd_ = -1;
};

/// SIGINT and SIGTERM ask the running Experiment to stop after its current update with a
/// checkpoint (remarl::request_stop); a second signal ends the process at once (the handler is
/// reset). SIGXFSZ is ignored, so a write beyond a file-size limit fails with EFBIG and becomes
/// an error naming the file. Installed by remarl-train's main for one-process runs only (the
/// ranks of a data-parallel run could see a signal at different updates).
extern "C" inline void remarl_train_on_stop_signal(int sig) { remarl::request_stop(sig); }
inline void install_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = remarl_train_on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND;  // not SA_RESTART: a blocking read returns EINTR and is retried
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
  std::signal(SIGXFSZ, SIG_IGN);
}

/// The exit code of a run stopped by signal `sig`: 128 + sig (130 for SIGINT, 143 for SIGTERM),
/// what a shell reports for a process the signal ended, so scripts (scripts/study.sh, sweeps)
/// see the run as interrupted, not finished, although it exits cleanly with a checkpoint.
inline int stopped_exit_code(int sig) { return sig > 0 ? 128 + sig : 130; }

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

/// The Experiment's options of one seed's run in `dir` from its settings.
inline remarl::ExperimentOptions experiment_options(const Settings& s, std::uint64_t seed, const fs::path& dir) {
  remarl::ExperimentOptions opt;
  opt.total_steps = s.get_int("steps");
  opt.eval_every = s.get_int("eval_every");
  opt.eval_episodes = s.get_int("eval_episodes");
  opt.checkpoint_every = s.get_int("checkpoint_every");
  opt.seed = seed;
  opt.run_dir = dir;
  opt.fingerprint = fingerprint(s, seed);
  return opt;
}

/// Trains (or resumes) one seed in `dir`. Returns 0 on success, stopped_exit_code(signal) when
/// a stop request (SIGINT, SIGTERM) ended it early with a checkpoint. With `comm`
/// (data-parallel), the run is spread over its ranks: rank 0 writes the run's files, every rank
/// takes part.
inline int run_one(const Settings& s, const Registry& reg, std::uint64_t seed, const fs::path& dir, bool resume,
                   bool resume_previous = false, remarl::Communicator* comm = nullptr, bool write_config = true) {
  const auto [family, task] = reg.parse_env(s.get_string("env"));
  const bool primary = comm == nullptr || comm->rank() == 0;
  if (!resume && primary && write_config) {
    create_run_directory(dir);
    write_run_config(s, reg, seed, dir);
  }
  std::optional<RunLock> lock;
  if (primary) lock.emplace(dir);
  const SessionRequest req{s, task, seed, static_cast<int>(s.get_int("threads")), comm};
  auto session = reg.factory(s.get_string("algo"), family)(req);
  remarl::ExperimentOptions opt = experiment_options(s, seed, dir);
  opt.resume_previous = resume_previous;
  opt.primary = primary;
  opt.fingerprint_diff = fingerprint_diff;
  if (comm != nullptr) comm->barrier();  // rank 0's config.json and directories exist
  remarl::Experiment ex(*session, opt);
  bool wins = true;
  for (const auto& [name, f] : reg.families())
    if (name == family) wins = f.wins;
  ProgressReporter progress(primary ? s.get_string("progress") : std::string("none"),
                            run_label(s, reg) + " seed " + std::to_string(seed), stderr, wins);
  ex.on_progress([&](const remarl::ExperimentProgress& p) {
    if (p.resumed && primary && ex.resumed_from_previous() && !resume_previous)
      std::fprintf(stderr, "remarl-train: %s has no %s (a kill between the renames of a checkpoint write, or a "
                   "deleted file): resuming from %s (%lld updates)\n", dir.string().c_str(),
                   remarl::Experiment::checkpoint_path(dir).string().c_str(), ex.resumed_from().string().c_str(),
                   static_cast<long long>(p.updates));
    progress(p);
  });
  if (ex.run(resume)) {
    if (progress.mode() != "none")
      std::fprintf(stderr, "remarl-train: %s is already complete\n", dir.string().c_str());
  } else if (ex.stopped()) {
    const int sig = remarl::stop_requested();
    if (primary)
      std::fprintf(stderr, "remarl-train: stopped by %s after %lld updates (%lld env steps); checkpoint written to "
                   "%s. Continue with: remarl-train --resume %s\n",
                   sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "a stop request",
                   static_cast<long long>(ex.updates()), static_cast<long long>(ex.env_steps()),
                   remarl::Experiment::checkpoint_path(dir).string().c_str(), dir.string().c_str());
    return stopped_exit_code(sig);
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
  const nlohmann::json j = read_json_file(file, "run config");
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
  // The bound a resume of this run applies (the session is as built: nothing loaded yet).
  const remarl::CheckpointBound bound = remarl::Experiment(*session, experiment_options(s, seed, dir)).checkpoint_bound();
  auto r = remarl::CheckpointReader::read_file(ckpt, bound.bytes, bound.source);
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
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11's own exit codes (105-115) would tell a script nothing more than "bad command line".
    std::fprintf(stderr, "remarl-train: %s; see remarl-train --help\n", e.what());
    return 2;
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
      // A sweep's run that never started (its rank was busy with an earlier run when the sweep
      // was killed: config.json only, run_started) starts from scratch in its directory, and
      // says so. A run that started but has no checkpoint left is an error (Experiment).
      for (std::size_t i = 0; i < jobs.size(); ++i)
        if (d.mine(i)) {
          const bool started = cli.resume_previous || run_started(jobs[i].dir);
          if (!started && d.rank() == 0)
            std::fprintf(stderr, "remarl-train: %s never started (config.json only, no checkpoint or metrics.csv): "
                         "starting it from 0\n", jobs[i].dir.string().c_str());
          const int rc = run_one(jobs[i].s, reg, jobs[i].seed, jobs[i].dir, started, cli.resume_previous, d.run_comm());
          if (rc != 0) return rc;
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
      REMARL_CHECK(!run_started(dir), "remarl-train: run directory '", dir.string(),
                   "' already holds a run; continue it with --resume ", dir.string(),
                   " or choose another --out");
      std::error_code ec;
      if (fs::exists(dir / "config.json", ec) && d.rank() == 0)
        std::fprintf(stderr, "remarl-train: %s holds only the config.json of a start that never trained: "
                     "replacing it\n", dir.string().c_str());
    }
    if (world != nullptr) world->barrier();  // every rank checked before any writes a config.json
    if (d.rank() == 0)  // every run directory and config.json before any work: --resume finds them all
      for (auto seed : seeds) {
        create_run_directory(run_directory(settings, reg, seed));
        write_run_config(settings, reg, seed, run_directory(settings, reg, seed));
      }
    if (world != nullptr) world->barrier();
    for (std::size_t i = 0; i < seeds.size(); ++i)
      if (d.mine(i)) {
        const int rc = run_one(settings, reg, seeds[i], run_directory(settings, reg, seeds[i]), false, false,
                               d.run_comm(), false);
        if (rc != 0) return rc;
      }
    if (world != nullptr) world->barrier();
    return 0;
  } catch (const remarl::Error& e) {
    // The library's messages start with their component ("remarl::Experiment: ..."): prefixed too.
    const bool own = std::strncmp(e.what(), "remarl-train", 12) == 0;
    if (ranks > 1) std::fprintf(stderr, "remarl-train (rank %d of %d): %s\n", world->rank(), ranks, e.what());
    else std::fprintf(stderr, "%s%s\n", own ? "" : "remarl-train: ", e.what());
    return 2;
  } catch (const fs::filesystem_error& e) {  // a file-system failure the checks above did not foresee
    if (ranks > 1) std::fprintf(stderr, "remarl-train (rank %d of %d): %s\n", world->rank(), ranks, e.what());
    else std::fprintf(stderr, "remarl-train: %s\n", e.what());
    return 2;
  } catch (const std::bad_alloc&) {  // an allocation the memory estimates did not foresee
    std::fprintf(stderr, "remarl-train: out of memory (std::bad_alloc); reduce the buffer, rollout or batch sizes "
                 "or --num-envs\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "remarl-train: %s\n", e.what());
    return 2;
  }
}

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_HARNESS_HPP
