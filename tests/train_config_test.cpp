// Tests of remarl-train's settings: defaults, parsing, validation, config files and --help.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "../examples/train/harness.hpp"
#include "../examples/train/toy_session.hpp"

using remarl_train::Registry;
using remarl_train::toy_registry;
using remarl_train::Settings;

namespace {

Settings fresh() {
  const Registry& reg = toy_registry();
  return Settings(reg.all_settings(remarl_train::harness_settings(reg)));
}

}  // namespace

TEST_CASE("settings have documented defaults", "[unit][train]") {
  Settings s = fresh();
  CHECK(s.get_string("algo") == "toy");
  CHECK(s.get_int("k") == 0);
  CHECK(s.get_int("steps") == 1000000);
  CHECK(s.get_seeds("seeds") == remarl_train::SeedList{0});
  CHECK(s.get_int("eval_episodes") == 32);
  CHECK(s.get_int("num_envs") == 64);
  CHECK(s.get_float("toy_lr") == 0.5);
}

TEST_CASE("integer settings accept scientific notation only when integral", "[unit][train]") {
  Settings s = fresh();
  s.set_text("steps", "2e6", "flag --steps:");
  CHECK(s.get_int("steps") == 2000000);
  s.set_text("steps", "1.5E3", "flag --steps:");
  CHECK(s.get_int("steps") == 1500);
  REQUIRE_THROWS_WITH(s.set_text("steps", "2.5", "flag --steps:"),
                      Catch::Contains("'steps' = \"2.5\"") && Catch::Contains("not an integer"));
  REQUIRE_THROWS_WITH(s.set_text("steps", "12abc", "flag --steps:"), Catch::Contains("expected an integer"));
  REQUIRE_THROWS_WITH(s.set_text("steps", "0", "flag --steps:"), Catch::Contains("out of range"));
  REQUIRE_THROWS_WITH(s.set_text("num_envs", "-4", "flag --num-envs:"), Catch::Contains("in [1, 65536]"));
  REQUIRE_THROWS_AS(s.set_text("toy_lr", "nan", "x"), remarl::Error);
}

// Found by tests/fuzz's train_config target: a flag's text that is not UTF-8 was accepted, and
// writing config.json (nlohmann::json::dump) then threw a type_error that ended remarl-train (exit 134).
TEST_CASE("string settings must be UTF-8 (config.json and the fingerprint are JSON)", "[unit][train]") {
  Settings s = fresh();
  s.set_text("out", "runs/\xC3\xA9t\xC3\xA9-\xE2\x82\xAC-\xF0\x9F\x98\x80", "flag --out:");  // é, €, an emoji
  CHECK(s.to_json().dump().size() > 0);
  for (const char* bad : {"a\xE4" "b", "a\xE4", "\xC0\xAF", "\xED\xA0\x80", "\xF4\x90\x80\x80", "\x80"})
    REQUIRE_THROWS_WITH(s.set_text("out", bad, "flag --out:"),
                        Catch::Contains("'out'") && Catch::Contains("not UTF-8") && Catch::Contains("UTF-8 string"));
  CHECK(s.get_string("out").rfind("runs/", 0) == 0);  // the rejected values did not replace it
  CHECK_NOTHROW(s.to_json().dump());
}

TEST_CASE("seed lists parse commas and inclusive ranges", "[unit][train]") {
  using remarl_train::parse_seed_list;
  using L = remarl_train::SeedList;
  CHECK(parse_seed_list("0,1,2", "x") == L{0, 1, 2});
  CHECK(parse_seed_list("0-9", "x") == L{0, 1, 2, 3, 4, 5, 6, 7, 8, 9});
  CHECK(parse_seed_list("3", "x") == L{3});
  CHECK(parse_seed_list("0-2,7, 9", "x") == L{0, 1, 2, 7, 9});
  for (const char* bad : {"", "a", "3-1", "1,1", "0-2,2", "-1", "1,", "1.5", "2-"}) {
    INFO(bad);
    REQUIRE_THROWS_WITH(parse_seed_list(bad, "flag --seeds:"), Catch::Contains("'seeds'") && Catch::Contains("0-9"));
  }
}

