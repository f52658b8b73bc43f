// remarl/envs/mujoco/multi_agent_mujoco.hpp — batched multi-agent MuJoCo (MaMuJoCo) environment.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_MUJOCO_MULTI_AGENT_MUJOCO_HPP
#define REMARL_ENVS_MUJOCO_MULTI_AGENT_MUJOCO_HPP

#include "remarl/core/abi.hpp"
#include "remarl/envs/mujoco/mujoco_model.hpp"  // <mujoco/mujoco.h>, load_model, ModelPtr/DataPtr

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/envs/mujoco/tasks.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// Settings of a MultiAgentMujoco; the defaults are Gymnasium v5 / Gymnasium-Robotics v1.
struct MujocoOptions {
  int agent_obsk = 1;              ///< k of the k-nearest-joints observation (0 = own joints only)
  bool global_categories = true;   ///< append the root's qpos/qvel (Gymnasium-Robotics v1); false = original MaMuJoCo
  int frame_skip = 0;              ///< physics steps per env step; 0 = the robot's v5 default
  double reset_noise_scale = -1.0; ///< < 0 = the robot's v5 default (0.1 or 5e-3)
  int max_episode_steps = 1000;    ///< time limit; reaching it is truncation, not termination
  /// Copy e draws its reset noise from Rng::stream(seed, first_copy + e): these copies are copies
  /// [first_copy, first_copy + num_envs) of a larger batch split over ranks (ShardedEnv).
  Index first_copy = 0;
};

/// The reward of one step of one copy, term by term (Gymnasium v5 `info["reward_*"]`).
/// `total = forward + healthy - ctrl_cost - contact_cost`.
struct MujocoRewardTerms {
  double forward = 0.0;       ///< forward_reward_weight · x_velocity
  double healthy = 0.0;       ///< healthy_reward if the step ended healthy (v5), else 0
  double ctrl_cost = 0.0;     ///< ctrl_cost_weight · Σ ctrl² (>= 0, subtracted)
  double contact_cost = 0.0;  ///< Ant: 5e-4 · Σ clip(cfrc_ext, -1, 1)² (>= 0, subtracted)
  double x_velocity = 0.0;    ///< (x_after − x_before) / dt of qpos[0] or of the torso's xpos
  double total = 0.0;         ///< the team reward every agent receives
};

/// Multi-Agent MuJoCo (Peng et al. 2021, "FACMAC"; Gymnasium-Robotics' MaMuJoCo v1): a
/// Gymnasium v5 locomotion robot whose actuators are split among agents, on real MuJoCo physics.
///
/// Batched: `num_envs` copies share one read-only mjModel and own one mjData each; copy `e`
/// draws its reset noise from `Rng::stream(seed, e)` only, and `step` runs the copies through
/// `parallel_for`, so results are bit-identical for any thread count. Copies that end reset
/// themselves (the concept's auto-reset). Nothing is allocated per step (MuJoCo works inside
/// the stack each mjData allocated once).
///
/// Layout (concepts/multi_agent_env.hpp): column `e * num_agents() + i` is agent `i` of copy
/// `e`. Agents whose obsk observation is shorter than `obs_dim()` (the maximum over agents, e.g.
/// HalfCheetah-6x1 or Hopper-3x1) are zero-padded at the end; agents with fewer actuators than
/// `action_dim()` ignore the trailing action rows. Actions in [-1, 1] are clamped and mapped
/// linearly onto each actuator's ctrlrange (all ±1 here, so ctrl = action).
///
/// Per step and copy: set ctrl; `frame_skip` × `mj_step`; `mj_rnePostConstraint` when cfrc_ext
/// is read (Ant); reward, termination and observation as Gymnasium v5. The state is the
/// single-agent v5 observation (for centralised critics and mixers).
/// @code
/// remarl::ThreadPool pool(2);
/// remarl::envs::MultiAgentMujoco env("HalfCheetah-2x3", 64, {}, &pool);
/// env.reset(42);
/// remarl::Matrix a = remarl::Matrix::Zero(env.action_dim(), env.num_envs() * env.num_agents());
/// env.step(a);  // env.rewards(), env.observations(), env.reward_terms()[e].forward, ...
/// @endcode
class MultiAgentMujoco {
 public:
  using Actions = Matrix;

