// remarl/envs/mujoco/tasks.hpp — the MaMuJoCo tasks: robots, partitions, joint graphs, globals.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_MUJOCO_TASKS_HPP
#define REMARL_ENVS_MUJOCO_TASKS_HPP

#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/envs/mujoco/models.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs::mujoco {

/// @file
/// Plain data describing each multi-agent task (specs/mamujoco.md §1.2–1.4 and its Decisions):
/// which robot, its Gymnasium v5 constants, and the MaMuJoCo graph — nodes (one per actuated
/// joint), hyperedges, the partition of nodes among agents and the global observation. Every
/// joint, actuator and body is referred to by its MJCF name; `MultiAgentMujoco` resolves the
/// names with `mj_name2id` when it is built. Needs no MuJoCo header.

/// The five single-agent robots.
enum class Robot { kHalfCheetah, kAnt, kHopper, kWalker2d, kSwimmer };

/// What an obsk category reads for a node (MaMuJoCo `local_categories`).
enum class Category {
  kQpos,     ///< qpos of the node's joint (one value)
  kQvel,     ///< qvel of the node's joint (one value), or the node's `qvel_joints` override
  kCfrcExt,  ///< cfrc_ext (6 values) of each of the node's bodies, each body once per observation
};

/// Gymnasium v5 constants of one robot (spec §1.4).
struct RobotSpec {
  Robot robot;
  std::string_view name;           ///< "HalfCheetah", ...
  std::string_view xml;            ///< our MJCF (models.hpp)
  int frame_skip;                  ///< physics steps per environment step
  double forward_reward_weight;    ///< w_f of w_f · x_velocity
  double ctrl_cost_weight;         ///< w_c of w_c · Σ a²
  double healthy_reward;           ///< paid on each step that ends healthy (v5); 0 = none
  double contact_cost_weight;      ///< Ant: 5e-4 · Σ clip(cfrc_ext, -1, 1)²
  double reset_noise_scale;        ///< qpos += U(±scale); qvel as below
  bool normal_qvel_noise;          ///< qvel += scale · N(0,1) (HalfCheetah, Ant) instead of U(±scale)
  int obs_skip_qpos;               ///< single-agent obs starts at qpos[obs_skip_qpos]
  double obs_qvel_clip;            ///< single-agent obs clips qvel to ±this (Hopper, Walker2d: 10)
  bool obs_cfrc_ext;               ///< single-agent obs appends clip(cfrc_ext[1:], -1, 1) (Ant)
  std::string_view x_body;         ///< x velocity from this body's xpos (Ant torso); empty = qpos[0]
};

/// A node of the MaMuJoCo graph: one actuated joint.
struct NodeSpec {
  std::string label;                     ///< MaMuJoCo's label; shells are sorted by it
  std::string joint;                     ///< MJCF joint read by kQpos / kQvel
  std::string actuator;                  ///< MJCF actuator driven by this node
  std::vector<std::string> bodies = {};  ///< bodies read by kCfrcExt (Ant)
  std::vector<std::string> qvel_joints = {};  ///< if set, kQvel reads these joints' qvel instead
};

/// One global-observation node: a joint and the ranges of its qpos / qvel entries observed
/// (offsets inside the joint's own qpos / qvel block; an empty range observes nothing).
struct GlobalSpec {
  std::string joint;
  int qpos_begin, qpos_end, qvel_begin, qvel_end;
};

/// Everything that defines one multi-agent task, e.g. "HalfCheetah-2x3".
struct TaskSpec {
  std::string name;
  RobotSpec robot;
  std::vector<NodeSpec> nodes;
  std::vector<std::vector<std::string>> hyperedges;    ///< by label; members are all adjacent
  std::vector<std::vector<std::string>> agents;        ///< partition, by label, in action order
  std::vector<std::vector<Category>> local_categories; ///< per graph distance; the last repeats
  std::vector<GlobalSpec> globals;                     ///< Gymnasium-Robotics v1 ("qpos","qvel")
  double local_qvel_clip = std::numeric_limits<double>::infinity();   ///< Hopper: 10
  double global_qvel_clip = std::numeric_limits<double>::infinity();  ///< Hopper: 10
};

