// remarl/envs/smax/smax.hpp — the batched SMAX-style StarCraft micromanagement environment.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_SMAX_SMAX_HPP
#define REMARL_ENVS_SMAX_SMAX_HPP

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <string>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/envs/smax/heuristic_enemy.hpp"
#include "remarl/envs/smax/scenario.hpp"
#include "remarl/envs/smax/unit_types.hpp"
#include "remarl/envs/smax/world.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// The two sides of a battle. Allies are the learning agents; enemies follow the heuristic.
enum class SmaxTeam { kAllies, kEnemies };

/// One unit's state, to read a copy or to build a test position by hand.
struct SmaxUnit {
  float x = 0, y = 0;     ///< position, map units
  float health = 0;       ///< hit points (<= 0: dead)
  float cooldown = 0;     ///< weapon cooldown in seconds (fires when <= 0)
  int type = kMarine;     ///< SmaxUnitTypeId
};

/// SMAX-style StarCraft micromanagement (JaxMARL's SMAX with HeuristicEnemySMAX; specs/smax.md),
/// batched: one object steps `num_envs` independent copies into preallocated matrices and
/// satisfies remarl::DiscreteMultiAgentEnv.
///
/// Agents are the allies (num_agents() = n_allies). One env step repeats each unit's action for
/// `ticks_per_step` = 8 ticks of 1/16 s, resolved simultaneously from the start-of-tick state.
///  - observation of ally i (obs_dim = 13·(N-1) + 10): for each other unit j (other allies by
///    increasing id, then enemies by increasing id) 13 floats, all zero unless both are alive and
///    dist < i's sight range: [health_j / max HP_j, (x_j - x_i, y_j - y_i) / sight_i, last move
///    vector of j (2), last attack action of j / (|A_j| - 1), clip(cd_j / base cd_j, 0, 1),
///    one-hot type (6)]; then 10 own features [health / max HP, x / W, y / H, clipped cd,
///    one-hot type (6)]. A dead ally's observation is zero.
///  - state (state_dim = 12·N): per unit [health / max HP, x / W, y / H, clipped cd, one-hot
///    type (6)] (zero if dead), then N team flags (0 ally, 1 enemy), then N type ids / 5.
///  - actions (n_actions = 5 + n_enemies): 0 = +y, 1 = +x, 2 = -y, 3 = -x, 4 = stop,
///    5 + k = attack enemy k. Masks: stop always; moves iff alive; attack k iff alive, enemy k
///    alive and dist < attack range.
///  - reward (shared by all allies): damage dealt this step / max HP, summed over enemies and
///    divided by n_enemies, plus `won_battle_bonus` when all enemies and not all allies are dead.
///  - an episode ends when a team is wiped out (terminated) or after max_steps (truncated);
///    success() = won (a draw, both teams dead, is not a win).
/// Copy e draws every random number from `Rng::stream(seed, e)`, so 1 and 2 threads give
/// bit-identical results. No heap allocation per step.
/// @code
/// remarl::ThreadPool pool(2);
/// remarl::envs::Smax env("3m", 64, {.attack_mode = remarl::envs::SmaxAttackMode::kClosest}, &pool);
/// env.reset(42);
/// remarl::VectorI actions = remarl::VectorI::Constant(env.num_envs() * env.num_agents(), 4);
/// env.step(actions);  // env.rewards(), env.observations(), env.action_masks(), ...
/// @endcode
class Smax {
 public:
  using Actions = VectorI;

  /// Builds `num_envs` copies of the map `map` (a built-in or registered name; an unknown name
  /// throws remarl::Error listing the known ones) and resets them with seed 0.
  /// @param pool threads that step copies in parallel; nullptr steps serially. Not owned.
  Smax(const std::string& map, Index num_envs, SmaxOptions options = {}, ThreadPool* pool = nullptr)
      : Smax(smax_scenario(map), num_envs, options, pool) {}

