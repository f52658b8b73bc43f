// Checkpoints as untrusted input (issue 32): hostile contents behind a valid checksum, files
// that are not regular, the fallback to previous.ckpt, stop requests and the run lock. Each
// hostile checkpoint is crafted here with CheckpointWriter (so its checksum is valid) by
// rewriting one entry of a real one.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <climits>
#include <cstring>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>

#include "../examples/train/harness.hpp"
#include "../examples/train/toy_session.hpp"
#include "remarl/buffers/episode_buffer.hpp"
#include "remarl/buffers/replay_buffer.hpp"
#include "remarl/train/checkpoint.hpp"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

namespace checkpoint_contents_test {

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("remarl_contents_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Copies every entry of `r` into a new writer, except those `replace` writes itself (it
// returns true for them): a checkpoint with the same layout and a valid checksum.
using Replace = std::function<bool(const std::string& key, remarl::CheckpointWriter& w)>;
remarl::CheckpointWriter rewrite(const remarl::CheckpointReader& r, const Replace& replace) {
  remarl::CheckpointWriter w;
  for (const std::string& k : r.keys()) {
    if (replace(k, w)) continue;
    switch (r.entry(k).type) {
      case remarl::CheckpointType::kString: w.put_string(k, r.get_string(k)); break;
#define REMARL_COPY(T, type)                          \
  case remarl::CheckpointType::type: {                \
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> m; \
    r.get(k, m);                                      \
    w.put(k, m);                                      \
    break;                                            \
  }
      REMARL_COPY(std::int64_t, kInt64)
      REMARL_COPY(std::uint64_t, kUint64)
      REMARL_COPY(float, kFloat32)
      REMARL_COPY(double, kFloat64)
      REMARL_COPY(std::uint8_t, kUint8)
      REMARL_COPY(std::int32_t, kInt32)
#undef REMARL_COPY
    }
  }
  return w;
}
// Replaces scalar `key` by `value`.
template <class T>
remarl::CheckpointReader with(const remarl::CheckpointReader& r, const std::string& key, T value) {
  bool seen = false;
  const auto w = rewrite(r, [&](const std::string& k, remarl::CheckpointWriter& out) {
    if (k != key) return false;
    out.put(k, value);
    seen = true;
    return true;
  });
  REQUIRE(seen);
  return remarl::CheckpointReader(w.bytes(), "crafted");
}
// Sets element `i` of the array `key` (type T) to `value`.
template <class T>
remarl::CheckpointReader with_element(const remarl::CheckpointReader& r, const std::string& key, Eigen::Index i,
                                      T value) {
  const auto w = rewrite(r, [&](const std::string& k, remarl::CheckpointWriter& out) {
    if (k != key) return false;
    Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic> m;
    r.get(k, m);
    m.data()[i] = value;
    out.put(k, m);
    return true;
  });
  return remarl::CheckpointReader(w.bytes(), "crafted");
}

// ---- buffers ------------------------------------------------------------------------------

constexpr remarl::Index kE = 2, kN = 2, kD = 3, kS = 2, kA = 4, kT = 3;

remarl::EpisodeBuffer filled_episode_buffer() {
  remarl::EpisodeBuffer b({.capacity = 3, .max_steps = kT, .num_envs = kE, .num_agents = kN, .obs_dim = kD,
                           .state_dim = kS, .n_actions = kA});
  const remarl::Matrix obs = remarl::Matrix::Constant(kD, kE * kN, 0.5f), st = remarl::Matrix::Constant(kS, kE, 1.f);
  const remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(kA, kE * kN);
  remarl::VectorI act(kE * kN);
  act << 0, 1, 2, 3;
  const remarl::Vector rw = remarl::Vector::Constant(kE, 1.f);
  remarl::Flags no = remarl::Flags::Zero(kE), yes = remarl::Flags::Ones(kE);
  for (int g = 0; g < 4; ++g) b.add_step(obs, masks, st, act, rw, g % 2 ? yes : no, no, obs, st, masks);
  return b;
}

TEST_CASE("EpisodeBuffer::load rejects out-of-range actions, NaN rewards and inconsistent counters",
          "[unit][train][checkpoint]") {
  remarl::CheckpointWriter w;
  filled_episode_buffer().save(w, "b/");
  const remarl::CheckpointReader good(w.bytes(), "good");
  remarl::EpisodeBuffer b = filled_episode_buffer();
  REQUIRE_NOTHROW(b.load(good, "b/"));
  // The QMIX segfault: an action index of INT_MAX or -1; n_actions read one past the Q row.
  for (const int a : {INT_MAX, -1, static_cast<int>(kA)})
    REQUIRE_THROWS_WITH(b.load(with_element<std::int32_t>(good, "b/actions", 5, a), "b/"),
                        Contains("entry 'b/actions' element 5 is " + std::to_string(a)) && Contains("0..3"));
  REQUIRE_THROWS_WITH(b.load(with_element<float>(good, "b/rewards", 2, std::nanf("")), "b/"),
                      Contains("entry 'b/rewards' element 2 is nan"));
  REQUIRE_THROWS_WITH(b.load(with_element<float>(good, "b/observations", 0, INFINITY), "b/"),
                      Contains("'b/observations' element 0 is inf"));
  REQUIRE_THROWS_WITH(b.load(with_element<std::uint8_t>(good, "b/filled", 0, 0), "b/"),
                      Contains("entry 'b/filled' element 0 is 0, expected 1"));
  REQUIRE_THROWS_WITH(b.load(with<std::int64_t>(good, "b/added", -4), "b/"), Contains("added -4"));
  REQUIRE_THROWS_WITH(b.load(with<std::int64_t>(good, "b/added", 9), "b/"), Contains("cursor = added mod capacity"));
  // A failed load leaves the buffer as it was.
  CHECK(b.size() == 3);
}

TEST_CASE("ReplayBuffer::load rejects out-of-range discrete actions, bad flags and NaN values",
          "[unit][train][checkpoint]") {
  const remarl::ReplaySpec spec{.capacity = 8, .num_envs = 1, .num_agents = 2, .obs_dim = 2, .state_dim = 1,
                                .n_actions = 5, .action_dim = 0};
  remarl::ReplayBuffer a(spec);
  const remarl::Matrix obs = remarl::Matrix::Ones(2, 2), st = remarl::Matrix::Ones(1, 1);
  const remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(5, 2);
  remarl::VectorI act(2);
  act << 4, 0;
  const remarl::Vector rw = remarl::Vector::Ones(1);
  const remarl::Flags no = remarl::Flags::Zero(1);
  for (int t = 0; t < 3; ++t) a.add(obs, st, act, masks, rw, no, no, obs, st, masks);
  remarl::CheckpointWriter w;
  a.save(w, "r/");
  const remarl::CheckpointReader good(w.bytes(), "good");
  remarl::ReplayBuffer b(spec);
  REQUIRE_NOTHROW(b.load(good, "r/"));
  // The FACMAC-on-SMAX segfault.
  for (const int v : {INT_MAX, -1, 5})
    REQUIRE_THROWS_WITH(b.load(with_element<std::int32_t>(good, "r/actions", 3, v), "r/"),
                        Contains("entry 'r/actions' element 3 is " + std::to_string(v)) && Contains("0..4"));
  REQUIRE_THROWS_WITH(b.load(with_element<std::uint8_t>(good, "r/terminated", 1, 7), "r/"),
                      Contains("'r/terminated' element 1 is 7"));
  REQUIRE_THROWS_WITH(b.load(with_element<float>(good, "r/next_states", 0, std::nanf("")), "r/"),
                      Contains("'r/next_states' element 0 is nan"));
  REQUIRE_THROWS_WITH(b.load(with<std::int64_t>(good, "r/cursor", 1), "r/"), Contains("cursor 1"));
}

// The checkpoint bound's growth terms (issue 32 item 1): a buffer saved at full capacity holds
// capacity x bytes_per_* more bytes than the same buffer saved empty (its entries' framing is
// written either way), and bytes_per_* is the hand count of every stored value.
TEST_CASE("buffers at full capacity outgrow their empty checkpoint by capacity x bytes_per_*",
          "[unit][train][checkpoint]") {
  const auto saved = [](const auto& buffer) {
    remarl::CheckpointWriter w;
    buffer.save(w, "b/");
    return w.file_size();
  };
  // Episodes (kT = 3 steps, kN = 2 agents, kD = 3, kS = 2, kA = 4): (T+1) N D + (T+1) S + T
  // float32, (T+1) N A uint8 masks, T N int32 actions, 2 T uint8 flags, one int32 length.
  const remarl::EpisodeBuffer full = filled_episode_buffer();
  REQUIRE(full.size() == full.spec().capacity);
  const remarl::Index episode = 4 * (4 * kN * kD + 4 * kS + kT) + 4 * kN * kA + 4 * kT * kN + 2 * kT + 4;
  CHECK(full.spec().bytes_per_episode() == episode);
  CHECK(saved(full) - saved(remarl::EpisodeBuffer(full.spec())) ==
        static_cast<std::uint64_t>(full.spec().capacity * episode));
  // Transitions (N = 2, obs 2, state 1, 5 actions): o, o', s, s', the reward as float32, N int32
  // actions, 2 N x 5 uint8 masks, two uint8 flags.
  const remarl::ReplaySpec spec{.capacity = 4, .num_envs = 1, .num_agents = 2, .obs_dim = 2, .state_dim = 1,
                                .n_actions = 5, .action_dim = 0};
  remarl::ReplayBuffer replay(spec);
  const remarl::Matrix obs = remarl::Matrix::Ones(2, 2), st = remarl::Matrix::Ones(1, 1);
  const remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(5, 2);
  const remarl::VectorI act = remarl::VectorI::Zero(2);
  const remarl::Vector rw = remarl::Vector::Ones(1);
  const remarl::Flags no = remarl::Flags::Zero(1);
  for (int t = 0; t < 6; ++t) replay.add(obs, st, act, masks, rw, no, no, obs, st, masks);
  REQUIRE(replay.size() == spec.capacity);
  const remarl::Index transition = 4 * (2 * 2 * 2 + 2 * 1 + 1) + 2 * 4 + 2 * 2 * 5 + 2;
  CHECK(spec.bytes_per_transition() == transition);
  CHECK(saved(replay) - saved(remarl::ReplayBuffer(spec)) == static_cast<std::uint64_t>(spec.capacity * transition));
}

// ---- the reader -----------------------------------------------------------------------------

TEST_CASE("a checkpoint is read only from a regular file within its size bound", "[unit][train][checkpoint]") {
  const fs::path d = scratch("reader");
  remarl::CheckpointWriter w;
  w.put("x", std::int64_t{1});
  w.write_file(d / "good.ckpt");
  REQUIRE(remarl::CheckpointReader::read_file(d / "good.ckpt").get<std::int64_t>("x") == 1);
  // A FIFO would block an ordinary open forever (nobody writes it).
  REQUIRE(::mkfifo((d / "fifo.ckpt").c_str(), 0600) == 0);
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(d / "fifo.ckpt"), Contains("is not a regular file (a FIFO)"));
  // A symbolic link to /dev/zero would be read until memory runs out.
  fs::create_symlink("/dev/zero", d / "zero.ckpt");
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(d / "zero.ckpt"), Contains("(a device)"));
  fs::create_directory(d / "dir.ckpt");
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(d / "dir.ckpt"), Contains("(a directory)"));
  // A symbolic link to a regular file is followed.
  fs::create_symlink(d / "good.ckpt", d / "link.ckpt");
  CHECK(remarl::CheckpointReader::read_file(d / "link.ckpt").get<std::int64_t>("x") == 1);
  const auto size = fs::file_size(d / "good.ckpt");
  REQUIRE_THROWS_WITH(remarl::CheckpointReader::read_file(d / "good.ckpt", size - 1),
                      Contains("is " + std::to_string(size) + " bytes, more than the " + std::to_string(size - 1)));
  CHECK_NOTHROW(remarl::CheckpointReader::read_file(d / "good.ckpt", size));
  fs::remove_all(d);
}