  /// Builds the task (see `mujoco::known_tasks()`) with `num_envs` copies and resets them with
  /// seed 0. `pool` (not owned, may be null = serial) steps the copies in parallel.
  /// @throws remarl::Error for an unknown task, bad options, or a model that does not compile
  MultiAgentMujoco(std::string_view task, Index num_envs, const MujocoOptions& options = {},
                   ThreadPool* pool = nullptr)
      : spec_(mujoco::task_spec(task)), options_(options), pool_(pool) {
    REMARL_CHECK(num_envs >= 1, "remarl::MultiAgentMujoco: num_envs is ", num_envs, ", expected >= 1");
    REMARL_CHECK(options.agent_obsk >= 0, "remarl::MultiAgentMujoco: agent_obsk is ", options.agent_obsk,
                 ", expected >= 0 (0 = own joints only)");
    REMARL_CHECK(options.max_episode_steps >= 1, "remarl::MultiAgentMujoco: max_episode_steps is ",
                 options.max_episode_steps, ", expected >= 1");
    REMARL_CHECK(options.frame_skip >= 0, "remarl::MultiAgentMujoco: frame_skip is ", options.frame_skip,
                 ", expected >= 1 (or 0 for the robot's default)");
    REMARL_CHECK(options.first_copy >= 0, "remarl::MultiAgentMujoco: first_copy is ", options.first_copy,
                 ", expected >= 0");
    frame_skip_ = options.frame_skip > 0 ? options.frame_skip : spec_.robot.frame_skip;
    noise_scale_ = options.reset_noise_scale >= 0.0 ? options.reset_noise_scale : spec_.robot.reset_noise_scale;
    model_ = mujoco::load_model(spec_.robot.xml, std::string(spec_.robot.name) + ".xml");
    dt_ = model_->opt.timestep * frame_skip_;
    num_envs_ = num_envs;
    num_agents_ = static_cast<Index>(spec_.agents.size());
    build_actions();
    build_observations();
    build_state();
    x_body_ = spec_.robot.x_body.empty()
                  ? -1
                  : mujoco::id_of(model_.get(), mjOBJ_BODY, std::string(spec_.robot.x_body), kWhere);
    needs_rne_ = spec_.robot.obs_cfrc_ext || spec_.robot.contact_cost_weight > 0.0 || reads_cfrc_ext_;

    const Index cols = num_envs_ * num_agents_;
    obs_ = Matrix::Zero(obs_dim_, cols);
    final_obs_ = Matrix::Zero(obs_dim_, cols);
    state_ = Matrix::Zero(state_dim_, num_envs_);
    final_state_ = Matrix::Zero(state_dim_, num_envs_);
    final_qpos_ = MatrixD::Zero(model_->nq, num_envs_);
    rewards_ = Matrix::Zero(num_agents_, num_envs_);
    terminated_ = Flags::Zero(num_envs_);
    truncated_ = Flags::Zero(num_envs_);
    success_ = Flags::Zero(num_envs_);
    active_ = Flags::Ones(cols);
    terms_.assign(static_cast<std::size_t>(num_envs_), MujocoRewardTerms{});
    steps_.assign(static_cast<std::size_t>(num_envs_), 0);
    rngs_.assign(static_cast<std::size_t>(num_envs_), Rng(0));
    data_.reserve(static_cast<std::size_t>(num_envs_));
    for (Index e = 0; e < num_envs_; ++e) data_.push_back(mujoco::make_data(model_.get()));
    reset(0);
  }

  // ---- MultiAgentEnv -------------------------------------------------------------------------
  [[nodiscard]] Index num_envs() const noexcept { return num_envs_; }
  [[nodiscard]] Index num_agents() const noexcept { return num_agents_; }
  /// Rows of an agent's observation: the longest obsk observation over agents (others padded).
  [[nodiscard]] Index obs_dim() const noexcept { return obs_dim_; }
  /// Rows of the state: the single-agent v5 observation size (HalfCheetah 17, Ant 105, ...).
  [[nodiscard]] Index state_dim() const noexcept { return state_dim_; }
  /// Rows of an agent's action: the largest partition (others ignore trailing rows).
  [[nodiscard]] Index action_dim() const noexcept { return action_dim_; }