  /// Same, from a scenario object (validated).
  Smax(SmaxScenario scenario, Index num_envs, SmaxOptions options = {}, ThreadPool* pool = nullptr)
      : scenario_(std::move(scenario)), options_(options), pool_(pool) {
    scenario_.validate();
    options_.validate();
    REMARL_CHECK(num_envs >= 1, "remarl::Smax: num_envs is ", num_envs, ", expected >= 1");
    num_envs_ = num_envs;
    na_ = static_cast<int>(scenario_.n_allies());
    ne_ = static_cast<int>(scenario_.n_enemies());
    n_ = na_ + ne_;
    obs_dim_ = scenario_.obs_dim();
    state_dim_ = scenario_.state_dim();
    n_actions_ = scenario_.n_actions();
    // Per-copy blocks, each array padded to 16 floats (64 bytes) so copies never share a line.
    stride_ = (static_cast<Index>(n_) + 15) / 16 * 16;
    // The feature table has N rows of 13 floats plus one zero row.
    float_block_ = stride_ * kFloatFields + (kSmaxSlotSize * (n_ + 1) + 15) / 16 * 16;
    int_block_ = stride_ * kIntFields;
    floats_.assign(static_cast<std::size_t>(float_block_ * num_envs_), 0.0f);
    ints_.assign(static_cast<std::size_t>(int_block_ * num_envs_), 0);
    const Index agents = num_envs_ * na_;
    observations_.setZero(obs_dim_, agents);
    final_observations_.setZero(obs_dim_, agents);
    state_.setZero(state_dim_, num_envs_);
    final_state_.setZero(state_dim_, num_envs_);
    rewards_.setZero(na_, num_envs_);
    terminated_.setZero(num_envs_);
    truncated_.setZero(num_envs_);
    success_.setZero(num_envs_);
    agent_active_.setZero(agents);
    action_masks_.setZero(n_actions_, agents);
    steps_.assign(static_cast<std::size_t>(num_envs_), 0);
    obs_zeroed_.assign(static_cast<std::size_t>(agents), 0);
    rngs_.assign(static_cast<std::size_t>(num_envs_), Rng());
    ally_rngs_.assign(static_cast<std::size_t>(num_envs_), Rng());
    reset(0);
  }

  // ---- Sizes (HasBatchShape) ------------------------------------------------------------------
  [[nodiscard]] Index num_envs() const noexcept { return num_envs_; }
  /// The learning agents: the allies.
  [[nodiscard]] Index num_agents() const noexcept { return na_; }
  [[nodiscard]] Index obs_dim() const noexcept { return obs_dim_; }
  [[nodiscard]] Index state_dim() const noexcept { return state_dim_; }
  [[nodiscard]] Index n_actions() const noexcept { return n_actions_; }
  [[nodiscard]] Index n_allies() const noexcept { return na_; }
  [[nodiscard]] Index n_enemies() const noexcept { return ne_; }
  /// N = n_allies + n_enemies; unit ids 0..n_allies-1 are allies, the rest enemies.
  [[nodiscard]] Index n_units() const noexcept { return n_; }
  [[nodiscard]] const SmaxScenario& scenario() const noexcept { return scenario_; }
  [[nodiscard]] const SmaxOptions& options() const noexcept { return options_; }
  /// Changes the threads used by later calls (nullptr = serial). Results do not change.
  void set_thread_pool(ThreadPool* pool) noexcept { pool_ = pool; }

  // ---- Reset and step ---------------------------------------------------------------------------
  /// Restarts every copy; copy e draws from Rng::stream(seed, options().first_copy + e) from now on.
  void reset(std::uint64_t seed) {
    parallel_for(pool_, num_envs_, [&](Index begin, Index end) {
      for (Index e = begin; e < end; ++e) {
        rngs_[static_cast<std::size_t>(e)] = Rng::stream(seed, static_cast<std::uint64_t>(options_.first_copy + e));
        ally_rngs_[static_cast<std::size_t>(e)] = rngs_[static_cast<std::size_t>(e)].split(1);
        reset_copy_state(e);
        write_all_outputs(e);
        terminated_[e] = truncated_[e] = success_[e] = 0;
        rewards_.col(e).setZero();
      }
    });
  }

  /// Restarts copy e only, continuing its random stream (for `auto_reset = false`).
  void reset_copy(Index e) {
    check_copy(e, "reset_copy");
    reset_copy_state(e);
    write_all_outputs(e);
  }

