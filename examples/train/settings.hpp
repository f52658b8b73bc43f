// remarl-train: typed settings with defaults, validated from flags and JSON config files.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_SETTINGS_HPP
#define REMARL_EXAMPLES_TRAIN_SETTINGS_HPP

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <variant>
#include <vector>

#include "remarl/core/error.hpp"

namespace remarl_train {

/// What kind of value a setting holds and how its text is parsed.
enum class Kind {
  kInt,     ///< integer; scientific notation accepted when the value is integral ("2e6")
  kFloat,   ///< real number
  kChoice,  ///< one of `choices`
  kString,  ///< free text (paths, FAMILY:TASK)
  kSeeds,   ///< list of non-negative seeds: "0,1,2", "0-9", "0-2,7", or a JSON array
};

using SeedList = std::vector<std::uint64_t>;
using Value = std::variant<std::int64_t, double, std::string, SeedList>;

/// One setting: its key (JSON key; the flag is `--` + key with '_' -> '-'), kind, default,
/// help text, allowed values and the component that reads it.
struct SettingSpec {
  std::string key;
  Kind kind = Kind::kInt;
  Value default_value;
  std::string help;
  std::vector<std::string> choices;  // kChoice only
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  std::string group = "harness";
};

/// A SettingSpec in one call (keeps -Wmissing-field-initializers quiet at every declaration).
inline SettingSpec make_spec(std::string key, Kind kind, Value def, std::string help,
                             std::vector<std::string> choices = {},
                             double lo = -std::numeric_limits<double>::infinity(),
                             double hi = std::numeric_limits<double>::infinity(), std::string group = "harness") {
  SettingSpec s;
  s.key = std::move(key);
  s.kind = kind;
  s.default_value = std::move(def);
  s.help = std::move(help);
  s.choices = std::move(choices);
  s.min = lo;
  s.max = hi;
  s.group = std::move(group);
  return s;
}

/// The placeholder --help shows for a kind of setting.
inline const char* type_name(Kind k) {
  switch (k) {
    case Kind::kInt: return "INT";
    case Kind::kFloat: return "NUM";
    case Kind::kChoice: return "NAME";
    case Kind::kString: return "TEXT";
    case Kind::kSeeds: return "LIST";
  }
  return "TEXT";
}

/// `num_envs` -> `--num-envs`.
inline std::string flag_name(const std::string& key) {
  std::string f = "--" + key;
  for (char& c : f)
    if (c == '_') c = '-';
  return f;
}

/// Canonical text of a value (how --help shows defaults and how flags spell it).
inline std::string value_text(const Value& v) {
  if (const auto* i = std::get_if<std::int64_t>(&v)) return std::to_string(*i);
  if (const auto* d = std::get_if<double>(&v)) {
    std::ostringstream o;
    o.precision(9);
    o << *d;
    return o.str();
  }
  if (const auto* s = std::get_if<std::string>(&v)) return *s;
  std::string out;
  for (auto s : std::get<SeedList>(v)) out += (out.empty() ? "" : ",") + std::to_string(s);
  return out;
}

inline std::string allowed_text(const SettingSpec& s) {
  auto bound = [](double b) {
    std::ostringstream o;
    o.precision(9);
    o << b;
    return o.str();
  };
  auto range = [&]() {
    std::string r;
    if (std::isfinite(s.min) && std::isfinite(s.max)) r = " in [" + bound(s.min) + ", " + bound(s.max) + "]";
    else if (std::isfinite(s.min)) r = " >= " + bound(s.min);
    else if (std::isfinite(s.max)) r = " <= " + bound(s.max);
    return r;
  };
  switch (s.kind) {
    case Kind::kInt: return "an integer" + range() + ", 2e6 style accepted";
    case Kind::kFloat: return "a number" + range();
    case Kind::kChoice: {
      std::string c;
      for (const auto& x : s.choices) c += (c.empty() ? "" : ", ") + x;
      return "one of: " + c;
    }
    case Kind::kString: return "a non-empty UTF-8 string";
    case Kind::kSeeds: return "a list of non-negative integer seeds such as 0,1,2 or 0-9 (ranges inclusive)";
  }
  return "";
}

/// True when `s` is well-formed UTF-8 (config.json and the fingerprint are JSON, which holds only
/// UTF-8: a flag's bytes that are not would make writing them throw).
inline bool is_utf8(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const std::size_t n = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
    if (n == 0 || i + n > s.size()) return false;
    std::uint32_t cp = n == 1 ? c : c & (0x7F >> n);
    for (std::size_t k = 1; k < n; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      if ((b >> 6) != 0x2) return false;
      cp = (cp << 6) | (b & 0x3F);
    }
    // Overlong forms, UTF-16 surrogates and code points above U+10FFFF are not UTF-8.
    if ((n == 2 && cp < 0x80) || (n == 3 && cp < 0x800) || (n == 4 && cp < 0x10000) || (cp >= 0xD800 && cp <= 0xDFFF) ||
        cp > 0x10FFFF)
      return false;
    i += n;
  }
  return true;
}