  /// Restarts every copy: copy `e` reseeds its noise stream with
  /// `Rng::stream(seed, options().first_copy + e)`.
  void reset(std::uint64_t seed) {
    parallel_for(pool_, num_envs_, [&](Index begin, Index end) {
      for (Index e = begin; e < end; ++e) {
        rngs_[static_cast<std::size_t>(e)] = Rng::stream(seed, static_cast<std::uint64_t>(options_.first_copy + e));
        reset_copy(e);
        write_outputs(e);
      }
    });
    rewards_.setZero();
    terminated_.setZero();
    truncated_.setZero();
    for (auto& t : terms_) t = MujocoRewardTerms{};
  }

  /// Advances every copy by one environment step (`frame_skip` physics steps).
  /// @param actions action_dim() × (num_envs·num_agents), entries in [-1, 1] (clamped)
  void step(const Actions& actions) {
    check_shape(actions, action_dim_, num_envs_ * num_agents_, "remarl::MultiAgentMujoco::step", "actions",
                "action_dim x (num_envs * num_agents)");
    check_finite(actions, "remarl::MultiAgentMujoco::step", "actions");
    parallel_for(pool_, num_envs_, [&](Index begin, Index end) {
      for (Index e = begin; e < end; ++e) step_copy(e, actions);
    });
  }

  [[nodiscard]] const Matrix& observations() const noexcept { return obs_; }
  [[nodiscard]] const Matrix& state() const noexcept { return state_; }
  [[nodiscard]] const Matrix& rewards() const noexcept { return rewards_; }
  [[nodiscard]] const Flags& terminated() const noexcept { return terminated_; }
  [[nodiscard]] const Flags& truncated() const noexcept { return truncated_; }
  /// Always zero: locomotion has no success event.
  [[nodiscard]] const Flags& success() const noexcept { return success_; }
  /// Always one: every agent acts at every step.
  [[nodiscard]] const Flags& agent_active() const noexcept { return active_; }
  [[nodiscard]] const Matrix& final_observations() const noexcept { return final_obs_; }
  [[nodiscard]] const Matrix& final_state() const noexcept { return final_state_; }
  /// Where a copy just ended, its qpos before the automatic reset (nq × num_envs; other
  /// columns are unspecified), e.g. to record or render the last frame of an episode.
  [[nodiscard]] const MatrixD& final_qpos() const noexcept { return final_qpos_; }

