// remarl/envs/smax/world.hpp — SMAX options and the per-copy world: spawns, ticks, pushes.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_SMAX_WORLD_HPP
#define REMARL_ENVS_SMAX_WORLD_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/envs/smax/scenario.hpp"
#include "remarl/envs/smax/unit_types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// How the heuristic picks among the opponents it can shoot (specs/smax.md §7).
enum class SmaxAttackMode {
  kClosest,  ///< the closest shootable opponent (SMAX default)
  kRandom,   ///< a uniformly random shootable opponent
};

/// Options of the SMAX environment. Defaults are SMAX's (specs/smax.md §2, §5–7).
struct SmaxOptions {
  bool enemy_shoots = true;                              ///< false: the heuristic only moves
  SmaxAttackMode attack_mode = SmaxAttackMode::kClosest; ///< heuristic target choice
  bool walls_cause_death = true;      ///< a unit at x <= 0, y <= 0, x >= W or y >= H dies
  bool see_enemy_actions = true;      ///< ally obs show enemies' last move / attack features
  Index max_steps = 100;              ///< an episode is truncated after exactly this many env steps
  int ticks_per_step = 8;             ///< world ticks of 1/16 s per env step (8 = 0.5 s)
  float won_battle_bonus = 1.0f;      ///< reward added on the step the allies win
  bool auto_reset = true;             ///< reset an ended copy inside step (the concept's contract)
  /// Copy e draws from Rng::stream(seed, first_copy + e): these copies are copies
  /// [first_copy, first_copy + num_envs) of a larger batch split over ranks (RolloutShard).
  Index first_copy = 0;

  /// Throws remarl::Error on a setting out of range.
  void validate() const {
    REMARL_CHECK(max_steps >= 1, "remarl::SmaxOptions: max_steps is ", max_steps, ", expected >= 1");
    REMARL_CHECK(ticks_per_step >= 1, "remarl::SmaxOptions: ticks_per_step is ", ticks_per_step,
                 ", expected >= 1 (SMAX uses 8)");
    REMARL_CHECK(std::isfinite(won_battle_bonus), "remarl::SmaxOptions: won_battle_bonus is not finite");
    REMARL_CHECK(first_copy >= 0, "remarl::SmaxOptions: first_copy is ", first_copy, ", expected >= 0");
  }
};

/// One world tick lasts 1/16 s (SMAX's `time_per_step`).
inline constexpr float kSmaxTickSeconds = 1.0f / 16.0f;
/// Floats of one other-unit observation slot, and of the own-unit features.
inline constexpr Index kSmaxSlotSize = 13;
inline constexpr Index kSmaxOwnSize = 10;

