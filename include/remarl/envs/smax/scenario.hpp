// remarl/envs/smax/scenario.hpp — SMAX maps: unit lists, map size, spawn layout; a run-time registry.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_SMAX_SCENARIO_HPP
#define REMARL_ENVS_SMAX_SCENARIO_HPP

#include <map>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/envs/smax/unit_types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// How units are placed at every reset (specs/smax.md §2).
enum class SmaxSpawn {
  /// Allies at (W/4, H/2) + U(-2,2)^2, enemies at (3W/4, H/2) + U(-2,2)^2 (SMACv1-style maps).
  kLines,
  /// SMACv2's SurroundAndReflect: with probability 1/2 *reflect* (allies uniform in the left half,
  /// enemy i mirrored at (W - x_i, y_i), extra enemies uniform in the right half), otherwise
  /// *surround* (a fair coin picks the inside team, placed at the centre + U(-2,2)^2; each outside
  /// unit joins one of 4 groups, group g at t_g·centre + (1 - t_g)·corner_g, t_g ~ U(0,1), plus
  /// U(-2,2)^2 per unit).
  kSurroundOrReflect,
};

/// One map: which units fight, on how large a field, spawned how.
///
/// Allies are the learning agents (global unit ids 0..n_allies-1), enemies follow
/// (ids n_allies..n_allies+n_enemies-1). With `random_types` (SMACv2 maps), every reset draws
/// each ally's type uniformly over the 6 types, enemy i < n_allies copies ally i's type, and
/// extra enemies draw their own type (SMAX's "extra enemies stay marines" bug is not copied);
/// the lists then only fix the team sizes.
struct SmaxScenario {
  std::vector<int> ally_types;   ///< one SmaxUnitTypeId per ally
  std::vector<int> enemy_types;  ///< one SmaxUnitTypeId per enemy
  float width = 32.0f;           ///< map is [0, width] × [0, height]
  float height = 32.0f;
  SmaxSpawn spawn = SmaxSpawn::kLines;
  bool random_types = false;

  [[nodiscard]] Index n_allies() const noexcept { return static_cast<Index>(ally_types.size()); }
  [[nodiscard]] Index n_enemies() const noexcept { return static_cast<Index>(enemy_types.size()); }
  /// N, all units on the map.
  [[nodiscard]] Index n_units() const noexcept { return n_allies() + n_enemies(); }
  /// Length of one ally observation, 13·(N-1) + 10 (specs/smax.md §4).
  [[nodiscard]] Index obs_dim() const noexcept { return 13 * (n_units() - 1) + 10; }
  /// Length of the world state, 12·N (10 per unit, then N team flags and N type ids).
  [[nodiscard]] Index state_dim() const noexcept { return 12 * n_units(); }
  /// Ally actions: 4 moves, stop, one attack per enemy.
  [[nodiscard]] Index n_actions() const noexcept { return 5 + n_enemies(); }

  /// Throws remarl::Error naming the problem (empty team, unknown type id, bad map size).
  void validate(std::string_view name = "scenario") const {
    REMARL_CHECK(!ally_types.empty() && !enemy_types.empty(), "remarl::SmaxScenario '", name,
                 "': needs at least one ally and one enemy (got ", ally_types.size(), " allies and ",
                 enemy_types.size(), " enemies)");
    for (const auto* list : {&ally_types, &enemy_types})
      for (int t : *list)
        REMARL_CHECK(t >= 0 && t < kSmaxNumUnitTypes, "remarl::SmaxScenario '", name,
                     "': unit type id ", t, " is not a type (expected 0..", kSmaxNumUnitTypes - 1,
                     "; see SmaxUnitTypeId)");
    REMARL_CHECK(width > 4.0f && height > 4.0f, "remarl::SmaxScenario '", name, "': map size ",
                 width, " x ", height, " is too small (expected both > 4)");
    REMARL_CHECK(n_units() <= 4096, "remarl::SmaxScenario '", name, "': ", n_units(),
                 " units, expected at most 4096");
  }
};

