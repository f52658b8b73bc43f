// Tests of the Experiment's metric kinds (kMean, kTotal, kMax) on a scripted session.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <vector>

#include "remarl/train/experiment.hpp"
#include "test_files.hpp"

namespace {

// Reports the values of `script` one update after the other, 10 env steps per update; every
// metric gets the same value, so each column shows only what its kind does with it.
class ScriptedSession final : public remarl::TrainingSession {
 public:
  explicit ScriptedSession(std::vector<double> script) : script_(std::move(script)) {}
  [[nodiscard]] int recursion_levels() const override { return 0; }
  [[nodiscard]] std::vector<remarl::MetricSpec> metrics() const override {
    using Kind = remarl::MetricSpec::Kind;
    return {{"mean", Kind::kMean, false}, {"total", Kind::kTotal, false}, {"max", Kind::kMax, false}};
  }
  remarl::UpdateReport update() override {
    remarl::UpdateReport u;
    u.env_steps = 10;
    const double v = script_.at(next_++);
    u.metrics = {v, v, v};
    return u;
  }
  remarl::EvalReport evaluate(std::int64_t, std::uint64_t) override { return {}; }
  void reseed(std::uint64_t) override {}
  void save(remarl::CheckpointWriter&, std::string_view) const override {}
  [[nodiscard]] remarl::CheckpointGrowth checkpoint_growth() const override { return {}; }
  void load(const remarl::CheckpointReader&, std::string_view) override {}

 private:
  std::vector<double> script_;
  std::size_t next_ = 0;
};

}  // namespace

TEST_CASE("kMax logs the largest value since the previous row, a NaN sticks, kMean and kTotal as before",
          "[unit][train]") {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  // Rows every 30 env steps = every 3 updates: {-3, -7, -2}, {5, 1, 9}, {4, nan, 8}.
  ScriptedSession session({-3, -7, -2, 5, 1, 9, 4, nan, 8});
  const auto dir = std::filesystem::temp_directory_path() / ("remarl_metric_kinds_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  remarl::ExperimentOptions opt;
  opt.total_steps = 90;
  opt.eval_every = 30;
  opt.checkpoint_every = 100;
  opt.run_dir = dir;
  std::filesystem::create_directories(dir / "checkpoints");
  remarl::Experiment ex(session, opt);
  ex.run(false);
  const remarl::MetricsTable& t = ex.metrics();
  REQUIRE(t.num_rows() == 4);  // 0 steps, then 30, 60, 90
  const std::size_t mean = t.column("mean"), total = t.column("total"), max = t.column("max");
  CHECK(std::isnan(t.rows()[0][max]));  // no update yet
  CHECK(t.rows()[1][max] == -2.0);      // all negative: the first value is not compared with 0
  CHECK(t.rows()[1][mean] == Approx(-4.0));
  CHECK(t.rows()[1][total] == -12.0);
  CHECK(t.rows()[2][max] == 9.0);
  CHECK(t.rows()[2][mean] == Approx(5.0));
  CHECK(t.rows()[2][total] == -12.0 + 15.0);
  CHECK(std::isnan(t.rows()[3][max]));  // the NaN of the middle update is not hidden by the 8 after it
  // ... and the file says so too: an empty field.
  const std::string csv = remarl_test::slurp(dir / "metrics.csv");
  CHECK(csv.find("mean,total,max\n") != std::string::npos);
  std::filesystem::remove_all(dir);
}