  // ---- MuJoCo specifics ----------------------------------------------------------------------
  /// The reward terms of the last step, one entry per copy.
  [[nodiscard]] const std::vector<MujocoRewardTerms>& reward_terms() const noexcept { return terms_; }
  /// Steps taken so far in each copy's current episode.
  [[nodiscard]] int episode_step(Index e) const { return steps_[static_cast<std::size_t>(e)]; }
  /// The task's description (robot constants, nodes, partition).
  [[nodiscard]] const mujoco::TaskSpec& task() const noexcept { return spec_; }
  [[nodiscard]] const MujocoOptions& options() const noexcept { return options_; }
  /// Seconds per env step: timestep × frame_skip.
  [[nodiscard]] double dt() const noexcept { return dt_; }
  [[nodiscard]] int frame_skip() const noexcept { return frame_skip_; }
  /// The shared model (read-only) and copy `e`'s data, for tests, recorders and benchmarks.
  [[nodiscard]] const mjModel* model() const noexcept { return model_.get(); }
  [[nodiscard]] const mjData* data(Index e) const { return data_[static_cast<std::size_t>(e)].get(); }
  /// Unpadded observation length and action count of agent `i`.
  [[nodiscard]] Index agent_obs_dim(Index i) const { return obs_offsets_[i + 1] - obs_offsets_[i]; }
  [[nodiscard]] Index agent_action_dim(Index i) const {
    return static_cast<Index>(actuators_[static_cast<std::size_t>(i)].size());
  }
  /// MuJoCo actuator ids driven by agent `i`, in its action-row order.
  [[nodiscard]] const std::vector<int>& agent_actuators(Index i) const {
    return actuators_[static_cast<std::size_t>(i)];
  }
  /// What each of agent `i`'s observation rows holds, e.g. "qpos bthigh", "cfrc_ext torso 3",
  /// "global qvel rootx" (padding rows are not listed).
  [[nodiscard]] std::vector<std::string> observation_labels(Index i) const {
    return {obs_labels_.begin() + obs_offsets_[i], obs_labels_.begin() + obs_offsets_[i + 1]};
  }
  /// Gymnasium v5's healthy rule of the robot on `d` (always true for HalfCheetah and Swimmer).
  [[nodiscard]] bool is_healthy(const mjData* d) const noexcept {
    const mjModel* m = model_.get();
    switch (spec_.robot.robot) {
      case mujoco::Robot::kAnt: {  // finite state and 0.2 <= torso z <= 1.0
        for (int k = 0; k < m->nq; ++k)
          if (!std::isfinite(d->qpos[k])) return false;
        for (int k = 0; k < m->nv; ++k)
          if (!std::isfinite(d->qvel[k])) return false;
        return d->qpos[2] >= 0.2 && d->qpos[2] <= 1.0;
      }
      case mujoco::Robot::kHopper: {  // z > 0.7, |angle| < 0.2, qpos[2:] and qvel in (-100, 100)
        for (int k = 2; k < m->nq; ++k)
          if (!(d->qpos[k] > -100.0 && d->qpos[k] < 100.0)) return false;
        for (int k = 0; k < m->nv; ++k)
          if (!(d->qvel[k] > -100.0 && d->qvel[k] < 100.0)) return false;
        return d->qpos[1] > 0.7 && d->qpos[2] > -0.2 && d->qpos[2] < 0.2;
      }
      case mujoco::Robot::kWalker2d:  // 0.8 < z < 2, -1 < angle < 1
        return d->qpos[1] > 0.8 && d->qpos[1] < 2.0 && d->qpos[2] > -1.0 && d->qpos[2] < 1.0;
      case mujoco::Robot::kHalfCheetah:
      case mujoco::Robot::kSwimmer:
        return true;
    }
    return true;
  }

 private:
  static constexpr const char* kWhere = "remarl::MultiAgentMujoco";
  enum Field : std::uint8_t { kQpos, kQvel, kCfrcExt };
  /// One observation entry: `field[index]` clipped to ±clip.
  struct Source {
    Field field;
    int index;
    double clip;
  };

  [[nodiscard]] static double read(const mjData* d, const Source& s) noexcept {
    const mjtNum* base = s.field == kQpos ? d->qpos : s.field == kQvel ? d->qvel : d->cfrc_ext;
    return std::clamp(static_cast<double>(base[s.index]), -s.clip, s.clip);
  }

  [[nodiscard]] int node_index(const std::string& label) const {
    for (std::size_t n = 0; n < spec_.nodes.size(); ++n)
      if (spec_.nodes[n].label == label) return static_cast<int>(n);
    remarl::detail::fail(kWhere, ": task ", spec_.name, " refers to an unknown node '", label, "'");
  }

  /// Resolves each agent's actuators by name and checks the partition covers every actuator once.
  void build_actions() {
    const mjModel* m = model_.get();
    std::vector<int> owner(static_cast<std::size_t>(m->nu), -1);
    action_dim_ = 0;
    for (std::size_t i = 0; i < spec_.agents.size(); ++i) {
      std::vector<int> acts;
      for (const auto& label : spec_.agents[i]) {
        const int a = mujoco::id_of(m, mjOBJ_ACTUATOR, spec_.nodes[node_index(label)].actuator, kWhere);
        REMARL_CHECK(owner[a] < 0, kWhere, ": task ", spec_.name, " gives actuator ", label, " to agents ", owner[a],
                     " and ", i, ", expected each actuator in exactly one agent");
        owner[a] = static_cast<int>(i);
        acts.push_back(a);
      }
      action_dim_ = std::max<Index>(action_dim_, static_cast<Index>(acts.size()));
      actuators_.push_back(std::move(acts));
    }
    for (int a = 0; a < m->nu; ++a)
      REMARL_CHECK(owner[a] >= 0, kWhere, ": task ", spec_.name, " leaves actuator '",
                   mj_id2name(m, mjOBJ_ACTUATOR, a), "' to no agent, expected each actuator in exactly one agent");
    ctrl_mid_.resize(static_cast<std::size_t>(m->nu));
    ctrl_half_.resize(static_cast<std::size_t>(m->nu));
    for (int a = 0; a < m->nu; ++a) {
      const bool limited = m->actuator_ctrllimited[a] != 0;
      const double lo = limited ? m->actuator_ctrlrange[2 * a] : -1.0;
      const double hi = limited ? m->actuator_ctrlrange[2 * a + 1] : 1.0;
      ctrl_mid_[static_cast<std::size_t>(a)] = 0.5 * (lo + hi);
      ctrl_half_[static_cast<std::size_t>(a)] = 0.5 * (hi - lo);
    }
  }