/// Gymnasium v5 constants of each robot (spec §1.4).
[[nodiscard]] inline RobotSpec robot_spec(Robot r) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  switch (r) {
    case Robot::kHalfCheetah:
      return {r, "HalfCheetah", kHalfCheetahXml, 5, 1.0, 0.1, 0.0, 0.0, 0.1, true, 1, kInf, false, ""};
    case Robot::kAnt:
      return {r, "Ant", kAntXml, 5, 1.0, 0.5, 1.0, 5e-4, 0.1, true, 2, kInf, true, "torso"};
    case Robot::kHopper:
      return {r, "Hopper", kHopperXml, 4, 1.0, 1e-3, 1.0, 0.0, 5e-3, false, 1, 10.0, false, ""};
    case Robot::kWalker2d:
      return {r, "Walker2d", kWalker2dXml, 4, 1.0, 1e-3, 1.0, 0.0, 5e-3, false, 1, 10.0, false, ""};
    case Robot::kSwimmer:
      return {r, "Swimmer", kSwimmerXml, 4, 1.0, 1e-4, 0.0, 0.0, 0.1, false, 2, kInf, false, ""};
  }
  remarl::detail::fail("remarl::mujoco::robot_spec: unknown robot");
}

/// The task names `task_spec` accepts.
[[nodiscard]] inline std::vector<std::string> known_tasks() {
  return {"HalfCheetah-2x3", "HalfCheetah-6x1", "Ant-2x4", "Ant-2x4d", "Ant-4x2",
          "Walker2d-2x3",    "Hopper-3x1",      "Swimmer-2x1"};
}

namespace detail {

/// Root globals of the planar robots: rootx qvel only (its qpos is suppressed), rootz and
/// rooty qpos + qvel: [qpos rootz, qpos rooty, qvel rootx, qvel rootz, qvel rooty].
inline std::vector<GlobalSpec> planar_globals() {
  return {{"rootx", 0, 0, 0, 1}, {"rootz", 0, 1, 0, 1}, {"rooty", 0, 1, 0, 1}};
}

inline std::vector<NodeSpec> ant_nodes() {
  std::vector<NodeSpec> nodes;
  const char* legs[4] = {"front_left_leg", "front_right_leg", "back_leg", "right_back_leg"};
  for (int i = 1; i <= 4; ++i) {
    const std::string s = std::to_string(i);
    // hip_i -> {torso, leg root}; ankle_i -> {leg root, aux_i, ankle body} (spec §1.3).
    nodes.push_back({"hip" + s, "hip_" + s, "hip_" + s, {"torso", legs[i - 1]}});
    nodes.push_back({"ankle" + s, "ankle_" + s, "ankle_" + s, {legs[i - 1], "aux_" + s, "ankle_body_" + s}});
  }
  return nodes;
}

}  // namespace detail

