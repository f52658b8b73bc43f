// examples/common/mujoco_replay.hpp — multi-agent MuJoCo episodes as the JSON Lines tools/render_mujoco.py reads.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_COMMON_MUJOCO_REPLAY_HPP
#define REMARL_EXAMPLES_COMMON_MUJOCO_REPLAY_HPP

#include <nlohmann/json.hpp>

#include <algorithm>
#include <ostream>
#include <utility>
#include <string>
#include <vector>

#include "remarl/mujoco.hpp"

namespace remarl_examples {

/// @file
/// A replay is a model line (mujoco_model_header) and one frame per step (mujoco_frame), from
/// the reset state to the final one. Shared by `remarl-env mujoco:TASK --record` (a random
/// policy) and `remarl-train --play DIR --record` (a trained one).

/// The geometry the renderer needs: bodies and geoms (type, size, owning body).
inline nlohmann::json mujoco_model_header(const remarl::envs::MultiAgentMujoco& env) {
  const mjModel* m = env.model();
  nlohmann::json bodies = nlohmann::json::array(), geoms = nlohmann::json::array(), joints = nlohmann::json::array();
  for (int b = 0; b < m->nbody; ++b) {
    const char* name = mj_id2name(m, mjOBJ_BODY, b);
    bodies.push_back({{"name", name ? name : ""}, {"parent", m->body_parentid[b]}});
  }
  for (int g = 0; g < m->ngeom; ++g) {
    const char* name = mj_id2name(m, mjOBJ_GEOM, g);
    const int type = m->geom_type[g];
    const char* kind = type == mjGEOM_PLANE ? "plane" : type == mjGEOM_SPHERE ? "sphere" : type == mjGEOM_CAPSULE ? "capsule" : "other";
    geoms.push_back({{"name", name ? name : ""},
                     {"body", m->geom_bodyid[g]},
                     {"type", kind},
                     {"size", {m->geom_size[3 * g], m->geom_size[3 * g + 1], m->geom_size[3 * g + 2]}}});
  }
  for (int j = 0; j < m->njnt; ++j) {
    const char* name = mj_id2name(m, mjOBJ_JOINT, j);
    joints.push_back({{"name", name ? name : ""}, {"qposadr", m->jnt_qposadr[j]}});
  }
  return {{"type", "model"},  {"task", env.task().name}, {"robot", std::string(env.task().robot.name)},
          {"dt", env.dt()},   {"nq", m->nq},             {"bodies", bodies},
          {"geoms", geoms},   {"joints", joints}};
}

/// One frame: qpos, plus every geom's world centre and axis (capsule direction) computed from
/// that qpos by mj_kinematics on a scratch mjData.
inline nlohmann::json mujoco_frame(const mjModel* m, mjData* scratch, const double* qpos, long t, double reward, bool last) {
  std::copy(qpos, qpos + m->nq, scratch->qpos);
  mj_kinematics(m, scratch);
  nlohmann::json g = nlohmann::json::array();
  for (int k = 0; k < m->ngeom; ++k) {
    const double* p = scratch->geom_xpos + 3 * k;
    const double* r = scratch->geom_xmat + 9 * k;  // row-major; the geom's z axis is column 2
    g.push_back({p[0], p[1], p[2], r[2], r[5], r[8]});
  }
  return {{"type", "frame"}, {"t", t},         {"qpos", std::vector<double>(qpos, qpos + m->nq)},
          {"reward", reward}, {"done", last}, {"geoms", g}};
}

/// Plays one episode of copy 0 of `env` (already reset) with `act(observations, actions)` choosing
/// the actions (action_dim × num_agents) and writes it to `out`: the model line, then one frame per
/// step from the reset state to the terminal or truncated one. Returns {frames, return}.
template <class Act>
std::pair<long, double> write_mujoco_episode(remarl::envs::MultiAgentMujoco& env, std::ostream& out, Act&& act) {
  const mjModel* m = env.model();
  remarl::envs::mujoco::DataPtr scratch = remarl::envs::mujoco::make_data(m);
  out << mujoco_model_header(env).dump() << '\n';
  out << mujoco_frame(m, scratch.get(), env.data(0)->qpos, 0, 0.0, false).dump() << '\n';
  remarl::Matrix actions(env.action_dim(), env.num_agents());
  double total = 0.0;
  long t = 0;
  for (;;) {
    act(env.observations(), actions);
    env.step(actions);
    ++t;
    const double r = env.rewards()(0, 0);
    total += r;
    const bool last = env.terminated()[0] || env.truncated()[0];
    const double* q = last ? env.final_qpos().col(0).data() : env.data(0)->qpos;
    out << mujoco_frame(m, scratch.get(), q, t, r, last).dump() << '\n';
    if (last) break;
  }
  return {t + 1, total};
}

}  // namespace remarl_examples

#endif  // REMARL_EXAMPLES_COMMON_MUJOCO_REPLAY_HPP