  /// obsk (MaMuJoCo): shell 0 = own nodes, shell d = unseen neighbours of shell d−1 over the
  /// hyperedges; each shell sorted by label; categories of distance d (the last list repeats);
  /// cfrc_ext bodies once per observation; then the globals (per category, then per node).
  void build_observations() {
    const mjModel* m = model_.get();
    const auto& nodes = spec_.nodes;
    const std::size_t nn = nodes.size();
    std::vector<std::vector<int>> adjacent(nn);
    for (const auto& edge : spec_.hyperedges)
      for (const auto& a : edge)
        for (const auto& b : edge)
          if (a != b) adjacent[static_cast<std::size_t>(node_index(a))].push_back(node_index(b));
    const auto by_label = [&](int a, int b) { return nodes[static_cast<std::size_t>(a)].label < nodes[static_cast<std::size_t>(b)].label; };
    obs_offsets_.assign(1, 0);
    obs_dim_ = 0;
    for (const auto& agent : spec_.agents) {
      std::vector<bool> seen(nn, false);
      std::vector<int> shell;
      for (const auto& label : agent) {
        shell.push_back(node_index(label));
        seen[static_cast<std::size_t>(shell.back())] = true;
      }
      std::vector<bool> body_seen(static_cast<std::size_t>(m->nbody), false);
      const Index start = static_cast<Index>(sources_.size());
      for (int d = 0; d <= options_.agent_obsk && !shell.empty(); ++d) {
        std::sort(shell.begin(), shell.end(), by_label);
        const auto& cats = spec_.local_categories[std::min<std::size_t>(static_cast<std::size_t>(d), spec_.local_categories.size() - 1)];
        for (int n : shell) {
          const auto& node = nodes[static_cast<std::size_t>(n)];
          const int jnt = mujoco::id_of(m, mjOBJ_JOINT, node.joint, kWhere);
          for (mujoco::Category c : cats) {
            if (c == mujoco::Category::kQpos) {
              add(kQpos, m->jnt_qposadr[jnt], kInf, label("qpos", node.joint));
            } else if (c == mujoco::Category::kQvel) {
              if (node.qvel_joints.empty()) {
                add(kQvel, m->jnt_dofadr[jnt], spec_.local_qvel_clip, label("qvel", node.joint));
              } else {
                for (const auto& j : node.qvel_joints)
                  add(kQvel, m->jnt_dofadr[mujoco::id_of(m, mjOBJ_JOINT, j, kWhere)], spec_.local_qvel_clip, label("qvel", j));
              }
            } else {
              reads_cfrc_ext_ = true;
              for (const auto& b : node.bodies) {
                const int body = mujoco::id_of(m, mjOBJ_BODY, b, kWhere);
                if (body_seen[static_cast<std::size_t>(body)]) continue;
                body_seen[static_cast<std::size_t>(body)] = true;
                for (int k = 0; k < 6; ++k) add(kCfrcExt, 6 * body + k, 1.0, label("cfrc_ext", b, k));
              }
            }
          }
        }
        std::vector<int> next;
        for (int n : shell)
          for (int nb : adjacent[static_cast<std::size_t>(n)])
            if (!seen[static_cast<std::size_t>(nb)]) {
              seen[static_cast<std::size_t>(nb)] = true;
              next.push_back(nb);
            }
        shell = std::move(next);
      }
      if (options_.global_categories) {
        for (const auto& g : spec_.globals) {
          const int jnt = mujoco::id_of(m, mjOBJ_JOINT, g.joint, kWhere);
          for (int k = g.qpos_begin; k < g.qpos_end; ++k)
            add(kQpos, m->jnt_qposadr[jnt] + k, kInf, label("global qpos", g.joint, g.qpos_end - g.qpos_begin > 1 ? k : -1));
        }
        for (const auto& g : spec_.globals) {
          const int jnt = mujoco::id_of(m, mjOBJ_JOINT, g.joint, kWhere);
          for (int k = g.qvel_begin; k < g.qvel_end; ++k)
            add(kQvel, m->jnt_dofadr[jnt] + k, spec_.global_qvel_clip, label("global qvel", g.joint, g.qvel_end - g.qvel_begin > 1 ? k : -1));
        }
      }
      const Index len = static_cast<Index>(sources_.size()) - start;
      obs_offsets_.push_back(static_cast<Index>(sources_.size()));
      obs_dim_ = std::max(obs_dim_, len);
    }
    REMARL_CHECK(obs_dim_ >= 1, kWhere, ": task ", spec_.name, " gives agents empty observations");
  }

