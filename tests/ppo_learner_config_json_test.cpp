// The learner configs from JSON (algorithms/config_json.hpp): any key order, unknown keys and
// wrong kinds named in the error, validation, round trip, and every field has a key.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cstddef>
#include <string>
#include <tuple>

#include "remarl/algorithms/config_json.hpp"

using remarl::OffPolicyConfig;
using remarl::PpoConfig;
using remarl::ValueBasedConfig;
using Json = nlohmann::json;

namespace {

/// Counts an aggregate's fields (how many initialisers `C{...}` takes), independently of the
/// JSON tables: a field added to a config without a JSON key fails the completeness test.
struct AnyField {
  template <class T>
  operator T() const;  // NOLINT: declared only, used in unevaluated requires-expressions
};
template <class C, class... A>
constexpr std::size_t aggregate_fields() {
  if constexpr (requires { C{A{}..., AnyField{}}; }) {
    return aggregate_fields<C, A..., AnyField>();
  } else {
    return sizeof...(A);
  }
}

std::string error_of(const Json& j, PpoConfig& c) {
  try {
    remarl::config_from_json(j, c);
  } catch (const remarl::Error& e) {
    return e.what();
  }
  return "no error";
}

}  // namespace

TEST_CASE("config_json: every field of each config has a JSON key", "[config_json]") {
  STATIC_REQUIRE(aggregate_fields<PpoConfig>() == 34);  // counted by hand from ppo_learner.hpp
  STATIC_REQUIRE(aggregate_fields<PpoConfig>() ==
                 std::tuple_size_v<decltype(json_fields(std::type_identity<PpoConfig>{}))>);
  STATIC_REQUIRE(aggregate_fields<OffPolicyConfig>() ==
                 std::tuple_size_v<decltype(json_fields(std::type_identity<OffPolicyConfig>{}))>);
  STATIC_REQUIRE(aggregate_fields<ValueBasedConfig>() ==
                 std::tuple_size_v<decltype(json_fields(std::type_identity<ValueBasedConfig>{}))>);
  // Keys are distinct and each writes its own field: a written config has one key per field.
  CHECK(Json(PpoConfig{}).size() == aggregate_fields<PpoConfig>());
  CHECK(Json(OffPolicyConfig{}).size() == aggregate_fields<OffPolicyConfig>());
  CHECK(Json(ValueBasedConfig{}).size() == aggregate_fields<ValueBasedConfig>());
}

TEST_CASE("config_json: PpoConfig from keys in any order equals the designated-initializer config",
          "[config_json]") {
  const PpoConfig designated{.num_agents = 3, .obs_dim = 30, .state_dim = 48, .n_actions = 9, .num_envs = 16,
                             .num_steps = 64, .hidden = {64, 32}, .critic_input = remarl::CriticInput::kObservation,
                             .lr = 3e-4, .total_iterations = 2000, .num_minibatches = 4,
                             .ratio_clip = remarl::RatioClip::kSelfWeighted, .value_norm = true, .seed = 7};
  const char* forward = R"({"num_agents": 3, "obs_dim": 30, "state_dim": 48, "n_actions": 9, "num_envs": 16,
      "num_steps": 64, "hidden": [64, 32], "critic_input": "observation", "lr": 3e-4,
      "total_iterations": 2e3, "num_minibatches": 4, "ratio_clip": "self_weighted", "value_norm": true, "seed": 7})";
  const char* backward = R"({"seed": 7, "value_norm": true, "ratio_clip": "self_weighted", "num_minibatches": 4,
      "total_iterations": 2000, "lr": 0.0003, "critic_input": "observation", "hidden": [64, 32], "num_steps": 64,
      "num_envs": 16, "n_actions": 9, "state_dim": 48, "obs_dim": 30, "num_agents": 3})";
  const auto a = Json::parse(forward).get<PpoConfig>();
  const auto b = Json::parse(backward).get<PpoConfig>();
  CHECK(Json(a) == Json(designated));
  CHECK(Json(b) == Json(designated));
  CHECK(a.total_iterations == 2000);  // 2e3: an integral number is an integer
  CHECK(a.hidden == std::vector<remarl::Index>{64, 32});
  CHECK(a.critic_input == remarl::CriticInput::kObservation);
  CHECK(a.clip_eps == PpoConfig{}.clip_eps);  // absent keys keep the defaults
  // Round trip: every field written and read back.
  CHECK(Json(Json(designated).get<PpoConfig>()) == Json(designated));
}

