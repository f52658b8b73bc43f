// remarl/core/configure.hpp — Configure<C>: set a config's fields by name, in any order, then validate.
// SPDX-License-Identifier: MIT
#ifndef REMARL_CORE_CONFIGURE_HPP
#define REMARL_CORE_CONFIGURE_HPP

#include <type_traits>
#include <utility>

#include "remarl/core/abi.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Named setters for any aggregate config (PpoConfig, OffPolicyConfig, ValueBasedConfig, ...), so
/// that the order of the fields does not matter (designated initialisers must follow the
/// declaration order of ~40 fields):
/// @code
///   const auto cfg = remarl::Configure<remarl::PpoConfig>()
///                        .set(&remarl::PpoConfig::obs_dim, env.obs_dim())
///                        .set(&remarl::PpoConfig::num_agents, env.num_agents())
///                        .set(&remarl::PpoConfig::lr, 3e-4)
///                        .build();   // = the config, after its validate() when it has one
/// @endcode
/// A field is named by its member pointer (a typo does not compile); an arithmetic value converts
/// to the field's type as in an assignment (e.g. 3e-4 to a float lr), anything else is assigned.
template <class C>
class Configure {
 public:
  /// Starts from `base` (default: the config's defaults).
  explicit Configure(C base = C{}) : c_(std::move(base)) {}

  /// Sets one field.
  template <class M, class V>
  Configure& set(M C::*field, V&& value) & {
    assign(c_.*field, std::forward<V>(value));
    return *this;
  }
  template <class M, class V>
  Configure&& set(M C::*field, V&& value) && {
    assign(c_.*field, std::forward<V>(value));
    return std::move(*this);
  }

  /// The config, checked by its `validate()` (which throws remarl::Error naming the bad field)
  /// when it has one.
  [[nodiscard]] C build() const {
    if constexpr (requires(const C& c) { c.validate(); }) c_.validate();
    return c_;
  }

 private:
  template <class M, class V>
  static void assign(M& field, V&& value) {
    if constexpr (std::is_arithmetic_v<M> && std::is_arithmetic_v<std::decay_t<V>>) {
      field = static_cast<M>(value);
    } else {
      field = std::forward<V>(value);
    }
  }
  C c_;
};

}  // namespace remarl

#endif  // REMARL_CORE_CONFIGURE_HPP