/// The full description of task `name` ("HalfCheetah-2x3", ... see `known_tasks()`).
/// @throws remarl::Error listing the known tasks when `name` is not one of them
[[nodiscard]] inline TaskSpec task_spec(std::string_view name) {
  using C = Category;
  const std::vector<std::vector<C>> planar_cats = {{C::kQpos, C::kQvel}, {C::kQpos}};
  TaskSpec t;
  t.name = std::string(name);
  if (name == "HalfCheetah-2x3" || name == "HalfCheetah-6x1") {
    t.robot = robot_spec(Robot::kHalfCheetah);
    for (const char* j : {"bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"}) t.nodes.push_back({j, j, j});
    t.hyperedges = {{"bfoot", "bshin"}, {"bshin", "bthigh"}, {"bthigh", "fthigh"},
                    {"fthigh", "fshin"}, {"fshin", "ffoot"}};
    if (name == "HalfCheetah-2x3")
      t.agents = {{"bthigh", "bshin", "bfoot"}, {"fthigh", "fshin", "ffoot"}};
    else
      t.agents = {{"bthigh"}, {"bshin"}, {"bfoot"}, {"fthigh"}, {"fshin"}, {"ffoot"}};
    t.local_categories = planar_cats;
    t.globals = detail::planar_globals();
  } else if (name == "Ant-2x4" || name == "Ant-2x4d" || name == "Ant-4x2") {
    t.robot = robot_spec(Robot::kAnt);
    t.nodes = detail::ant_nodes();
    t.hyperedges = {{"hip1", "ankle1"}, {"hip2", "ankle2"}, {"hip3", "ankle3"}, {"hip4", "ankle4"},
                    {"hip1", "hip2", "hip3", "hip4"}};
    if (name == "Ant-2x4")
      t.agents = {{"hip1", "ankle1", "hip2", "ankle2"}, {"hip3", "ankle3", "hip4", "ankle4"}};
    else if (name == "Ant-2x4d")
      t.agents = {{"hip1", "ankle1", "hip4", "ankle4"}, {"hip2", "ankle2", "hip3", "ankle3"}};
    else
      t.agents = {{"hip1", "ankle1"}, {"hip2", "ankle2"}, {"hip3", "ankle3"}, {"hip4", "ankle4"}};
    t.local_categories = {{C::kQpos, C::kQvel, C::kCfrcExt}, {C::kQpos}};
    t.globals = {{"root", 2, 7, 0, 6}};  // qpos[2:7] (z + quaternion), qvel[0:6]
  } else if (name == "Walker2d-2x3") {
    t.robot = robot_spec(Robot::kWalker2d);
    for (const char* j : {"thigh_joint", "leg_joint", "foot_joint", "thigh_left_joint", "leg_left_joint",
                          "foot_left_joint"})
      t.nodes.push_back({j, j, j});
    t.hyperedges = {{"foot_joint", "leg_joint"},           {"leg_joint", "thigh_joint"},
                    {"foot_left_joint", "leg_left_joint"}, {"leg_left_joint", "thigh_left_joint"},
                    {"thigh_joint", "thigh_left_joint"}};
    t.agents = {{"thigh_joint", "leg_joint", "foot_joint"}, {"thigh_left_joint", "leg_left_joint", "foot_left_joint"}};
    t.local_categories = planar_cats;
    t.globals = detail::planar_globals();
  } else if (name == "Hopper-3x1") {
    t.robot = robot_spec(Robot::kHopper);
    for (const char* j : {"thigh_joint", "leg_joint", "foot_joint"}) t.nodes.push_back({j, j, j});
    t.hyperedges = {{"foot_joint", "leg_joint"}, {"leg_joint", "thigh_joint"}};
    t.agents = {{"thigh_joint"}, {"leg_joint"}, {"foot_joint"}};
    t.local_categories = planar_cats;
    t.globals = detail::planar_globals();
    t.local_qvel_clip = 10.0;
    t.global_qvel_clip = 10.0;
  } else if (name == "Swimmer-2x1") {
    t.robot = robot_spec(Robot::kSwimmer);
    // v1's qvel category of a rotor is [slider velocity, rotor velocity] (spec §1.3); we read
    // the forward slider (slider1).
    t.nodes = {{"rot2", "motor1_rot", "motor1_rot", {}, {"slider1", "motor1_rot"}},
               {"rot3", "motor2_rot", "motor2_rot", {}, {"slider1", "motor2_rot"}}};
    t.hyperedges = {{"rot2", "rot3"}};
    t.agents = {{"rot2"}, {"rot3"}};
    t.local_categories = planar_cats;
    t.globals = {{"free_body_rot", 0, 1, 0, 1}};
  } else {
    std::string known;
    for (const auto& k : known_tasks()) known += (known.empty() ? "" : ", ") + k;
    remarl::detail::fail("remarl::MultiAgentMujoco: unknown task '", name, "'. Known tasks: ", known);
  }
  return t;
}

}  // namespace remarl::envs::mujoco

#endif  // REMARL_ENVS_MUJOCO_TASKS_HPP