  /// One env step of every copy: allies take `actions` (length num_envs·n_allies, column order
  /// e·n_allies + i), enemies follow the heuristic. Ended copies are reset (auto_reset).
  void step(const Actions& actions) { step_impl(actions, nullptr); }

  /// Same, with the enemies' actions given (length num_envs·n_enemies; 0–3 move, 4 stop,
  /// 5 + k attack ally k) instead of the heuristic: for self-play, scripted tests, learned enemies.
  void step(const Actions& actions, const VectorI& enemy_actions) {
    check_actions(enemy_actions, ne_, 5 + na_, "enemy_actions");
    step_impl(actions, &enemy_actions);
  }

  /// The heuristic's actions for `team` in every copy from the current state, written to `out`
  /// (resized to num_envs·team size; entries in that team's action encoding). For allies this
  /// gives ally actions (a scripted ally baseline; uses a separate stream Rng::stream(seed, e)
  /// .split(1) and its own memory); for enemies it advances the stream step() uses.
  void heuristic_actions(SmaxTeam team, VectorI& out) {
    const bool enemies = team == SmaxTeam::kEnemies;
    const int size = enemies ? ne_ : na_;
    if (out.size() != num_envs_ * size) out.resize(num_envs_ * size);
    parallel_for(pool_, num_envs_, [&](Index begin, Index end) {
      for (Index e = begin; e < end; ++e) {
        Rng& rng = enemies ? rngs_[static_cast<std::size_t>(e)] : ally_rngs_[static_cast<std::size_t>(e)];
        detail::smax_heuristic(view(e), enemies, enemies ? options_.enemy_shoots : true,
                               options_.attack_mode, rng, out.data() + e * size);
      }
    });
  }

  // ---- Outputs (HasBatchOutputs; layouts in concepts/multi_agent_env.hpp) ----------------------
  [[nodiscard]] const Matrix& observations() const noexcept { return observations_; }
  [[nodiscard]] const Matrix& state() const noexcept { return state_; }
  [[nodiscard]] const Matrix& rewards() const noexcept { return rewards_; }
  [[nodiscard]] const Flags& terminated() const noexcept { return terminated_; }
  [[nodiscard]] const Flags& truncated() const noexcept { return truncated_; }
  /// 1 where the copy just ended with a win (all enemies dead, at least one ally alive).
  [[nodiscard]] const Flags& success() const noexcept { return success_; }
  /// 1 for alive allies.
  [[nodiscard]] const Flags& agent_active() const noexcept { return agent_active_; }
  [[nodiscard]] const Matrix& final_observations() const noexcept { return final_observations_; }
  [[nodiscard]] const Matrix& final_state() const noexcept { return final_state_; }
  [[nodiscard]] const FlagMatrix& action_masks() const noexcept { return action_masks_; }

  // ---- Inspection and hand-built states (tests, replays) ---------------------------------------
  /// Unit u (0..N-1) of copy e.
  [[nodiscard]] SmaxUnit unit(Index e, Index u) const {
    check_unit(e, u, "unit");
    const Index b = e * float_block_;
    auto f = [&](int field) { return floats_[static_cast<std::size_t>(b + field * stride_ + u)]; };
    return {f(kX), f(kY), f(kHp), f(kCd), ints_[static_cast<std::size_t>(e * int_block_ + kType * stride_ + u)]};
  }
  /// Overwrites unit u of copy e (position, health, cooldown, type) and recomputes that copy's
  /// observations, state, masks and active flags. The unit's decoded action is cleared.
  void set_unit(Index e, Index u, const SmaxUnit& s) {
    check_unit(e, u, "set_unit");
    REMARL_CHECK(s.type >= 0 && s.type < kSmaxNumUnitTypes, "remarl::Smax::set_unit: type ", s.type,
                 " is not a unit type (expected 0..", kSmaxNumUnitTypes - 1, ")");
    const detail::SmaxCopy c = view(e);
    const int i = static_cast<int>(u);
    detail::smax_set_type(c, i, s.type);
    c.x[i] = s.x;
    c.y[i] = s.y;
    c.hp[i] = s.health;
    c.cd[i] = s.cooldown;
    detail::smax_clear_action(c, i);
    write_all_outputs(e);
  }
  /// The target (unit id) unit u last hit during the previous step of copy e, or -1.
  [[nodiscard]] int fired_target(Index e, Index u) const {
    check_unit(e, u, "fired_target");
    return ints_[static_cast<std::size_t>(e * int_block_ + kFired * stride_ + u)];
  }
  /// Env steps taken in copy e's current episode.
  [[nodiscard]] Index episode_step(Index e) const {
    check_copy(e, "episode_step");
    return steps_[static_cast<std::size_t>(e)];
  }