TEST_CASE("an all-zero RNG state in a checkpoint is rejected naming the entry", "[unit][train][checkpoint]") {
  remarl::Rng zero;
  zero.set_state({0, 0, 0, 0}, 7);
  remarl::CheckpointWriter w;
  w.put("runner/sample_rng", zero);
  const remarl::CheckpointReader r(w.bytes(), "crafted");
  REQUIRE_THROWS_WITH(r.get_rng("runner/sample_rng"), Contains("entry 'runner/sample_rng' is an all-zero RNG state"));
}

TEST_CASE("a stored flag must be 0 or 1 and agree with the run's setting", "[unit][train][checkpoint]") {
  remarl::CheckpointWriter w;
  w.put("r/with_buffer", std::int64_t{2});
  w.put("q/with_buffer", std::int64_t{0});
  const remarl::CheckpointReader r(w.bytes(), "crafted");
  REQUIRE_THROWS_WITH(remarl::read_entry_flag(r, "r/with_buffer", "test"), Contains("'r/with_buffer' is 2, expected 0..1"));
  CHECK_FALSE(remarl::read_entry_flag(r, "q/with_buffer", "test"));
  REQUIRE_THROWS_WITH(remarl::read_entry_flag(r, "q/with_buffer", "test", true),
                      Contains("'q/with_buffer' is 0 but this run's settings say 1"));
}