/// Parses "0,1,2", "0-9", "0-2,7"; throws a message fragment on failure.
inline SeedList parse_seed_list(const std::string& text, const std::string& where) {
  SeedList out;
  std::set<std::uint64_t> seen;
  auto bad = [&](const std::string& why) {
    remarl::detail::fail("remarl-train: ", where, " 'seeds' = \"", text, "\" is invalid (", why,
                         "); expected a list of non-negative integer seeds such as 0,1,2 or 0-9 (ranges inclusive)");
  };
  auto number = [&](const std::string& t) -> std::uint64_t {
    if (t.empty() || t.find_first_not_of("0123456789") != std::string::npos) bad("'" + t + "' is not a seed");
    if (t.size() > 19) bad("'" + t + "' is too large");
    return std::stoull(t);
  };
  if (!text.empty() && text.back() == ',') bad("empty entry after the last comma");
  std::stringstream in(text);
  std::string part;
  while (std::getline(in, part, ',')) {
    while (!part.empty() && part.front() == ' ') part.erase(part.begin());
    while (!part.empty() && part.back() == ' ') part.pop_back();
    const auto dash = part.find('-');
    std::uint64_t lo, hi;
    if (dash == std::string::npos) {
      lo = hi = number(part);
    } else {
      lo = number(part.substr(0, dash));
      hi = number(part.substr(dash + 1));
      if (hi < lo) bad("range " + part + " is empty");
      if (hi - lo >= 100000) bad("range " + part + " has more than 100000 seeds");
    }
    for (std::uint64_t s = lo;; ++s) {
      if (!seen.insert(s).second) bad("seed " + std::to_string(s) + " appears twice");
      out.push_back(s);
      if (s == hi) break;
    }
  }
  if (out.empty()) bad("no seed given");
  return out;
}

/// Parses the JSON file `file` (`what` names it in errors: "config file"): a regular file of at
/// most 16 MiB holding valid JSON in which no object repeats a key (nlohmann::json would keep the
/// last one silently). Throws remarl::Error naming the file otherwise.
inline nlohmann::json read_json_file(const std::filesystem::path& file, const std::string& what) {
  std::error_code ec;
  const auto st = std::filesystem::status(file, ec);
  REMARL_CHECK(!ec && std::filesystem::exists(st), "remarl-train: cannot open ", what, " '", file.string(), "'",
               ec ? ": " + ec.message() : std::string(": no such file"));
  REMARL_CHECK(std::filesystem::is_regular_file(st), "remarl-train: ", what, " '", file.string(),
               "' is not a regular file", std::filesystem::is_directory(st) ? " (it is a directory)" : "",
               "; expected a JSON file");
  const auto size = std::filesystem::file_size(file, ec);
  REMARL_CHECK(!ec && size <= (16u << 20), "remarl-train: ", what, " '", file.string(), "' is ",
               ec ? std::string("unreadable") : std::to_string(size) + " bytes", ", expected a JSON file of at most 16 MiB");
  std::ifstream in(file, std::ios::binary);
  REMARL_CHECK(in.good(), "remarl-train: cannot open ", what, " '", file.string(), "'");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::set<std::string>> keys;  // one set per open object
  std::string duplicate;
  const auto check = [&](int, nlohmann::json::parse_event_t ev, nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (ev == E::object_start) keys.emplace_back();
    else if (ev == E::object_end && !keys.empty()) keys.pop_back();
    else if (ev == E::key && !keys.empty() && !keys.back().insert(parsed.get<std::string>()).second && duplicate.empty())
      duplicate = parsed.get<std::string>();
    return true;
  };
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text, check);
  } catch (const nlohmann::json::exception& e) {
    remarl::detail::fail("remarl-train: ", what, " '", file.string(), "' is not valid JSON: ", e.what());
  }
  REMARL_CHECK(duplicate.empty(), "remarl-train: ", what, " '", file.string(), "' gives key '", duplicate,
               "' twice; expected each setting once");
  return j;
}