  void add(Field f, int index, double clip, std::string text) {
    sources_.push_back({f, index, clip});
    obs_labels_.push_back(std::move(text));
  }
  /// "kind name" or "kind name k" (built by appending: GCC 12 warns falsely on `"a" + str`).
  [[nodiscard]] static std::string label(std::string_view kind, std::string_view name, int k = -1) {
    std::string out(kind);
    out.append(" ").append(name);
    if (k >= 0) out.append(" ").append(std::to_string(k));
    return out;
  }

  /// The single-agent v5 observation: qpos[skip:], clip(qvel), [clip(cfrc_ext[1:], -1, 1)].
  void build_state() {
    const mjModel* m = model_.get();
    for (int k = spec_.robot.obs_skip_qpos; k < m->nq; ++k) state_sources_.push_back({kQpos, k, kInf});
    for (int k = 0; k < m->nv; ++k) state_sources_.push_back({kQvel, k, spec_.robot.obs_qvel_clip});
    if (spec_.robot.obs_cfrc_ext)
      for (int k = 6; k < 6 * m->nbody; ++k) state_sources_.push_back({kCfrcExt, k, 1.0});
    state_dim_ = static_cast<Index>(state_sources_.size());
  }

  /// Gymnasium's x position: qpos[0], or the main body's world x (Ant).
  [[nodiscard]] double x_position(const mjData* d) const noexcept {
    return x_body_ >= 0 ? d->xpos[3 * x_body_] : d->qpos[0];
  }

  /// mj_resetData, then init + noise (qpos += U(±s); qvel += s·N(0,1) or U(±s)), then mj_forward.
  void reset_copy(Index e) {
    const mjModel* m = model_.get();
    mjData* d = data_[static_cast<std::size_t>(e)].get();
    Rng& rng = rngs_[static_cast<std::size_t>(e)];
    mj_resetData(m, d);
    const double s = noise_scale_;
    for (int k = 0; k < m->nq; ++k) d->qpos[k] = m->qpos0[k] + rng.uniform(-s, s);
    for (int k = 0; k < m->nv; ++k) d->qvel[k] = spec_.robot.normal_qvel_noise ? s * rng.normal() : rng.uniform(-s, s);
    mj_forward(m, d);
    steps_[static_cast<std::size_t>(e)] = 0;
  }

  /// Observations of every agent of copy `e` and its state, read from its mjData.
  void write_outputs(Index e) {
    const mjData* d = data_[static_cast<std::size_t>(e)].get();
    for (Index i = 0; i < num_agents_; ++i) {
      Scalar* col = obs_.col(e * num_agents_ + i).data();
      for (Index k = obs_offsets_[i]; k < obs_offsets_[i + 1]; ++k)
        col[k - obs_offsets_[i]] = static_cast<Scalar>(read(d, sources_[static_cast<std::size_t>(k)]));
    }
    Scalar* s = state_.col(e).data();
    for (std::size_t k = 0; k < state_sources_.size(); ++k) s[k] = static_cast<Scalar>(read(d, state_sources_[k]));
  }