// ---- the Experiment (toy session through the harness) --------------------------------------

struct ToyRun {
  fs::path root, run;
  remarl_train::Settings settings;
};

int cli(std::vector<std::string> args) {
  args.insert(args.begin(), "remarl-train");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  return remarl_train::run_cli(static_cast<int>(argv.size()), argv.data(), remarl_train::toy_registry());
}

// A toy run of `steps` env steps (40 per update; checkpoints every 3 updates by default).
ToyRun toy_run(const std::string& name, const std::string& steps = "400", const std::string& eval_every = "100",
               const std::string& checkpoint_every = "3") {
  ToyRun t{scratch(name), {}, remarl_train::Settings(remarl_train::toy_registry().all_settings(
                                  remarl_train::harness_settings(remarl_train::toy_registry())))};
  REQUIRE(cli({"--algo", "toy", "--env", "toy:match", "--k", "2", "--steps", steps, "--num-envs", "5", "--eval-every",
               eval_every, "--eval-episodes", "4", "--checkpoint-every", checkpoint_every, "--progress", "none",
               "--out", (t.root / "runs").string()}) == 0);
  t.run = t.root / "runs" / "toy-match" / "toy-k2" / "seed-0";
  nlohmann::json j;
  std::ifstream(t.run / "config.json") >> j;
  t.settings.load_json(j, "config", {"seed", "library_version", "run_label"});
  remarl_train::resolve(t.settings, remarl_train::toy_registry());
  return t;
}