 private:
  // Float arrays of a copy block (each `stride_` long), then the 13·stride feature table.
  enum FloatField : int {
    kX, kY, kHp, kCd, kMoveX, kMoveY, kDirX, kDirY, kAttackFeat, kDmg, kPushX, kPushY, kHpBefore,
    kSpeedTick, kRange2, kSight2, kInvSight, kDamage, kMaxHp, kInvMaxHp, kRadius, kBaseCd,
    kInvBaseCd, kHomeX, kHomeY, kFloatFields
  };
  enum IntField : int { kType, kTarget, kFired, kMemory, kHomeSet, kScratch0, kScratch1, kActions, kIntFields };

  [[nodiscard]] detail::SmaxCopy view(Index e) const noexcept {
    // The view writes through const: the arrays are the object's mutable world state.
    float* f = const_cast<float*>(floats_.data()) + e * float_block_;
    int* k = const_cast<int*>(ints_.data()) + e * int_block_;
    auto F = [&](int field) { return f + field * stride_; };
    auto I = [&](int field) { return k + field * stride_; };
    detail::SmaxCopy c;
    c.na = na_;
    c.ne = ne_;
    c.n = n_;
    c.width = scenario_.width;
    c.height = scenario_.height;
    c.x = F(kX), c.y = F(kY), c.hp = F(kHp), c.cd = F(kCd), c.move_x = F(kMoveX), c.move_y = F(kMoveY);
    c.dir_x = F(kDirX), c.dir_y = F(kDirY), c.attack_feat = F(kAttackFeat), c.dmg = F(kDmg);
    c.push_x = F(kPushX), c.push_y = F(kPushY), c.hp_before = F(kHpBefore);
    c.speed_tick = F(kSpeedTick), c.range2 = F(kRange2), c.sight2 = F(kSight2), c.inv_sight = F(kInvSight);
    c.damage = F(kDamage), c.max_hp = F(kMaxHp), c.inv_max_hp = F(kInvMaxHp), c.radius = F(kRadius);
    c.base_cd = F(kBaseCd), c.inv_base_cd = F(kInvBaseCd), c.home_x = F(kHomeX), c.home_y = F(kHomeY);
    c.feat = F(kFloatFields);
    c.type = I(kType), c.target = I(kTarget), c.fired = I(kFired), c.memory = I(kMemory);
    c.home_set = I(kHomeSet), c.scratch = I(kScratch0), c.actions = I(kActions);
    return c;
  }

  void check_copy(Index e, const char* where) const {
    REMARL_CHECK(e >= 0 && e < num_envs_, "remarl::Smax::", where, ": copy ", e, " out of range (expected 0..",
                 num_envs_ - 1, ")");
  }
  void check_unit(Index e, Index u, const char* where) const {
    check_copy(e, where);
    REMARL_CHECK(u >= 0 && u < n_, "remarl::Smax::", where, ": unit ", u, " out of range (expected 0..", n_ - 1,
                 "; allies first, then enemies)");
  }
  void check_actions(const VectorI& a, int per_copy, Index n_act, const char* what) const {
    REMARL_CHECK(a.size() == num_envs_ * per_copy, "remarl::Smax::step: ", what, " has ", a.size(),
                 " entries, expected num_envs * ", per_copy, " = ", num_envs_ * per_copy);
    if (((a.array() < 0) || (a.array() >= static_cast<int>(n_act))).any()) [[unlikely]] {
      Index bad = 0;
      while (a[bad] >= 0 && a[bad] < n_act) ++bad;
      ::remarl::detail::fail("remarl::Smax::step: ", what, "[", bad, "] = ", a[bad], " is not an action (expected 0..",
                   n_act - 1, ": 0-3 move, 4 stop, 5+ attack)");
    }
  }