TEST_CASE("config_json: unknown keys and wrong kinds are errors naming the key", "[config_json]") {
  PpoConfig c{.num_agents = 2, .obs_dim = 4, .n_actions = 3, .seed = 5};
  const std::string before = Json(c).dump();
  const std::string unknown = error_of(Json::parse(R"({"lr": 1e-3, "lrr": 1e-3})"), c);
  CHECK_THAT(unknown, Catch::Contains("remarl::PpoConfig: unknown key 'lrr'") && Catch::Contains("known keys: num_agents,"));
  CHECK_THAT(error_of(Json::parse(R"({"lr": "fast"})"), c), Catch::Contains("key 'lr' is \"fast\", expected a number"));
  CHECK_THAT(error_of(Json::parse(R"({"num_epochs": 2.5})"), c), Catch::Contains("key 'num_epochs' is 2.5, expected an integer"));
  CHECK_THAT(error_of(Json::parse(R"({"num_epochs": 1e12})"), c), Catch::Contains("key 'num_epochs'"));
  CHECK_THAT(error_of(Json::parse(R"({"seed": -1})"), c), Catch::Contains("key 'seed' is -1, expected a non-negative integer"));
  CHECK_THAT(error_of(Json::parse(R"({"anneal_lr": 1})"), c), Catch::Contains("key 'anneal_lr' is 1, expected true or false"));
  CHECK_THAT(error_of(Json::parse(R"({"hidden": [64, "x"]})"), c), Catch::Contains("key 'hidden'"));
  CHECK_THAT(error_of(Json::parse(R"({"critic_input": "central"})"), c),
             Catch::Contains("key 'critic_input' is \"central\", expected one of \"state\", \"observation\""));
  CHECK_THAT(error_of(Json::parse(R"([1, 2])"), c), Catch::Contains("expected a JSON object"));
  // The config's own validation runs on the result.
  CHECK_THAT(error_of(Json::parse(R"({"num_minibatches": 0})"), c), Catch::Contains("num_minibatches"));
  CHECK(Json(c).dump() == before);  // a failed read leaves the config as it was
  // On top of a config built in code: only the named fields change.
  remarl::config_from_json(Json::parse(R"({"lr": 1e-3})"), c);
  CHECK(c.lr == 1e-3);
  CHECK(c.seed == 5);
  CHECK(c.num_agents == 2);
}

TEST_CASE("config_json: OffPolicyConfig and ValueBasedConfig from JSON", "[config_json]") {
  const auto off = Json::parse(R"({"style": "maddpg", "actor_hidden": [64], "tau": 0.01, "obs_dim": 8})")
                       .get<OffPolicyConfig>();
  CHECK(off.style == remarl::OffPolicyStyle::kMaddpg);
  CHECK(off.actor_hidden == std::vector<remarl::Index>{64});
  CHECK(off.tau == 0.01);
  CHECK(off.obs_dim == 8);
  CHECK(off.critic_hidden == OffPolicyConfig{}.critic_hidden);
  CHECK(Json(Json(off).get<OffPolicyConfig>()) == Json(off));
  CHECK_THROWS_WITH(Json::parse(R"({"style": "ddpg"})").get<OffPolicyConfig>(),
                    Catch::Contains("remarl::OffPolicyConfig: key 'style'") && Catch::Contains("\"maddpg\", \"facmac\""));
  CHECK_THROWS_WITH(Json::parse(R"({"tau": 0})").get<OffPolicyConfig>(), Catch::Contains("tau"));

  const auto vb = Json::parse(R"({"n_actions": 5, "mixing": "vdn", "learning_starts": -1, "double_q": true})")
                      .get<ValueBasedConfig>();
  CHECK(vb.mixing == remarl::ValueMixing::kVdn);
  CHECK(vb.n_actions == 5);
  CHECK(vb.learning_starts == -1);
  CHECK(vb.double_q);
  CHECK(Json(Json(vb).get<ValueBasedConfig>()) == Json(vb));
  CHECK_THROWS_WITH(Json::parse(R"({"mixer": "qmix"})").get<ValueBasedConfig>(),
                    Catch::Contains("remarl::ValueBasedConfig: unknown key 'mixer'"));
}