void resume(const ToyRun& t) { remarl_train::run_one(t.settings, remarl_train::toy_registry(), 0, t.run, true); }

// Writes `r` with `replace` applied as the run's latest checkpoint.
void put_latest(const ToyRun& t, const remarl::CheckpointReader& r) {
  rewrite(r, [](const std::string&, remarl::CheckpointWriter&) { return false; })
      .write_file(remarl::Experiment::checkpoint_path(t.run));
}

TEST_CASE("a resume rejects hostile counters, metrics rows and sections naming the entry and the value",
          "[unit][train][checkpoint]") {
  // A 20-update run (40 env steps each); its previous.ckpt is the unfinished one of update 18.
  const ToyRun t = toy_run("counters", "800");
  const fs::path latest = remarl::Experiment::checkpoint_path(t.run);
  const remarl::CheckpointReader done = remarl::CheckpointReader::read_file(latest);
  const remarl::CheckpointReader mid = remarl::CheckpointReader::read_file(remarl::Experiment::previous_checkpoint_path(t.run));
  REQUIRE(mid.get<std::int64_t>("experiment/finished") == 0);
  REQUIRE(done.get<std::int64_t>("experiment/finished") == 1);
  const auto expect = [&](const remarl::CheckpointReader& r, const std::string& what) {
    put_latest(t, r);
    REQUIRE_THROWS_WITH(resume(t), Contains(what));
  };
  expect(with<std::int64_t>(mid, "experiment/env_steps", static_cast<std::int64_t>(-1e18)),
         "entry 'experiment/env_steps' is -1000000000000000000");
  // 2^62 in an unfinished run: the loop would end at once without the final evaluation.
  expect(with<std::int64_t>(mid, "experiment/env_steps", std::int64_t{1} << 62),
         "entry 'experiment/env_steps' is 4611686018427387904, expected 18..799");
  expect(with<std::int64_t>(mid, "experiment/updates", -3), "entry 'experiment/updates' is -3");
  expect(with<std::int64_t>(mid, "experiment/finished", 2), "entry 'experiment/finished' is 2, expected 0..1");
  expect(with<std::int64_t>(mid, "experiment/next_eval", 5), "entry 'experiment/next_eval' is 5, expected 800..800");
  expect(with<std::int64_t>(mid, "experiment/acc_updates", 1000), "entry 'experiment/acc_updates' is 1000");
  expect(with<double>(mid, "experiment/wall_seconds", std::nan("")), "entry 'experiment/wall_seconds' is nan");
  expect(with<double>(mid, "experiment/acc_return", INFINITY), "entry 'experiment/acc_return' is inf");
  // An empty metrics table would make the resume drop every earlier CSV row.
  expect(with<std::vector<double>>(mid, "metrics/rows", {}), "'metrics/rows' holds 0 rows");
  // Rows that stop before the last evaluation.
  {
    std::vector<double> rows = mid.get_vector<double>("metrics/rows");
    const auto cols = static_cast<std::size_t>(mid.get<std::int64_t>("metrics/num_columns"));
    rows.resize(rows.size() - cols);
    expect(with<std::vector<double>>(mid, "metrics/rows", rows), "rows are missing");
  }
  // A section this run does not read (a buffer its settings do not checkpoint, say).
  {
    auto w = rewrite(mid, [](const std::string&, remarl::CheckpointWriter&) { return false; });
    w.put("session/runner/buffer/actions", std::int64_t{1});
    expect(remarl::CheckpointReader(w.bytes(), "crafted"), "the first 'session/runner/buffer/actions'");
  }
  // The toy session's RNG stream.
  {
    remarl::Rng zero;
    zero.set_state({0, 0, 0, 0}, 1);
    const auto w = rewrite(mid, [&](const std::string& k, remarl::CheckpointWriter& out) {
      if (k != "session/learner_rng") return false;
      out.put(k, zero);
      return true;
    });
    expect(remarl::CheckpointReader(w.bytes(), "crafted"), "'session/learner_rng' is an all-zero RNG state");
  }
  // The intact checkpoint still resumes (to the end), and the error offered the previous one.
  put_latest(t, with<std::int64_t>(mid, "experiment/updates", -3));
  try {
    resume(t);
    FAIL("no error");
  } catch (const remarl::Error& e) {
    CHECK_THAT(e.what(), Contains("previous.ckpt' (18 updates) is intact"));
  }
  put_latest(t, mid);
  CHECK_NOTHROW(resume(t));
  fs::remove_all(t.root);
}