TEST_CASE("choices and unknown keys are errors naming the allowed values", "[unit][train]") {
  Settings s = fresh();
  REQUIRE_THROWS_WITH(s.set_text("algo", "pola", "flag --algo:"),
                      Catch::Contains("'algo' = \"pola\"") && Catch::Contains("one of: toy"));
  REQUIRE_THROWS_WITH(s.set_text("progress", "fancy", "flag --progress:"),
                      Catch::Contains("auto, bar, plain, none"));
  REQUIRE_THROWS_WITH(s.set_json("stepz", 5, "config file 'c.json':"),
                      Catch::Contains("unknown setting 'stepz'") && Catch::Contains("steps") &&
                          Catch::Contains("c.json"));
  REQUIRE_THROWS_WITH(s.set_json("steps", nlohmann::json::array({1}), "config file 'c.json':"),
                      Catch::Contains("wrong JSON type"));
}

TEST_CASE("cross-setting rules are checked when settings are resolved", "[unit][train]") {
  const Registry& reg = toy_registry();
  Settings s = fresh();
  s.set_text("env", "toy:match", "x");
  s.set_text("steps", "1000", "x");
  remarl_train::resolve(s, reg);
  CHECK(s.get_int("k") == 1);            // the algorithm's default K
  CHECK(s.get_int("eval_every") == 50);  // 5% of --steps
  Settings t = fresh();
  t.set_text("env", "toy:match", "x");
  t.set_text("k", "5", "x");
  REQUIRE_THROWS_WITH(remarl_train::resolve(t, reg), Catch::Contains("'k' = 5") && Catch::Contains("[1, 4]"));
  Settings u = fresh();
  u.set_text("env", "smax:3m", "x");
  REQUIRE_THROWS_WITH(remarl_train::resolve(u, reg), Catch::Contains("unknown environment family 'smax'") &&
                                                         Catch::Contains("toy:TASK"));
  Settings v = fresh();
  v.set_text("env", "toy:nope", "x");
  REQUIRE_THROWS_WITH(remarl_train::resolve(v, reg), Catch::Contains("expected one of: toy:match"));
}

TEST_CASE("a JSON config file sets settings and flags override it", "[unit][train]") {
  const auto dir = std::filesystem::temp_directory_path() / ("remarl_cfg_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto cfg = dir / "c.json";
  std::ofstream(cfg) << R"({"steps": 2e3, "seeds": [4, 5], "num_envs": 2, "env": "toy:match",
                           "toy_lr": 0.25, "out": ")" << (dir / "runs").string() << R"(", "progress": "none"})";
  const std::string cfgs = cfg.string();
  const char* argv[] = {"remarl-train", "--config", cfgs.c_str(), "--num-envs", "3", "--steps", "400"};
  REQUIRE(remarl_train::run_cli(7, argv, toy_registry()) == 0);
  for (int seed : {4, 5}) {
    const auto run = dir / "runs" / "toy-match" / "toy" / ("seed-" + std::to_string(seed));
    REQUIRE(std::filesystem::exists(run / "config.json"));
    nlohmann::json j;
    std::ifstream(run / "config.json") >> j;
    CHECK(j["num_envs"] == 3);       // flag beats file
    CHECK(j["steps"] == 400);        // flag beats file
    CHECK(j["toy_lr"] == 0.25);      // from the file
    CHECK(j["seed"] == seed);
    CHECK(j["k"] == 1);              // resolved
    CHECK(j["eval_every"] == 20);    // resolved: 5% of 400
    CHECK(j["library_version"] == remarl::kVersion);
    const Settings all = fresh();
    for (const auto& spec : all.specs()) CHECK(j.contains(spec.key));  // every setting
  }
  // A bad key in the file fails before any run directory is made.
  std::ofstream(cfg) << R"({"steps": 100, "learning_rate": 1})";
  const std::string other = (dir / "other").string();
  const char* argv2[] = {"remarl-train", "--config", cfgs.c_str(), "--out", other.c_str()};
  CHECK(remarl_train::run_cli(5, argv2, toy_registry()) == 2);
  CHECK_FALSE(std::filesystem::exists(dir / "other"));
  std::filesystem::remove_all(dir);
}

TEST_CASE("the help text lists every setting with its default", "[unit][train]") {
  const std::string help = remarl_train::help_text(toy_registry());
  const Settings all = fresh();
  for (const auto& spec : all.specs()) {
    INFO(spec.key);
    CHECK(help.find(remarl_train::flag_name(spec.key)) != std::string::npos);
    CHECK(help.find(remarl_train::value_text(spec.default_value)) != std::string::npos);
  }
  CHECK(help.find("--config") != std::string::npos);
  CHECK(help.find("--resume") != std::string::npos);
  CHECK(help.find("--steps INT=1000000") != std::string::npos);
}
