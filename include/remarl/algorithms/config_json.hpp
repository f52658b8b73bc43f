// remarl/algorithms/config_json.hpp — from_json / to_json for the learner configs (optional: needs nlohmann-json).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_CONFIG_JSON_HPP
#define REMARL_ALGORITHMS_CONFIG_JSON_HPP

#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "remarl/algorithms/off_policy_learner.hpp"
#include "remarl/algorithms/ppo_learner.hpp"
#include "remarl/algorithms/value_based.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

/// @file
/// The learner configs read from (and written to) JSON objects keyed by field name, so that the
/// order of the fields does not matter and a config file needs only the keys it changes:
/// @code
///   #include <remarl/algorithms/config_json.hpp>   // CMake: remarl::json (needs nlohmann-json)
///   remarl::PpoConfig cfg = nlohmann::json::parse(file).get<remarl::PpoConfig>();
///   // or, on top of a config built in code:
///   remarl::config_from_json(json, cfg);
/// @endcode
/// Absent keys keep their value (the defaults for `get<PpoConfig>()`). Every key must name a
/// field: an unknown key (a typo, or a field of another config) is a remarl::Error naming it and
/// the known keys, as is a value of the wrong kind (naming the key, the value and what was
/// expected); the result is then checked by the config's `validate()`. Enumerations are strings
/// (`"critic_input": "observation"`, `"style": "maddpg"`, `"mixing": "vdn"`), layer sizes arrays
/// of integers, integers JSON integers (or integral numbers such as 2e6).
///
/// Why a separate optional header: the library proper needs Eigen alone, and a JSON reader is
/// what config files need, not every program; code that builds configs in C++ has designated
/// initialisers and, when the order of the fields should not matter, `remarl::Configure<C>`'s
/// named setters (core/configure.hpp), which a typo does not compile.