TEST_CASE("the checkpoint bound covers what a run writes within 2x + 64 KiB, and is applied before reading",
          "[unit][train][checkpoint]") {
  // 2000 updates of 40 env steps, a metrics row after each: the rows are most of the checkpoint.
  const ToyRun t = toy_run("bound", "80000", "40", "100000");
  const fs::path latest = remarl::Experiment::checkpoint_path(t.run);
  const std::uint64_t real = fs::file_size(latest);
  auto [family, task] = remarl_train::toy_registry().parse_env("toy:match");
  auto session = remarl_train::toy_registry().factory("toy", family)(remarl_train::SessionRequest{t.settings, task, 0, 1});
  const remarl::CheckpointBound bound =
      remarl::Experiment(*session, remarl_train::experiment_options(t.settings, 0, t.run)).checkpoint_bound();
  // Hand count of the values it holds: 2001 rows (0, 40, ..., 80000 steps) of the metrics.csv
  // columns (float64), the toy's 4 x 3 policy and 4 values (float64), its RNG (5 uint64).
  std::ifstream csv(t.run / "metrics.csv");
  std::string header;
  std::getline(csv, header);
  const auto cols = static_cast<std::uint64_t>(std::count(header.begin(), header.end(), ',') + 1);
  const std::uint64_t hand = 8 * 2001 * cols + 8 * (12 + 4) + 8 * 5;
  REQUIRE(real >= hand);
  CHECK(bound.bytes >= real);      // a true bound of what the run wrote
  CHECK(bound.bytes >= 2 * hand);  // every part counted, times the factor 2
  CHECK(bound.bytes <= 2 * real + 64 * 1024);  // not loose
  CHECK_THAT(bound.source, Contains("at most 2001 metrics rows ('steps' / 'eval_every' + 2)"));
  // One byte beyond it: refused before it is read, naming the file, its size, the bound and what
  // sets it; the previous checkpoint (update 0) is offered. A sparse file: no disk space.
  fs::resize_file(latest, bound.bytes + 1);
  try {
    resume(t);
    FAIL("no error");
  } catch (const remarl::Error& e) {
    CHECK_THAT(e.what(), Contains("'" + latest.string() + "' is " + std::to_string(bound.bytes + 1) +
                                  " bytes, more than the " + std::to_string(bound.bytes) +
                                  " bytes a checkpoint of this run can hold (" + bound.source + ")"));
    CHECK_THAT(e.what(), Contains("previous.ckpt' (0 updates) is intact"));
  }
  fs::remove_all(t.root);
}