  void step_copy(Index e, const Actions& actions) {
    const mjModel* m = model_.get();
    mjData* d = data_[static_cast<std::size_t>(e)].get();
    const auto& robot = spec_.robot;
    // Scatter each agent's action slice onto its actuators (MaMuJoCo), [-1, 1] -> ctrlrange.
    double ctrl_sq = 0.0;
    for (Index i = 0; i < num_agents_; ++i) {
      const auto& acts = actuators_[static_cast<std::size_t>(i)];
      const Scalar* a = actions.col(e * num_agents_ + i).data();
      for (std::size_t j = 0; j < acts.size(); ++j) {
        const auto u = static_cast<std::size_t>(acts[j]);
        const double ctrl = ctrl_mid_[u] + ctrl_half_[u] * std::clamp(static_cast<double>(a[j]), -1.0, 1.0);
        d->ctrl[u] = ctrl;
        ctrl_sq += ctrl * ctrl;
      }
    }
    const double x_before = x_position(d);
    for (int f = 0; f < frame_skip_; ++f) mj_step(m, d);
    if (needs_rne_) mj_rnePostConstraint(m, d);  // fills cfrc_ext (mj_step does not)
    const double x_after = x_position(d);

    MujocoRewardTerms& t = terms_[static_cast<std::size_t>(e)];
    t.x_velocity = (x_after - x_before) / dt_;
    t.forward = robot.forward_reward_weight * t.x_velocity;
    t.ctrl_cost = robot.ctrl_cost_weight * ctrl_sq;
    t.contact_cost = 0.0;
    if (robot.contact_cost_weight > 0.0) {
      double c = 0.0;
      for (int k = 0; k < 6 * m->nbody; ++k) {
        const double f = std::clamp(static_cast<double>(d->cfrc_ext[k]), -1.0, 1.0);
        c += f * f;
      }
      t.contact_cost = robot.contact_cost_weight * c;
    }
    const bool healthy = is_healthy(d);
    t.healthy = healthy ? robot.healthy_reward : 0.0;  // v5: paid only while healthy
    t.total = t.forward + t.healthy - t.ctrl_cost - t.contact_cost;
    rewards_.col(e).setConstant(static_cast<Scalar>(t.total));

    int& steps = steps_[static_cast<std::size_t>(e)];
    ++steps;
    const bool terminated = !healthy;
    const bool truncated = !terminated && steps >= options_.max_episode_steps;
    terminated_[e] = terminated ? 1 : 0;
    truncated_[e] = truncated ? 1 : 0;
    write_outputs(e);
    if (terminated || truncated) {
      final_obs_.middleCols(e * num_agents_, num_agents_) = obs_.middleCols(e * num_agents_, num_agents_);
      final_state_.col(e) = state_.col(e);
      for (int k = 0; k < m->nq; ++k) final_qpos_(k, e) = d->qpos[k];
      reset_copy(e);
      write_outputs(e);
    }
  }

  static constexpr double kInf = std::numeric_limits<double>::infinity();

  mujoco::TaskSpec spec_;
  MujocoOptions options_;
  ThreadPool* pool_;
  mujoco::ModelPtr model_;
  std::vector<mujoco::DataPtr> data_;
  std::vector<Rng> rngs_;
  std::vector<int> steps_;
  int frame_skip_ = 1;
  double noise_scale_ = 0.0;
  double dt_ = 0.0;
  int x_body_ = -1;
  bool needs_rne_ = false;
  bool reads_cfrc_ext_ = false;
  Index num_envs_ = 0, num_agents_ = 0, obs_dim_ = 0, state_dim_ = 0, action_dim_ = 0;
  std::vector<std::vector<int>> actuators_;
  std::vector<double> ctrl_mid_, ctrl_half_;
  std::vector<Source> sources_;            // all agents' observation entries, back to back
  std::vector<std::string> obs_labels_;    // parallel to sources_
  std::vector<Index> obs_offsets_;         // agent i owns sources_[offsets[i], offsets[i+1])
  std::vector<Source> state_sources_;
  Matrix obs_, final_obs_, state_, final_state_, rewards_;
  MatrixD final_qpos_;
  Flags terminated_, truncated_, success_, active_;
  std::vector<MujocoRewardTerms> terms_;
};

static_assert(ContinuousMultiAgentEnv<MultiAgentMujoco>,
              "remarl::MultiAgentMujoco must model ContinuousMultiAgentEnv (concepts/multi_agent_env.hpp)");

}  // namespace remarl::envs

#endif  // REMARL_ENVS_MUJOCO_MULTI_AGENT_MUJOCO_HPP