namespace remarl::inline REMARL_ABI_NAMESPACE {

namespace detail {

/// One JSON key and the config field it sets.
template <class C, class M>
struct JsonField {
  std::string_view key;
  M C::*member;
};
template <class C, class M>
constexpr JsonField<C, M> json_field(std::string_view key, M C::*member) {
  return {key, member};
}

/// The JSON spellings of an enumeration's values (specialised below).
template <class E>
struct JsonEnumNames;
template <>
struct JsonEnumNames<CriticInput> {
  static constexpr std::array<std::pair<CriticInput, std::string_view>, 2> kNames{
      {{CriticInput::kState, "state"}, {CriticInput::kObservation, "observation"}}};
};
template <>
struct JsonEnumNames<RatioClip> {
  static constexpr std::array<std::pair<RatioClip, std::string_view>, 2> kNames{
      {{RatioClip::kJoint, "joint"}, {RatioClip::kSelfWeighted, "self_weighted"}}};
};
template <>
struct JsonEnumNames<OffPolicyStyle> {
  static constexpr std::array<std::pair<OffPolicyStyle, std::string_view>, 2> kNames{
      {{OffPolicyStyle::kMaddpg, "maddpg"}, {OffPolicyStyle::kFacmac, "facmac"}}};
};
template <>
struct JsonEnumNames<MaddpgOthers> {
  static constexpr std::array<std::pair<MaddpgOthers, std::string_view>, 2> kNames{
      {{MaddpgOthers::kBuffer, "buffer"}, {MaddpgOthers::kPolicy, "policy"}}};
};
template <>
struct JsonEnumNames<LevelStep> {
  static constexpr std::array<std::pair<LevelStep, std::string_view>, 2> kNames{
      {{LevelStep::kOptimizer, "optimizer"}, {LevelStep::kGradient, "gradient"}}};
};
template <>
struct JsonEnumNames<ValueMixing> {
  static constexpr std::array<std::pair<ValueMixing, std::string_view>, 3> kNames{
      {{ValueMixing::kIql, "iql"}, {ValueMixing::kVdn, "vdn"}, {ValueMixing::kQmix, "qmix"}}};
};

template <class E>
std::string json_enum_choices() {
  std::string out;
  for (const auto& [value, name] : JsonEnumNames<E>::kNames) out += (out.empty() ? "\"" : ", \"") + std::string(name) + "\"";
  return out;
}

/// `v` read into `out`, or remarl::Error naming `who`, `key`, the value and what was expected.
template <class M>
void read_json_value(const nlohmann::json& v, M& out, std::string_view who, std::string_view key) {
  const auto bad = [&](const auto& expected) {
    fail(who, ": key '", key, "' is ", v.dump(), ", expected ", expected);
  };
  if constexpr (std::is_same_v<M, bool>) {
    if (!v.is_boolean()) bad("true or false");
    out = v.get<bool>();
  } else if constexpr (std::is_integral_v<M>) {
    // Integers, or integral numbers as 2e6; within the field's range.
    const bool number = v.is_number();
    const double d = number ? v.get<double>() : 0.0;
    const bool integral = v.is_number_integer() || v.is_number_unsigned() || (number && std::isfinite(d) && d == std::floor(d));
    constexpr auto lo = static_cast<double>(std::numeric_limits<M>::min());
    constexpr auto hi = static_cast<double>(std::numeric_limits<M>::max());
    if (!integral || d < lo || d > hi) bad(std::is_signed_v<M> ? "an integer" : "a non-negative integer");
    if (v.is_number_unsigned()) {
      const auto u = v.get<std::uint64_t>();
      if (u > static_cast<std::uint64_t>(std::numeric_limits<M>::max())) bad("an integer in the field's range");
      out = static_cast<M>(u);
    } else if (v.is_number_integer()) {
      const auto i = v.get<std::int64_t>();
      if (std::is_unsigned_v<M> && i < 0) bad("a non-negative integer");
      out = static_cast<M>(i);
    } else {
      out = static_cast<M>(d);
    }
  } else if constexpr (std::is_floating_point_v<M>) {
    if (!v.is_number()) bad("a number");
    out = v.get<M>();
  } else if constexpr (std::is_enum_v<M>) {
    if (v.is_string())
      for (const auto& [value, name] : JsonEnumNames<M>::kNames)
        if (v.get<std::string>() == name) {
          out = value;
          return;
        }
    bad("one of " + json_enum_choices<M>());
  } else {
    static_assert(std::is_same_v<M, std::vector<Index>>, "remarl::config_from_json: no JSON reader for this field type");
    if (!v.is_array()) bad("an array of integers (layer sizes)");
    M sizes;
    for (const nlohmann::json& e : v) {
      if (!e.is_number_integer()) bad("an array of integers (layer sizes)");
      sizes.push_back(static_cast<Index>(e.get<std::int64_t>()));
    }
    out = std::move(sizes);
  }
}

template <class M>
nlohmann::json write_json_value(const M& value) {
  if constexpr (std::is_enum_v<M>) {
    for (const auto& [v, name] : JsonEnumNames<M>::kNames)
      if (v == value) return std::string(name);
    return nullptr;
  } else {
    return value;
  }
}

template <class C, class Fields>
void config_from_json(const nlohmann::json& j, C& config, std::string_view who, const Fields& fields) {
  if (!j.is_object()) fail(who, ": expected a JSON object of settings (key: value), got ", j.type_name());
  C out = config;
  for (auto it = j.begin(); it != j.end(); ++it) {
    bool found = false;
    std::apply(
        [&](const auto&... f) {
          ((!found && f.key == it.key() ? (read_json_value(it.value(), out.*(f.member), who, f.key), found = true) : false),
           ...);
        },
        fields);
    if (!found) {
      std::string known;
      std::apply([&](const auto&... f) { ((known += (known.empty() ? "" : ", ") + std::string(f.key)), ...); }, fields);
      fail(who, ": unknown key '", it.key(), "' (known keys: ", known, ")");
    }
  }
  out.validate();
  config = std::move(out);
}

template <class C, class Fields>
void config_to_json(nlohmann::json& j, const C& config, const Fields& fields) {
  j = nlohmann::json::object();
  std::apply([&](const auto&... f) { ((j[std::string(f.key)] = write_json_value(config.*(f.member))), ...); }, fields);
}

}  // namespace detail

/// PpoConfig's JSON keys: its field names, every field.
[[nodiscard]] inline auto json_fields(std::type_identity<PpoConfig>) {
  using C = PpoConfig;
  using detail::json_field;
  return std::tuple{json_field("num_agents", &C::num_agents), json_field("obs_dim", &C::obs_dim),
                    json_field("state_dim", &C::state_dim), json_field("n_actions", &C::n_actions),
                    json_field("action_dim", &C::action_dim), json_field("num_envs", &C::num_envs),
                    json_field("num_steps", &C::num_steps), json_field("hidden", &C::hidden),
                    json_field("share_actor", &C::share_actor), json_field("critic_input", &C::critic_input),
                    json_field("init_log_std", &C::init_log_std), json_field("gru_hidden", &C::gru_hidden),
                    json_field("sequence_length", &C::sequence_length), json_field("lr", &C::lr),
                    json_field("critic_lr", &C::critic_lr), json_field("anneal_lr", &C::anneal_lr),
                    json_field("total_iterations", &C::total_iterations), json_field("adam_eps", &C::adam_eps),
                    json_field("num_epochs", &C::num_epochs), json_field("num_minibatches", &C::num_minibatches),
                    json_field("clip_eps", &C::clip_eps), json_field("ratio_clip", &C::ratio_clip),
                    json_field("factor_clip", &C::factor_clip), json_field("value_clip_eps", &C::value_clip_eps),
                    json_field("value_norm", &C::value_norm), json_field("value_norm_beta", &C::value_norm_beta),
                    json_field("vf_coef", &C::vf_coef), json_field("ent_coef", &C::ent_coef),
                    json_field("max_grad_norm", &C::max_grad_norm), json_field("gamma", &C::gamma),
                    json_field("gae_lambda", &C::gae_lambda), json_field("gradient_chunks", &C::gradient_chunks),
                    json_field("num_threads", &C::num_threads), json_field("seed", &C::seed)};
}

/// OffPolicyConfig's JSON keys (MADDPG, FACMAC and their Re- forms): its field names, every field.
[[nodiscard]] inline auto json_fields(std::type_identity<OffPolicyConfig>) {
  using C = OffPolicyConfig;
  using detail::json_field;
  return std::tuple{json_field("num_agents", &C::num_agents), json_field("obs_dim", &C::obs_dim),
                    json_field("state_dim", &C::state_dim), json_field("action_dim", &C::action_dim),
                    json_field("n_actions", &C::n_actions), json_field("gumbel_tau", &C::gumbel_tau),
                    json_field("epsilon_start", &C::epsilon_start), json_field("epsilon_end", &C::epsilon_end),
                    json_field("epsilon_anneal_steps", &C::epsilon_anneal_steps),
                    json_field("actor_hidden", &C::actor_hidden), json_field("critic_hidden", &C::critic_hidden),
                    json_field("shared_actor", &C::shared_actor), json_field("agent_id", &C::agent_id),
                    json_field("style", &C::style), json_field("maddpg_others", &C::maddpg_others),
                    json_field("level_step", &C::level_step), json_field("level_lr", &C::level_lr),
                    json_field("level_inner_steps", &C::level_inner_steps), json_field("batch_size", &C::batch_size),
                    json_field("gamma", &C::gamma), json_field("tau", &C::tau), json_field("lr", &C::lr),
                    json_field("critic_lr", &C::critic_lr), json_field("adam_eps", &C::adam_eps),
                    json_field("max_grad_norm", &C::max_grad_norm), json_field("action_reg", &C::action_reg),
                    json_field("start_steps", &C::start_steps), json_field("noise", &C::noise),
                    json_field("learning_starts", &C::learning_starts),
                    json_field("buffer_capacity", &C::buffer_capacity),
                    json_field("gradient_chunks", &C::gradient_chunks), json_field("num_threads", &C::num_threads),
                    json_field("seed", &C::seed)};
}

/// ValueBasedConfig's JSON keys (IQL, VDN, QMIX): its field names, every field.
[[nodiscard]] inline auto json_fields(std::type_identity<ValueBasedConfig>) {
  using C = ValueBasedConfig;
  using detail::json_field;
  return std::tuple{json_field("mixing", &C::mixing), json_field("num_agents", &C::num_agents),
                    json_field("obs_dim", &C::obs_dim), json_field("state_dim", &C::state_dim),
                    json_field("n_actions", &C::n_actions), json_field("max_episode_steps", &C::max_episode_steps),
                    json_field("hidden", &C::hidden), json_field("agent_id", &C::agent_id),
                    json_field("mixer_embed", &C::mixer_embed), json_field("mixer_hidden", &C::mixer_hidden),
                    json_field("mixer_init_scale", &C::mixer_init_scale), json_field("gamma", &C::gamma),
                    json_field("lr", &C::lr), json_field("adam_eps", &C::adam_eps),
                    json_field("max_grad_norm", &C::max_grad_norm), json_field("reward_scale", &C::reward_scale),
                    json_field("target_update_interval", &C::target_update_interval),
                    json_field("double_q", &C::double_q), json_field("buffer_capacity", &C::buffer_capacity),
                    json_field("batch_size", &C::batch_size), json_field("epochs", &C::epochs),
                    json_field("gradient_chunks", &C::gradient_chunks), json_field("num_threads", &C::num_threads),
                    json_field("epsilon_start", &C::epsilon_start), json_field("epsilon_end", &C::epsilon_end),
                    json_field("epsilon_decay_steps", &C::epsilon_decay_steps),
                    json_field("learning_starts", &C::learning_starts), json_field("seed", &C::seed)};
}

/// The name a config's errors start with.
template <class C>
[[nodiscard]] constexpr const char* json_config_name() {
  if constexpr (std::is_same_v<C, PpoConfig>) return "remarl::PpoConfig";
  else if constexpr (std::is_same_v<C, OffPolicyConfig>) return "remarl::OffPolicyConfig";
  else return "remarl::ValueBasedConfig";
}

/// A config with JSON keys (PpoConfig, OffPolicyConfig, ValueBasedConfig).
template <class C>
concept JsonConfig = requires { json_fields(std::type_identity<C>{}); };

/// Sets the fields `j` names (any order; the others keep their value), then validates.
/// @throws remarl::Error for a non-object, an unknown key (named, with the known keys), a value of
///         the wrong kind (naming the key) or a config its validate() rejects; `config` is then unchanged.
template <JsonConfig C>
void config_from_json(const nlohmann::json& j, C& config) {
  detail::config_from_json(j, config, json_config_name<C>(), json_fields(std::type_identity<C>{}));
}

/// nlohmann-json's hooks (found by argument-dependent lookup): `j.get<PpoConfig>()` starts from
/// the defaults; `nlohmann::json j = config;` writes every field.
inline void from_json(const nlohmann::json& j, PpoConfig& c) { config_from_json(j, c); }
inline void from_json(const nlohmann::json& j, OffPolicyConfig& c) { config_from_json(j, c); }
inline void from_json(const nlohmann::json& j, ValueBasedConfig& c) { config_from_json(j, c); }
inline void to_json(nlohmann::json& j, const PpoConfig& c) { detail::config_to_json(j, c, json_fields(std::type_identity<PpoConfig>{})); }
inline void to_json(nlohmann::json& j, const OffPolicyConfig& c) {
  detail::config_to_json(j, c, json_fields(std::type_identity<OffPolicyConfig>{}));
}
inline void to_json(nlohmann::json& j, const ValueBasedConfig& c) {
  detail::config_to_json(j, c, json_fields(std::type_identity<ValueBasedConfig>{}));
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_CONFIG_JSON_HPP