namespace detail {

/// Builds a unit list from (count, type) runs, e.g. {{3, kStalker}, {5, kZealot}}.
inline std::vector<int> smax_units(std::initializer_list<std::pair<int, int>> runs) {
  std::vector<int> out;
  for (auto [count, type] : runs) out.insert(out.end(), static_cast<std::size_t>(count), type);
  return out;
}

inline std::map<std::string, SmaxScenario> smax_builtin_scenarios() {
  std::map<std::string, SmaxScenario> m;
  auto mirror = [&](const std::string& name, std::vector<int> units) { m[name] = {units, units}; };
  mirror("3m", smax_units({{3, kMarine}}));
  mirror("8m", smax_units({{8, kMarine}}));
  mirror("25m", smax_units({{25, kMarine}}));
  mirror("2s3z", smax_units({{2, kStalker}, {3, kZealot}}));
  mirror("3s5z", smax_units({{3, kStalker}, {5, kZealot}}));
  m["5m_vs_6m"] = {smax_units({{5, kMarine}}), smax_units({{6, kMarine}})};
  m["10m_vs_11m"] = {smax_units({{10, kMarine}}), smax_units({{11, kMarine}})};
  m["27m_vs_30m"] = {smax_units({{27, kMarine}}), smax_units({{30, kMarine}})};
  m["3s5z_vs_3s6z"] = {smax_units({{3, kStalker}, {5, kZealot}}), smax_units({{3, kStalker}, {6, kZealot}})};
  m["3s_vs_5z"] = {smax_units({{3, kStalker}}), smax_units({{5, kZealot}})};
  m["6h_vs_8z"] = {smax_units({{6, kHydralisk}}), smax_units({{8, kZealot}})};
  for (int n : {5, 10, 20}) {
    SmaxScenario s{smax_units({{n, kMarine}}), smax_units({{n, kMarine}})};
    s.spawn = SmaxSpawn::kSurroundOrReflect;
    s.random_types = true;
    m["smacv2_" + std::to_string(n) + "_units"] = s;
  }
  return m;
}

/// The process-wide registry: the 14 built-in maps plus user registrations (guarded by a mutex).
struct SmaxRegistry {
  std::mutex mutex;
  std::map<std::string, SmaxScenario> scenarios = smax_builtin_scenarios();
};
inline SmaxRegistry& smax_registry() {
  static SmaxRegistry registry;
  return registry;
}

}  // namespace detail

/// Names of every known map (built-in and registered), sorted.
[[nodiscard]] inline std::vector<std::string> smax_scenario_names() {
  auto& r = detail::smax_registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  std::vector<std::string> out;
  for (const auto& kv : r.scenarios) out.push_back(kv.first);
  return out;
}

/// The map called `name`. Unknown names throw remarl::Error listing the known ones.
[[nodiscard]] inline SmaxScenario smax_scenario(const std::string& name) {
  auto& r = detail::smax_registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  const auto it = r.scenarios.find(name);
  if (it == r.scenarios.end()) [[unlikely]] {
    std::string known;
    for (const auto& kv : r.scenarios) known += (known.empty() ? "" : ", ") + kv.first;
    ::remarl::detail::fail("remarl::Smax: unknown map '", name, "'. Known maps: ", known,
                 ". Add your own with remarl::envs::register_smax_scenario(name, scenario)");
  }
  return it->second;
}

/// Adds (or replaces) the map `name` at run time (SMAX's `register_scenario`, JaxMARL #88).
/// The scenario is validated first.
/// @code
/// remarl::envs::register_smax_scenario("2m_vs_1M", {.ally_types = {0, 0}, .enemy_types = {1}});
/// remarl::envs::Smax env("2m_vs_1M", 64);
/// @endcode
inline void register_smax_scenario(const std::string& name, SmaxScenario scenario) {
  REMARL_CHECK(!name.empty(), "remarl::register_smax_scenario: the map name is empty; give it a name");
  scenario.validate(name);
  auto& r = detail::smax_registry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.scenarios[name] = std::move(scenario);
}

}  // namespace remarl::envs

#endif  // REMARL_ENVS_SMAX_SCENARIO_HPP
