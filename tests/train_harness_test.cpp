// Tests of the remarl-train harness on the toy session: run directory, evaluation schedule,
// thread-count determinism and kill -9 / --resume equality.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "../examples/train/harness.hpp"
#include "../examples/train/toy_session.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;
using remarl_train::Registry;
using remarl_train::toy_registry;
using remarl_test::slurp;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("remarl_harness_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

int cli(std::vector<std::string> args) {
  args.insert(args.begin(), "remarl-train");
  std::vector<const char*> argv;
  for (const auto& a : args) argv.push_back(a.c_str());
  return remarl_train::run_cli(static_cast<int>(argv.size()), argv.data(), toy_registry());
}

// metrics.csv with the wall_seconds column blanked (the one column allowed to differ).
std::string without_wall(const std::string& csv) {
  remarl::MetricsTable t = remarl::parse_metrics_csv(csv);
  const std::size_t w = t.column("wall_seconds");
  remarl::MetricsTable out(t.columns());
  for (auto row : t.rows()) {
    row[w] = 0.0;
    out.add_row(row);
  }
  return out.to_csv();
}

remarl::VectorD final_theta(const fs::path& run) {
  const auto r = remarl::CheckpointReader::read_file(run / "checkpoints" / "latest.ckpt");
  REQUIRE(r.get<std::int64_t>("experiment/finished") == 1);
  remarl::VectorD theta;
  r.get("session/theta", theta);
  return theta;
}

std::vector<std::string> base_args(const fs::path& out, const std::string& extra_steps = "3000") {
  return {"--algo", "toy", "--env", "toy:match", "--k", "2", "--steps", extra_steps, "--num-envs", "5",
          "--eval-every", "400", "--eval-episodes", "16", "--checkpoint-every", "3", "--progress", "none",
          "--out", out.string()};
}

}  // namespace

TEST_CASE("a run writes config.json and metrics.csv on the evaluation schedule and a checkpoint", "[unit][train]") {
  const fs::path dir = scratch("layout");
  REQUIRE(cli(base_args(dir / "runs", "1000")) == 0);
  const fs::path run = dir / "runs" / "toy-match" / "toy-k2" / "seed-0";
  REQUIRE(fs::exists(run / "config.json"));
  REQUIRE(fs::exists(run / "checkpoints" / "latest.ckpt"));
  const auto t = remarl::parse_metrics_csv(slurp(run / "metrics.csv"));
  // 40 steps per update (5 copies x 8): evaluations at 0, on crossing 400 and 800, and at the end.
  std::vector<double> steps;
  for (const auto& r : t.rows()) steps.push_back(r[t.column("env_steps")]);
  CHECK(steps == std::vector<double>{0, 400, 800, 1000});
  CHECK(t.columns().back() == "level_step_2");
  // gradient_evaluations: (K actor + 1 critic) per update.
  CHECK(t.rows().back()[t.column("gradient_evaluations")] == 25 * 3);
  CHECK(std::isnan(t.rows()[0][t.column("actor_loss")]));  // no update before the first evaluation
  CHECK(t.rows()[1][t.column("level_step_1")] > 0.0);
  // A second run into the same directory is refused and names --resume.
  CHECK(cli(base_args(dir / "runs", "1000")) == 2);
  // The toy game is learnable: the final greedy policy wins most episodes.
  CHECK(t.rows().back()[t.column("eval_win_rate")] >= 0.5);
  fs::remove_all(dir);
}

TEST_CASE("the same seed gives identical metrics and parameters for 1 and 2 threads", "[unit][train]") {
  const fs::path dir = scratch("threads");
  auto a = base_args(dir / "one");
  a.insert(a.end(), {"--threads", "1"});
  auto b = base_args(dir / "two");
  b.insert(b.end(), {"--threads", "2"});
  REQUIRE(cli(a) == 0);
  REQUIRE(cli(b) == 0);
  const fs::path ra = dir / "one" / "toy-match" / "toy-k2" / "seed-0", rb = dir / "two" / "toy-match" / "toy-k2" / "seed-0";
  CHECK(without_wall(slurp(ra / "metrics.csv")) == without_wall(slurp(rb / "metrics.csv")));
  CHECK(final_theta(ra) == final_theta(rb));
  // A different seed gives a different run (the comparison above can fail).
  auto c = base_args(dir / "three");
  c.insert(c.end(), {"--seeds", "1"});
  REQUIRE(cli(c) == 0);
  CHECK(without_wall(slurp(ra / "metrics.csv")) !=
        without_wall(slurp(dir / "three" / "toy-match" / "toy-k2" / "seed-1" / "metrics.csv")));
  fs::remove_all(dir);
}

