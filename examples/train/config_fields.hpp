// examples/train/config_fields.hpp — remarl-train's typed mapping from settings to learner-config fields.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_CONFIG_FIELDS_HPP
#define REMARL_EXAMPLES_TRAIN_CONFIG_FIELDS_HPP

#include <cstdint>
#include <type_traits>

#include "settings.hpp"

namespace remarl_train {

/// One row of a family's table: the setting `key` sets one field of the learner config. The
/// field's type decides how the setting is read (`set_field`): a bool from a true/false choice
/// (Settings::get_bool), a floating-point field from a float setting, an integer field from an
/// integer setting; so a table holds no conversions and no string comparisons.
template <class Config>
struct ConfigField {
  const char* key;
  void (*set)(const Settings& s, const char* key, Config& c);
};

template <auto Member, class Config>
void set_field(const Settings& s, const char* key, Config& c) {
  using T = std::remove_cvref_t<decltype(c.*Member)>;
  if constexpr (std::is_same_v<T, bool>) {
    c.*Member = s.get_bool(key);
  } else if constexpr (std::is_floating_point_v<T>) {
    c.*Member = static_cast<T>(s.get_float(key));
  } else {
    static_assert(std::is_integral_v<T>, "a ConfigField's member must be a bool, a number or an integer");
    c.*Member = static_cast<T>(s.get_int(key));
  }
}

template <class M>
struct MemberOf;
template <class T, class C>
struct MemberOf<T C::*> {
  using type = C;
};

/// The row for setting `key` and config member `Member`: `field<&remarl::PpoConfig::lr>("lr")`.
template <auto Member>
constexpr ConfigField<typename MemberOf<decltype(Member)>::type> field(const char* key) {
  return {key, &set_field<Member, typename MemberOf<decltype(Member)>::type>};
}

/// Sets every row's field of `c` from `s`.
template <class Config, std::size_t N>
void apply_fields(const Settings& s, const ConfigField<Config> (&table)[N], Config& c) {
  for (const ConfigField<Config>& f : table) f.set(s, f.key, c);
}

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_CONFIG_FIELDS_HPP
