// Tests of remarl/train/metrics.hpp: the columns, value formatting and the CSV file.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "remarl/train/metrics.hpp"
#include "test_files.hpp"

using remarl_test::slurp;

TEST_CASE("metrics columns are the issue list plus one step size per recursion level", "[unit][train]") {
  // The PPO statistics are the learner's named metrics now (logged before the level steps).
  std::vector<remarl::MetricSpec> ppo;
  for (const char* name : {"actor_loss", "critic_loss", "entropy", "approx_kl"})
    ppo.push_back({name, remarl::MetricSpec::Kind::kMean, true});
  const std::vector<std::string> plain = {"env_steps",    "wall_seconds", "gradient_evaluations", "eval_win_rate",
                                          "eval_draw_rate", "eval_return", "train_return", "actor_loss",
                                          "critic_loss",  "entropy",      "approx_kl"};
  CHECK(remarl::metrics_columns(0, ppo) == plain);
  auto re = plain;
  re.push_back("level_step_1");
  re.push_back("level_step_2");
  CHECK(remarl::metrics_columns(2, ppo) == re);
  remarl::MetricsTable t(remarl::metrics_columns(0, ppo));
  CHECK(t.header_line() ==
        "env_steps,wall_seconds,gradient_evaluations,eval_win_rate,eval_draw_rate,eval_return,train_return,"
        "actor_loss,critic_loss,entropy,approx_kl\n");
}

TEST_CASE("session metrics go before or after the level steps, each group in the session's order",
          "[unit][train]") {
  using Kind = remarl::MetricSpec::Kind;
  const std::vector<remarl::MetricSpec> m = {
      {"cost", Kind::kTotal, false}, {"loss", Kind::kMean, true}, {"other_cost", Kind::kMean, false},
      {"kl", Kind::kMean, true}};
  const std::vector<std::string> want = {"env_steps",    "wall_seconds", "gradient_evaluations", "eval_win_rate",
                                         "eval_draw_rate", "eval_return", "train_return", "loss",
                                         "kl",           "level_step_1", "cost",         "other_cost"};
  CHECK(remarl::metrics_columns(1, m) == want);
  CHECK(remarl::metric_order(m) == std::vector<std::size_t>{1, 3, 0, 2});
}

TEST_CASE("metrics values format deterministically and NaN is an empty field", "[unit][train]") {
  using T = remarl::MetricsTable;
  CHECK(T::format(2e6) == "2000000");
  CHECK(T::format(0.0) == "0");
  CHECK(T::format(-3.0) == "-3");
  CHECK(T::format(0.8125) == "0.8125");
  CHECK(T::format(1.0 / 3.0) == "0.333333333");
  CHECK(T::format(std::numeric_limits<double>::quiet_NaN()).empty());
  CHECK(T::format(12.34567, true) == "12.346");
  CHECK(T::format(1e20) == "1e+20");
  // %.9g keeps a float exactly: formatting then parsing gives back the same float.
  const float f = 0.1234567891f;
  CHECK(static_cast<float>(std::stod(T::format(static_cast<double>(f)))) == f);
}

TEST_CASE("metrics CSV file rewrite and append and parse back", "[unit][train]") {
  const auto dir = std::filesystem::temp_directory_path() / ("remarl_metrics_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  remarl::MetricsTable t({"env_steps", "wall_seconds", "x"});
  const remarl::MetricsCsvWriter w(dir / "metrics.csv");
  w.rewrite(t);
  CHECK(slurp(dir / "metrics.csv") == "env_steps,wall_seconds,x\n");
  t.add_row({0, 0.5, std::numeric_limits<double>::quiet_NaN()});
  w.append_last(t);
  t.add_row({1000, 1.25, 0.75});
  w.append_last(t);
  CHECK(slurp(dir / "metrics.csv") == "env_steps,wall_seconds,x\n0,0.500,\n1000,1.250,0.75\n");
  const auto back = remarl::parse_metrics_csv(slurp(dir / "metrics.csv"));
  REQUIRE(back.num_rows() == 2);
  CHECK(std::isnan(back.rows()[0][2]));
  CHECK(back.rows()[1][0] == 1000);
  t.truncate(1);
  w.rewrite(t);
  CHECK(slurp(dir / "metrics.csv") == "env_steps,wall_seconds,x\n0,0.500,\n");
  REQUIRE_THROWS_AS(t.add_row({1, 2}), remarl::Error);
  REQUIRE_THROWS_WITH(t.column("nope"), Catch::Contains("env_steps, wall_seconds, x"));
  std::filesystem::remove_all(dir);
}