TEST_CASE("a run killed by SIGKILL and resumed equals an uninterrupted run bit for bit", "[unit][train]") {
  const fs::path dir = scratch("kill");
  auto args = base_args(dir / "killed");
  args.insert(args.end(), {"--toy-delay-ms", "15", "--threads", "2"});
  const fs::path run = dir / "killed" / "toy-match" / "toy-k2" / "seed-0";
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    const int rc = cli(args);
    ::_exit(rc);
  }
  // Kill it between checkpoints once it has passed a few of them.
  const auto ckpt = run / "checkpoints" / "latest.ckpt";
  std::int64_t seen = 0;
  for (int i = 0; i < 2000 && seen < 7; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    try {
      if (fs::exists(ckpt)) seen = remarl::CheckpointReader::read_file(ckpt).get<std::int64_t>("experiment/updates");
    } catch (const remarl::Error&) {
    }
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // one more update, not yet checkpointed
  ::kill(child, SIGKILL);
  int status = 0;
  ::waitpid(child, &status, 0);
  REQUIRE(WIFSIGNALED(status));
  REQUIRE(WTERMSIG(status) == SIGKILL);
  const auto at_kill = remarl::CheckpointReader::read_file(ckpt);
  REQUIRE(at_kill.get<std::int64_t>("experiment/finished") == 0);
  INFO("killed after update " << at_kill.get<std::int64_t>("experiment/updates"));
  // Resume (with another thread count: results do not depend on it), then run the same
  // settings uninterrupted.
  REQUIRE(cli({"--resume", (dir / "killed").string(), "--threads", "1", "--progress", "none"}) == 0);
  auto straight = base_args(dir / "straight");
  straight.insert(straight.end(), {"--toy-delay-ms", "15"});
  REQUIRE(cli(straight) == 0);
  const fs::path ref = dir / "straight" / "toy-match" / "toy-k2" / "seed-0";
  const std::string resumed_csv = slurp(run / "metrics.csv"), ref_csv = slurp(ref / "metrics.csv");
  CHECK(remarl::parse_metrics_csv(ref_csv).num_rows() == 9);  // 0, 400, ..., 2800, 3000
  CHECK(without_wall(resumed_csv) == without_wall(ref_csv));
  CHECK(final_theta(run) == final_theta(ref));
  // Resuming a finished run changes nothing.
  REQUIRE(cli({"--resume", run.string(), "--progress", "none"}) == 0);
  CHECK(slurp(run / "metrics.csv") == resumed_csv);
  fs::remove_all(dir);
}

TEST_CASE("resume rejects a corrupt checkpoint and foreign flags with clear errors", "[unit][train]") {
  const fs::path dir = scratch("corrupt");
  REQUIRE(cli(base_args(dir / "runs", "400")) == 0);
  const fs::path run = dir / "runs" / "toy-match" / "toy-k2" / "seed-0";
  const fs::path ckpt = run / "checkpoints" / "latest.ckpt";
  CHECK(cli({"--resume", run.string(), "--steps", "10"}) == 2);  // settings come from config.json
  // Flip one byte in the middle of the checkpoint.
  std::string bytes = slurp(ckpt);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x40);
  std::ofstream(ckpt, std::ios::binary | std::ios::trunc) << bytes;
  remarl_train::Settings s(toy_registry().all_settings(remarl_train::harness_settings(toy_registry())));
  nlohmann::json j;
  std::ifstream(run / "config.json") >> j;
  s.load_json(j, "config", {"seed", "library_version", "run_label"});
  REQUIRE_THROWS_WITH(remarl_train::run_one(s, toy_registry(), 0, run, true),
                      Catch::Contains(ckpt.string()) && Catch::Contains("corrupt"));
  CHECK(cli({"--resume", run.string(), "--progress", "none"}) == 2);
  // Truncated.
  std::ofstream(ckpt, std::ios::binary | std::ios::trunc) << bytes.substr(0, 40);
  REQUIRE_THROWS_WITH(remarl_train::run_one(s, toy_registry(), 0, run, true), Catch::Contains("truncated"));
  // Missing, with no previous checkpoint either (a missing latest with an intact previous one
  // resumes from that: train_checkpoint_contents_test.cpp).
  fs::remove(ckpt);
  fs::remove(run / "checkpoints" / "previous.ckpt");
  REQUIRE_THROWS_WITH(remarl_train::run_one(s, toy_registry(), 0, run, true), Catch::Contains("no checkpoint"));
  fs::remove_all(dir);
}