  void reset_copy_state(Index e) {
    detail::smax_spawn(view(e), scenario_, rngs_[static_cast<std::size_t>(e)]);
    steps_[static_cast<std::size_t>(e)] = 0;
  }

  void step_impl(const Actions& actions, const VectorI* enemy_actions) {
    check_actions(actions, na_, n_actions_, "actions");
    parallel_for(pool_, num_envs_, [&](Index begin, Index end) {
      for (Index e = begin; e < end; ++e)
        step_copy(e, actions.data() + e * na_, enemy_actions ? enemy_actions->data() + e * ne_ : nullptr);
    });
  }

  void step_copy(Index e, const int* ally_actions, const int* enemy_actions) {
    const detail::SmaxCopy c = view(e);
    Rng& rng = rngs_[static_cast<std::size_t>(e)];
    // Both teams decide from the start-of-step state.
    if (enemy_actions == nullptr) {
      detail::smax_heuristic(c, true, options_.enemy_shoots, options_.attack_mode, rng, c.actions);
      enemy_actions = c.actions;
    }
    detail::smax_apply_actions(c, false, ally_actions);
    detail::smax_apply_actions(c, true, enemy_actions);
    for (int u = 0; u < n_; ++u) {
      c.hp_before[u] = c.hp[u];
      c.fired[u] = -1;
    }
    for (int t = 0; t < options_.ticks_per_step; ++t) detail::smax_tick(c, options_.walls_cause_death, rng);
    // Reward: damage fraction dealt to enemies this step (walls count), / n_enemies, + win bonus.
    float damage = 0.0f;
    bool allies_alive = false, enemies_alive = false;
    for (int u = 0; u < na_; ++u) allies_alive = allies_alive || c.hp[u] > 0.0f;
    for (int u = na_; u < n_; ++u) {
      damage += (c.hp_before[u] - c.hp[u]) * c.inv_max_hp[u];
      enemies_alive = enemies_alive || c.hp[u] > 0.0f;
    }
    const bool won = !enemies_alive && allies_alive;
    const float reward = damage / static_cast<float>(ne_) + (won ? options_.won_battle_bonus : 0.0f);
    rewards_.col(e).setConstant(reward);
    Index& steps = steps_[static_cast<std::size_t>(e)];
    ++steps;
    const bool term = !allies_alive || !enemies_alive;
    const bool trunc = !term && steps >= options_.max_steps;  // exactly max_steps (Decision 4)
    terminated_[e] = term;
    truncated_[e] = trunc;
    success_[e] = won;
    if (term || trunc) {
      write_obs_state(c, final_observations_.data() + e * na_ * obs_dim_, final_state_.data() + e * state_dim_,
                      nullptr);
      if (options_.auto_reset) reset_copy_state(e);
    }
    write_all_outputs(e);
  }

  void write_all_outputs(Index e) {
    const detail::SmaxCopy c = view(e);
    write_obs_state(c, observations_.data() + e * na_ * obs_dim_, state_.data() + e * state_dim_,
                    obs_zeroed_.data() + e * na_);
    write_masks(c, e);
  }