TEST_CASE("previous.ckpt is never latest.ckpt's file, and a missing latest resumes from it",
          "[unit][train][checkpoint]") {
  const ToyRun t = toy_run("fallback");
  const fs::path latest = remarl::Experiment::checkpoint_path(t.run),
                 previous = remarl::Experiment::previous_checkpoint_path(t.run);
  struct stat a{}, b{};
  REQUIRE(::stat(latest.c_str(), &a) == 0);
  REQUIRE(::stat(previous.c_str(), &b) == 0);
  CHECK(a.st_ino != b.st_ino);
  CHECK(a.st_nlink == 1);
  CHECK(b.st_nlink == 1);
  CHECK_FALSE(fs::exists(latest.string() + ".tmp"));
  // Missing latest, intact previous: the Experiment resumes from previous.ckpt and says so.
  fs::remove(latest);
  {
    auto [family, task] = remarl_train::toy_registry().parse_env("toy:match");
    auto session = remarl_train::toy_registry().factory("toy", family)(remarl_train::SessionRequest{t.settings, task, 0, 1});
    remarl::Experiment ex(*session, remarl_train::experiment_options(t.settings, 0, t.run));
    CHECK_FALSE(ex.run(true));  // previous.ckpt is update 9 of 10: the run finishes
    CHECK(ex.resumed_from_previous());
    CHECK(ex.updates() == 10);
  }
  // No checkpoint at all: an error, not a restart.
  fs::remove(latest);
  fs::remove(previous);
  REQUIRE_THROWS_WITH(resume(t), Contains("no checkpoint at") && Contains("delete the directory"));
  CHECK(cli({"--resume", t.run.string(), "--progress", "none"}) == 2);
  fs::remove_all(t.root);
}

