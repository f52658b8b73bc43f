// remarl/envs/smax/heuristic_enemy.hpp — SMAX's scripted opponent (HeuristicEnemySMAX).
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_SMAX_HEURISTIC_ENEMY_HPP
#define REMARL_ENVS_SMAX_HEURISTIC_ENEMY_HPP

#include <limits>

#include "remarl/core/abi.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/envs/smax/world.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs::detail {

/// The cardinal move (0 = +y, 1 = +x, 2 = -y, 3 = -x) with the largest dot product with
/// (dx, dy); ties go to the lowest index (specs/smax.md §7.2).
[[nodiscard]] inline int smax_cardinal(float dx, float dy) noexcept {
  const float dots[4] = {dy, dx, -dy, -dx};
  int best = 0;
  for (int k = 1; k < 4; ++k)
    if (dots[k] > dots[best]) best = k;
  return best;
}

/// Actions of one team's units chosen by the SMAX heuristic from the current state
/// (specs/smax.md §7, Decision 8). Writes one action per unit of the team into `out`, in the
/// team's own encoding (see smax_apply_actions): 5 + j attacks opponent j.
///
/// Per unit, from what it sees (alive opponents at distance < its sight range):
///  1. target: the remembered target if still shootable (distance < attack range), else the
///     closest shootable one (`kClosest`) or a uniform random one (`kRandom`); the memory
///     becomes that target, or -1 when nothing is shootable;
///  2. if `shoot` and there is a target: attack it;
///  3. else move towards a uniformly random visible opponent (re-drawn every call), or, when
///     none is visible, towards the default target: the reflection of the unit's position
///     through the map centre, fixed on the unit's first call of the episode.
/// Dead units stop. Randomness comes only from `rng`; memory lives in the copy's arrays.
inline void smax_heuristic(const SmaxCopy& c, bool enemies, bool shoot, SmaxAttackMode mode, Rng& rng,
                           int* out) noexcept {
  const int begin = enemies ? c.na : 0, end = enemies ? c.n : c.na;
  const int obegin = enemies ? 0 : c.na, oend = enemies ? c.na : c.n;
  int* visible = c.scratch;
  int* shootable = c.scratch + c.n;
  for (int u = begin; u < end; ++u) {
    int& action = out[u - begin];
    if (!(c.hp[u] > 0.0f)) {
      action = 4;
      c.memory[u] = -1;
      continue;
    }
    const float xu = c.x[u], yu = c.y[u], sight2 = c.sight2[u], range2 = c.range2[u];
    if (!c.home_set[u]) {  // default target = 2·centre - pos, set once per episode
      c.home_x[u] = c.width - xu;
      c.home_y[u] = c.height - yu;
      c.home_set[u] = 1;
    }
    int n_visible = 0, n_shootable = 0, closest = -1;
    bool memory_ok = false;
    float best = std::numeric_limits<float>::infinity();
    for (int j = obegin; j < oend; ++j) {
      if (!(c.hp[j] > 0.0f)) continue;
      const float dx = c.x[j] - xu, dy = c.y[j] - yu, d2 = dx * dx + dy * dy;
      if (!(d2 < sight2)) continue;
      visible[n_visible++] = j;
      if (!(d2 < range2)) continue;
      shootable[n_shootable++] = j;
      memory_ok = memory_ok || j == c.memory[u];
      if (d2 < best) {
        best = d2;
        closest = j;
      }
    }
    int target = -1;
    if (memory_ok) {
      target = c.memory[u];
    } else if (n_shootable > 0) {
      target = mode == SmaxAttackMode::kClosest
                   ? closest
                   : shootable[rng.below(static_cast<std::uint64_t>(n_shootable))];
    }
    c.memory[u] = target;
    if (shoot && target >= 0) {
      action = 5 + (target - obegin);
      continue;
    }
    float tx = c.home_x[u], ty = c.home_y[u];
    if (n_visible > 0) {
      const int j = visible[rng.below(static_cast<std::uint64_t>(n_visible))];
      tx = c.x[j];
      ty = c.y[j];
    }
    action = smax_cardinal(tx - xu, ty - yu);
  }
}

}  // namespace remarl::envs::detail

#endif  // REMARL_ENVS_SMAX_HEURISTIC_ENEMY_HPP