  /// Observations of every ally of one copy (obs_dim × n_allies, column-major) and its state.
  /// `zeroed` (per ally, or nullptr) marks observation columns known to be all zeros already:
  /// a dead ally's column is cleared once, not on every step it stays dead.
  void write_obs_state(const detail::SmaxCopy& c, float* obs, float* state, std::uint8_t* zeroed) const noexcept {
    const int n = n_;
    // Observer-independent slot features (all but the relative position, indices 1–2).
    for (int j = 0; j < n; ++j) {
      float* f = c.feat + j * kSmaxSlotSize;
      const bool show_actions = j < na_ || options_.see_enemy_actions;
      f[0] = c.hp[j] * c.inv_max_hp[j];
      f[1] = f[2] = 0.0f;
      f[3] = show_actions ? c.dir_x[j] : 0.0f;
      f[4] = show_actions ? c.dir_y[j] : 0.0f;
      f[5] = show_actions ? c.attack_feat[j] : 0.0f;
      f[6] = std::clamp(c.cd[j] * c.inv_base_cd[j], 0.0f, 1.0f);
      for (int t = 0; t < kSmaxNumUnitTypes; ++t) f[7 + t] = c.type[j] == t ? 1.0f : 0.0f;
    }
    const float inv_w = 1.0f / c.width, inv_h = 1.0f / c.height;
    for (int i = 0; i < na_; ++i) {
      float* o = obs + static_cast<Index>(i) * obs_dim_;
      if (!(c.hp[i] > 0.0f)) {
        if (zeroed == nullptr || !zeroed[i]) std::fill_n(o, obs_dim_, 0.0f);
        if (zeroed) zeroed[i] = 1;
        continue;
      }
      if (zeroed) zeroed[i] = 0;
      const float xi = c.x[i], yi = c.y[i], sight2 = c.sight2[i], inv_sight = c.inv_sight[i];
      for (int j = 0; j < n; ++j) {
        if (j == i) continue;
        const float dx = c.x[j] - xi, dy = c.y[j] - yi;
        // Visible: the observer-independent features plus the relative position; else the
        // zero row kept after the table (one fixed-size copy either way, no memset call).
        const bool visible = c.hp[j] > 0.0f && dx * dx + dy * dy < sight2;
        std::memcpy(o, c.feat + (visible ? j : n) * kSmaxSlotSize, sizeof(float) * kSmaxSlotSize);
        o[1] = visible ? dx * inv_sight : 0.0f;
        o[2] = visible ? dy * inv_sight : 0.0f;
        o += kSmaxSlotSize;
      }
      const float* f = c.feat + i * kSmaxSlotSize;
      o[0] = f[0];
      o[1] = xi * inv_w;
      o[2] = yi * inv_h;
      o[3] = f[6];
      std::memcpy(o + 4, f + 7, sizeof(float) * kSmaxNumUnitTypes);
    }
    // Normalised world state (Decision 10).
    float* s = state;
    for (int u = 0; u < n; ++u, s += kSmaxOwnSize) {
      if (!(c.hp[u] > 0.0f)) {
        std::fill_n(s, kSmaxOwnSize, 0.0f);
        continue;
      }
      const float* f = c.feat + u * kSmaxSlotSize;
      s[0] = f[0];
      s[1] = c.x[u] * inv_w;
      s[2] = c.y[u] * inv_h;
      s[3] = f[6];
      std::memcpy(s + 4, f + 7, sizeof(float) * kSmaxNumUnitTypes);
    }
    for (int u = 0; u < n; ++u) *s++ = u < na_ ? 0.0f : 1.0f;
    for (int u = 0; u < n; ++u) *s++ = static_cast<float>(c.type[u]) / static_cast<float>(kSmaxNumUnitTypes - 1);
  }

  void write_masks(const detail::SmaxCopy& c, Index e) noexcept {
    for (int i = 0; i < na_; ++i) {
      const Index col = e * na_ + i;
      std::uint8_t* m = action_masks_.data() + col * n_actions_;
      const bool alive = c.hp[i] > 0.0f;
      agent_active_[col] = alive;
      m[0] = m[1] = m[2] = m[3] = alive;
      m[4] = 1;
      const float xi = c.x[i], yi = c.y[i], range2 = c.range2[i];
      for (int k = 0; k < ne_; ++k) {
        const int j = na_ + k;
        const float dx = c.x[j] - xi, dy = c.y[j] - yi;
        m[5 + k] = alive && c.hp[j] > 0.0f && dx * dx + dy * dy < range2;
      }
    }
  }

  SmaxScenario scenario_;
  SmaxOptions options_;
  ThreadPool* pool_ = nullptr;
  Index num_envs_ = 0, obs_dim_ = 0, state_dim_ = 0, n_actions_ = 0;
  int na_ = 0, ne_ = 0, n_ = 0;
  Index stride_ = 0, float_block_ = 0, int_block_ = 0;
  std::vector<float> floats_;
  std::vector<int> ints_;
  Matrix observations_, final_observations_, state_, final_state_, rewards_;
  Flags terminated_, truncated_, success_, agent_active_;
  FlagMatrix action_masks_;
  std::vector<Index> steps_;
  std::vector<std::uint8_t> obs_zeroed_;
  std::vector<Rng> rngs_, ally_rngs_;
};

}  // namespace remarl::envs

#endif  // REMARL_ENVS_SMAX_SMAX_HPP