TEST_CASE("a stop request ends the run after the current update with a checkpoint to resume from",
          "[unit][train][checkpoint]") {
  const fs::path root = scratch("stop");
  const std::vector<std::string> args = {"--algo", "toy", "--env", "toy:match", "--k", "2", "--steps", "400",
                                         "--num-envs", "5", "--eval-every", "100", "--eval-episodes", "4",
                                         "--checkpoint-every", "3", "--progress", "none", "--out",
                                         (root / "runs").string()};
  remarl::request_stop(SIGTERM);
  CHECK(cli(args) == 128 + SIGTERM);
  const fs::path run = root / "runs" / "toy-match" / "toy-k2" / "seed-0";
  auto r = remarl::CheckpointReader::read_file(remarl::Experiment::checkpoint_path(run));
  CHECK(r.get<std::int64_t>("experiment/updates") == 1);  // stopped after the first update
  CHECK(r.get<std::int64_t>("experiment/finished") == 0);
  remarl::clear_stop_request();
  CHECK(cli({"--resume", run.string(), "--progress", "none"}) == 0);
  r = remarl::CheckpointReader::read_file(remarl::Experiment::checkpoint_path(run));
  CHECK(r.get<std::int64_t>("experiment/finished") == 1);
  CHECK(r.get<std::int64_t>("experiment/updates") == 10);
  // A second process on the same run directory is refused while the lock is held.
  {
    const remarl_train::RunLock held(run);
    REQUIRE_THROWS_WITH(remarl_train::RunLock(run), Contains("is in use by another remarl-train process"));
  }
  CHECK_NOTHROW(remarl_train::RunLock(run));
  fs::remove_all(root);
}

}  // namespace checkpoint_contents_test

namespace checkpoint_contents_test {

// Fuzz finding F1 (i32f, checkpoint_reader target): rows = 2^64 - 1 with cols = 0 passed parse()
// and became a negative Eigen Index in get(). The checksum of the crafted image is valid.
TEST_CASE("a checkpoint entry with an extent above the payload is rejected (fuzz finding F1)",
          "[unit][train][checkpoint]") {
  for (const auto& [rows, cols] : {std::pair<std::uint64_t, std::uint64_t>{~0ULL, 0}, {0, 1ULL << 63}}) {
    std::vector<unsigned char> img(24);
    std::memcpy(img.data(), "REMARLCK", 8);
    const std::uint32_t version = 1, count = 1;
    std::memcpy(img.data() + 8, &version, 4);
    std::memcpy(img.data() + 12, &count, 4);
    const std::uint16_t klen = 1;
    const std::uint8_t type = 3;  // float32
    auto append = [&](const void* p, std::size_t n) {
      img.insert(img.end(), static_cast<const unsigned char*>(p), static_cast<const unsigned char*>(p) + n);
    };
    append(&klen, 2);
    append("m", 1);
    append(&type, 1);
    append(&rows, 8);
    append(&cols, 8);
    const std::uint64_t payload = img.size() - 24;
    std::memcpy(img.data() + 16, &payload, 8);
    const std::uint64_t h = remarl::detail::fnv1a64(img.data(), img.size());
    append(&h, 8);
    REQUIRE_THROWS_WITH(remarl::CheckpointReader(img, "f1"), Contains("entry 'm' has shape " + std::to_string(rows)));
  }
}

}  // namespace checkpoint_contents_test