/// The resolved value of every setting, set in order: defaults, then the config file, then flags.
/// Every `set_*` validates at once and throws remarl::Error naming the key, the value seen and
/// the allowed values, so bad input is rejected before any work starts.
class Settings {
 public:
  Settings() = default;
  explicit Settings(std::vector<SettingSpec> specs) : specs_(std::move(specs)) {
    for (std::size_t i = 0; i < specs_.size(); ++i) {
      REMARL_CHECK(index_.emplace(specs_[i].key, i).second, "remarl-train: setting '", specs_[i].key,
                   "' is declared twice");
      values_.push_back(specs_[i].default_value);
      set_.push_back(0);
    }
  }

  [[nodiscard]] const std::vector<SettingSpec>& specs() const noexcept { return specs_; }
  [[nodiscard]] bool has(const std::string& key) const { return index_.count(key) > 0; }
  [[nodiscard]] const SettingSpec& spec(const std::string& key) const { return specs_[find(key, "")]; }

  /// Sets `key` from text (a flag's argument); `where` names the source in errors.
  void set_text(const std::string& key, const std::string& text, const std::string& where) {
    const std::size_t i = find(key, where);
    values_[i] = parse(specs_[i], text, where);
    set_[i] = 1;
  }

  /// Sets `key` from a JSON value (a config file entry).
  void set_json(const std::string& key, const nlohmann::json& v, const std::string& where) {
    const std::size_t i = find(key, where);
    const SettingSpec& s = specs_[i];
    std::string text;
    if (s.kind == Kind::kSeeds && v.is_array()) {
      for (const auto& e : v) {
        if (!e.is_number_integer() || e.get<std::int64_t>() < 0)
          remarl::detail::fail("remarl-train: ", where, " '", key, "' = ", v.dump(), " is invalid; expected ",
                               allowed_text(s));
        text += (text.empty() ? "" : ",") + std::to_string(e.get<std::int64_t>());
      }
    } else if (v.is_string()) {
      text = v.get<std::string>();  // numbers may be strings too ("2e6")
    } else if (v.is_number_integer()) {
      text = std::to_string(v.get<std::int64_t>());
    } else if (v.is_number_float()) {
      std::ostringstream o;
      o.precision(17);
      o << v.get<double>();
      text = o.str();
    } else {
      remarl::detail::fail("remarl-train: ", where, " '", key, "' = ", v.dump(), " has the wrong JSON type; expected ",
                           allowed_text(s));
    }
    values_[i] = parse(s, text, where);
    set_[i] = 1;
  }

  /// Reads a JSON object of settings from `file`; unknown keys are errors listing the known ones.
  void load_json_file(const std::filesystem::path& file, const std::set<std::string>& ignored = {}) {
    load_json(read_json_file(file, "config file"), "config file '" + file.string() + "':", ignored);
  }

  void load_json(const nlohmann::json& j, const std::string& where, const std::set<std::string>& ignored = {}) {
    REMARL_CHECK(j.is_object(), "remarl-train: ", where, " must hold one JSON object of settings, got ",
                 j.type_name());
    for (const auto& [k, v] : j.items()) {
      if (ignored.count(k)) continue;
      set_json(k, v, where);
    }
  }

