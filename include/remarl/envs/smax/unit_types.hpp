// remarl/envs/smax/unit_types.hpp — the six SMAX unit types and their per-type constants.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_SMAX_UNIT_TYPES_HPP
#define REMARL_ENVS_SMAX_UNIT_TYPES_HPP

#include <array>
#include <string_view>

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// Constants of one unit type, as in SMAX's constructor defaults (specs/smax.md §1).
///
/// Distances are in map units, times in seconds. Attack and sight ranges are compared
/// centre-to-centre with a strict `<`; the radius only matters for collision pushing.
/// There are no shields, armour, bonus damage or splash: shields are folded into `health`.
struct SmaxUnitType {
  std::string_view name;   ///< "marine", "marauder", ...
  char short_name;         ///< the letter used in map names: m M s Z z h
  float health;            ///< maximum (and initial) hit points
  float damage;            ///< hit points removed per shot
  float attack_range;      ///< a shot needs centre distance < attack_range
  float sight_range;       ///< a unit sees others at centre distance < sight_range
  float speed;             ///< map units per second
  float cooldown;          ///< base weapon cooldown in seconds (plus jitter after each shot)
  float radius;            ///< collision radius
};

/// Number of unit types (the length of every type one-hot in observations and state).
inline constexpr int kSmaxNumUnitTypes = 6;

/// Type ids, the index into `kSmaxUnitTypes`.
enum SmaxUnitTypeId : int {
  kMarine = 0,
  kMarauder = 1,
  kStalker = 2,
  kZealot = 3,
  kZergling = 4,
  kHydralisk = 5,
};

/// The type table (specs/smax.md §1), indexed by `SmaxUnitTypeId`.
inline constexpr std::array<SmaxUnitType, kSmaxNumUnitTypes> kSmaxUnitTypes{{
    {"marine", 'm', 45.0f, 9.0f, 5.0f, 9.0f, 3.15f, 0.61f, 0.375f},
    {"marauder", 'M', 125.0f, 10.0f, 6.0f, 10.0f, 2.25f, 1.07f, 0.5625f},
    {"stalker", 's', 160.0f, 13.0f, 6.0f, 10.0f, 4.13f, 1.87f, 0.625f},
    {"zealot", 'Z', 150.0f, 8.0f, 2.0f, 9.0f, 3.15f, 0.86f, 0.5f},
    {"zergling", 'z', 35.0f, 5.0f, 2.0f, 8.0f, 4.13f, 0.5f, 0.375f},
    {"hydralisk", 'h', 80.0f, 12.0f, 5.0f, 9.0f, 3.15f, 0.59f, 0.625f},
}};

/// The type id whose `short_name` is `c`, or -1.
[[nodiscard]] constexpr int smax_unit_type_from_letter(char c) noexcept {
  for (int t = 0; t < kSmaxNumUnitTypes; ++t)
    if (kSmaxUnitTypes[static_cast<std::size_t>(t)].short_name == c) return t;
  return -1;
}

}  // namespace remarl::envs

#endif  // REMARL_ENVS_SMAX_UNIT_TYPES_HPP