namespace detail {

/// Raw views of one copy's arrays (structure of arrays, one entry per unit, allies first).
/// The environment owns the storage; a view is a handful of pointers, built per step.
struct SmaxCopy {
  int na = 0, ne = 0, n = 0;  ///< allies, enemies, all units
  float width = 0, height = 0;
  // Dynamic state.
  float *x, *y, *hp, *cd;
  float *move_x, *move_y;      ///< displacement per tick of this step's move (0 if none)
  float *dir_x, *dir_y;        ///< decoded unit move vector (obs features 3–4)
  float *attack_feat;          ///< decoded attack action / (|A| - 1) (obs feature 5)
  float *dmg, *push_x, *push_y, *hp_before;  ///< per-tick / per-step scratch
  // Per-unit constants (from the unit's type; set at spawn).
  float *speed_tick, *range2, *sight2, *inv_sight, *damage, *max_hp, *inv_max_hp, *radius, *base_cd,
      *inv_base_cd;
  // Heuristic memory (SMAX's default_target / last_attacked_enemy) and features scratch.
  float *home_x, *home_y, *feat;
  int *type, *target, *fired, *memory, *home_set, *scratch, *actions;
};

/// Fills unit u's per-type constants.
inline void smax_set_type(const SmaxCopy& c, int u, int type) noexcept {
  const SmaxUnitType& t = kSmaxUnitTypes[static_cast<std::size_t>(type)];
  c.type[u] = type;
  c.speed_tick[u] = t.speed * kSmaxTickSeconds;
  c.range2[u] = t.attack_range * t.attack_range;
  c.sight2[u] = t.sight_range * t.sight_range;
  c.inv_sight[u] = 1.0f / t.sight_range;
  c.damage[u] = t.damage;
  c.max_hp[u] = t.health;
  c.inv_max_hp[u] = 1.0f / t.health;
  c.radius[u] = t.radius;
  c.base_cd[u] = t.cooldown;
  c.inv_base_cd[u] = 1.0f / t.cooldown;
}

/// Clears unit u's decoded action (stop).
inline void smax_clear_action(const SmaxCopy& c, int u) noexcept {
  c.move_x[u] = c.move_y[u] = c.dir_x[u] = c.dir_y[u] = c.attack_feat[u] = 0.0f;
  c.target[u] = -1;
}

/// One simultaneous collision pass (specs/smax.md §5.5, Decision 6): every overlapping pair of
/// alive units moves apart by half the penetration each along the centre line; pushes from all
/// pairs add up; no clamp afterwards. Coincident units separate along x (lower id to -x).
inline void smax_push(const SmaxCopy& c) noexcept {
  const int n = c.n;
  int* hit = c.scratch;  // per-pair overlap flags of the current i
  for (int i = 0; i < n; ++i) c.push_x[i] = c.push_y[i] = 0.0f;
  for (int i = 0; i < n; ++i) {
    if (!(c.hp[i] > 0.0f)) continue;
    const float xi = c.x[i], yi = c.y[i], ri = c.radius[i];
    // Branch-free (vectorisable) overlap test of i against every later unit, then the few hits.
    int hits = 0;
    for (int j = i + 1; j < n; ++j) {
      const float dx = xi - c.x[j], dy = yi - c.y[j], rr = ri + c.radius[j];
      const int h = static_cast<int>(dx * dx + dy * dy < rr * rr) & static_cast<int>(c.hp[j] > 0.0f);
      hit[j] = h;
      hits += h;
    }
    for (int j = i + 1; hits > 0; ++j) {
      if (!hit[j]) continue;
      --hits;
      const float dx = xi - c.x[j], dy = yi - c.y[j], rr = ri + c.radius[j];
      const float d2 = dx * dx + dy * dy;
      if (d2 > 0.0f) {
        const float d = std::sqrt(d2);
        const float s = 0.5f * (rr - d) / d;  // half the penetration, per unit of (dx, dy)
        c.push_x[i] += s * dx;
        c.push_y[i] += s * dy;
        c.push_x[j] -= s * dx;
        c.push_y[j] -= s * dy;
      } else {
        c.push_x[i] -= 0.5f * rr;
        c.push_x[j] += 0.5f * rr;
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    c.x[i] += c.push_x[i];
    c.y[i] += c.push_y[i];
  }
}

/// One world tick of 1/16 s (specs/smax.md §5), every unit resolved from the start-of-tick state.
inline void smax_tick(const SmaxCopy& c, bool walls_cause_death, Rng& rng) noexcept {
  const int n = c.n;
  const float w = c.width, h = c.height;
  // 1–2. Shots: valid iff shooter and target alive, cooldown <= 0 and pre-move distance < range.
  //      A shot sets cd = base + U(-1/16, 2/16); otherwise cd -= 1/16 (no floor, Decision 2).
  for (int u = 0; u < n; ++u) {
    const int t = c.target[u];
    bool fire = false;
    if (t >= 0 && c.cd[u] <= 0.0f && c.hp[u] > 0.0f && c.hp[t] > 0.0f) {
      const float dx = c.x[t] - c.x[u], dy = c.y[t] - c.y[u];
      fire = dx * dx + dy * dy < c.range2[u];
    }
    if (fire) {
      c.dmg[t] += c.damage[u];
      c.cd[u] = c.base_cd[u] + kSmaxTickSeconds * (3.0f * rng.uniform_float() - 1.0f);
      c.fired[u] = t;
    } else {
      c.cd[u] -= kSmaxTickSeconds;
    }
  }
  // 1. Moves of the units alive at the start of the tick, clamped to the map.
  for (int u = 0; u < n; ++u) {
    const bool alive = c.hp[u] > 0.0f;
    const float nx = std::clamp(c.x[u] + c.move_x[u], 0.0f, w);
    const float ny = std::clamp(c.y[u] + c.move_y[u], 0.0f, h);
    c.x[u] = alive ? nx : c.x[u];
    c.y[u] = alive ? ny : c.y[u];
  }
  // 1, 3. Damage (overkill wasted, HP clamped at 0), then wall death at the border.
  for (int u = 0; u < n; ++u) {
    float hp = std::max(c.hp[u] - c.dmg[u], 0.0f);
    c.dmg[u] = 0.0f;
    if (walls_cause_death) {
      const bool wall = c.x[u] <= 0.0f || c.y[u] <= 0.0f || c.x[u] >= w || c.y[u] >= h;
      hp = wall ? 0.0f : hp;
    }
    c.hp[u] = hp;
  }
  // 4–5. alive = HP > 0 (a unit killed now still fired now); then the collision pass.
  smax_push(c);
}

/// Places and initialises every unit of a copy for a new episode (specs/smax.md §2).
inline void smax_spawn(const SmaxCopy& c, const SmaxScenario& s, Rng& rng) noexcept {
  const int na = c.na, ne = c.ne, n = c.n;
  const float w = c.width, h = c.height;
  auto noise = [&rng] { return 4.0f * rng.uniform_float() - 2.0f; };  // U(-2, 2)
  // Types.
  for (int u = 0; u < na; ++u) c.type[u] = s.ally_types[static_cast<std::size_t>(u)];
  for (int k = 0; k < ne; ++k) c.type[na + k] = s.enemy_types[static_cast<std::size_t>(k)];
  if (s.random_types) {
    for (int u = 0; u < na; ++u) c.type[u] = static_cast<int>(rng.below(kSmaxNumUnitTypes));
    for (int k = 0; k < ne; ++k)  // Decision 12: extra enemies draw their type too.
      c.type[na + k] = k < na ? c.type[k] : static_cast<int>(rng.below(kSmaxNumUnitTypes));
  }
  for (int u = 0; u < n; ++u) smax_set_type(c, u, c.type[u]);
  // Positions.
  if (s.spawn == SmaxSpawn::kLines) {
    for (int u = 0; u < n; ++u) {
      const float cx = u < na ? 0.25f * w : 0.75f * w;
      c.x[u] = cx + noise();
      c.y[u] = 0.5f * h + noise();
    }
  } else if (rng.below(2) == 0) {  // reflect
    for (int u = 0; u < na; ++u) {
      c.x[u] = 0.5f * w * rng.uniform_float();
      c.y[u] = h * rng.uniform_float();
    }
    for (int k = 0; k < ne; ++k) {
      if (k < na) {
        c.x[na + k] = w - c.x[k];
        c.y[na + k] = c.y[k];
      } else {
        c.x[na + k] = 0.5f * w + 0.5f * w * rng.uniform_float();
        c.y[na + k] = h * rng.uniform_float();
      }
    }
  } else {  // surround
    const bool allies_inside = rng.below(2) == 0;
    float t[4];
    for (float& tg : t) tg = rng.uniform_float();
    const float corner_x[4] = {0.0f, 0.0f, w, w}, corner_y[4] = {0.0f, h, 0.0f, h};
    for (int u = 0; u < n; ++u) {
      const bool inside = (u < na) == allies_inside;
      if (inside) {
        c.x[u] = 0.5f * w + noise();
        c.y[u] = 0.5f * h + noise();
      } else {
        const std::size_t g = static_cast<std::size_t>(rng.below(4));
        c.x[u] = t[g] * 0.5f * w + (1.0f - t[g]) * corner_x[g] + noise();
        c.y[u] = t[g] * 0.5f * h + (1.0f - t[g]) * corner_y[g] + noise();
      }
    }
  }
  for (int u = 0; u < n; ++u) {
    c.hp[u] = c.max_hp[u];
    c.cd[u] = 0.0f;
    c.dmg[u] = 0.0f;
    c.fired[u] = -1;
    c.memory[u] = -1;
    c.home_set[u] = 0;
    smax_clear_action(c, u);
  }
  smax_push(c);
}

/// Decodes the actions of one team into moves / targets (specs/smax.md §3).
/// `actions[k]` for unit k of the team: 0 = +y, 1 = +x, 2 = -y, 3 = -x, 4 = stop, 5 + j = attack
/// opponent j (allies: enemy j; enemies: ally j). The attack feature seen in ally observations is
/// SMAX's action id / (|A| - 1); for enemies SMAX's id is 5 + (n_allies - 1 - j) (reversed order).
inline void smax_apply_actions(const SmaxCopy& c, bool enemies, const int* actions) noexcept {
  static constexpr float kDx[4] = {0.0f, 1.0f, 0.0f, -1.0f}, kDy[4] = {1.0f, 0.0f, -1.0f, 0.0f};
  const int begin = enemies ? c.na : 0, end = enemies ? c.n : c.na;
  const int opp = enemies ? 0 : c.na, n_opp = enemies ? c.na : c.ne;
  const float inv_last = 1.0f / static_cast<float>(4 + n_opp);  // 1 / (|A| - 1)
  for (int u = begin; u < end; ++u) {
    const int a = actions[u - begin];
    smax_clear_action(c, u);
    if (!(c.hp[u] > 0.0f)) continue;
    if (a < 4) {
      c.dir_x[u] = kDx[a];
      c.dir_y[u] = kDy[a];
      c.move_x[u] = kDx[a] * c.speed_tick[u];
      c.move_y[u] = kDy[a] * c.speed_tick[u];
    } else if (a > 4) {
      const int j = a - 5;
      c.target[u] = opp + j;
      c.attack_feat[u] = static_cast<float>(enemies ? 5 + (n_opp - 1 - j) : a) * inv_last;
    }
  }
}

}  // namespace detail
}  // namespace remarl::envs

#endif  // REMARL_ENVS_SMAX_WORLD_HPP