  [[nodiscard]] std::int64_t get_int(const std::string& key) const { return std::get<std::int64_t>(value(key)); }
  [[nodiscard]] double get_float(const std::string& key) const { return std::get<double>(value(key)); }
  [[nodiscard]] const std::string& get_string(const std::string& key) const {
    return std::get<std::string>(value(key));
  }
  /// A true/false choice as a bool. @throws remarl::Error when `key` is not a true/false choice.
  [[nodiscard]] bool get_bool(const std::string& key) const {
    const SettingSpec& s = spec(key);
    const bool boolean = s.kind == Kind::kChoice && s.choices.size() == 2 && s.choices[0] == "true" &&
                         s.choices[1] == "false";
    REMARL_CHECK(boolean, "remarl-train: setting '", key, "' is not a true/false choice");
    return get_string(key) == "true";
  }
  [[nodiscard]] const SeedList& get_seeds(const std::string& key) const { return std::get<SeedList>(value(key)); }
  [[nodiscard]] const Value& value(const std::string& key) const { return values_[find(key, "")]; }
  /// Overrides a value without parsing (for resolved defaults, e.g. k = 0 -> the algorithm's K).
  void put(const std::string& key, Value v) { values_[find(key, "")] = std::move(v); }
  /// True when a flag or a config file gave `key` (not a default, not `put`).
  [[nodiscard]] bool is_set(const std::string& key) const { return set_[find(key, "")] != 0; }

  /// Every setting as a JSON object (numbers as numbers, seeds as an array).
  [[nodiscard]] nlohmann::json to_json() const {
    nlohmann::json j = nlohmann::json::object();
    for (std::size_t i = 0; i < specs_.size(); ++i) {
      const Value& v = values_[i];
      if (const auto* a = std::get_if<std::int64_t>(&v)) j[specs_[i].key] = *a;
      else if (const auto* d = std::get_if<double>(&v)) j[specs_[i].key] = *d;
      else if (const auto* s = std::get_if<std::string>(&v)) j[specs_[i].key] = *s;
      else j[specs_[i].key] = std::get<SeedList>(v);
    }
    return j;
  }

 private:
  std::size_t find(const std::string& key, const std::string& where) const {
    const auto it = index_.find(key);
    if (it == index_.end()) {
      std::string known;
      for (const auto& s : specs_) known += (known.empty() ? "" : ", ") + s.key;
      remarl::detail::fail("remarl-train: ", where.empty() ? "" : where + " ", "unknown setting '", key,
                           "'; known settings: ", known);
    }
    return it->second;
  }

  static Value parse(const SettingSpec& s, const std::string& text, const std::string& where) {
    auto bad = [&](const std::string& extra = "") -> Value {
      remarl::detail::fail("remarl-train: ", where, " '", s.key, "' = \"", text, "\" is invalid", extra,
                           "; expected ", allowed_text(s));
    };
    switch (s.kind) {
      case Kind::kInt:
      case Kind::kFloat: {
        // Decimal only: strtod would also read hexadecimal ("0x10"), "inf", "nan" and leading spaces.
        if (text.empty() || text.find_first_not_of("0123456789+-.eE") != std::string::npos)
          return bad(" (not a decimal number)");
        char* end = nullptr;
        const double d = std::strtod(text.c_str(), &end);
        if (end != text.c_str() + text.size() || !std::isfinite(d)) return bad();
        if (d < s.min || d > s.max) return bad(" (out of range)");
        if (s.kind == Kind::kFloat) return d;
        if (d != std::floor(d) || std::fabs(d) > 9.0e15) return bad(" (not an integer)");
        return static_cast<std::int64_t>(d);
      }
      case Kind::kChoice:
        for (const auto& c : s.choices)
          if (c == text) return text;
        return bad();
      case Kind::kString:
        if (text.empty()) return bad();
        if (!is_utf8(text)) return bad(" (not UTF-8)");
        return text;
      case Kind::kSeeds: return parse_seed_list(text, where);
    }
    return bad();
  }

  std::vector<SettingSpec> specs_;
  std::vector<Value> values_;
  std::vector<char> set_;  ///< 1 where a flag or config file gave the value
  std::map<std::string, std::size_t> index_;
};

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_SETTINGS_HPP
