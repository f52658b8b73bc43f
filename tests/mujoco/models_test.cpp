// tests/mujoco/models_test.cpp — our MJCF models and MaMuJoCo partitions against specs/mamujoco.md.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <cmath>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "remarl/mujoco.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::envs::MujocoOptions;
using remarl::envs::MultiAgentMujoco;
namespace mj = remarl::envs::mujoco;

static_assert(remarl::ContinuousMultiAgentEnv<MultiAgentMujoco>);
static_assert(remarl::MultiAgentEnv<MultiAgentMujoco>);
static_assert(!remarl::DiscreteMultiAgentEnv<MultiAgentMujoco>);

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

int joint(const mjModel* m, const char* name) {
  const int id = mj_name2id(m, mjOBJ_JOINT, name);
  REQUIRE(id >= 0);
  return id;
}
int actuator(const mjModel* m, const char* name) {
  const int id = mj_name2id(m, mjOBJ_ACTUATOR, name);
  REQUIRE(id >= 0);
  return id;
}
void check_range(const mjModel* m, const char* name, double lo, double hi) {
  INFO("joint " << name);
  const int j = joint(m, name);
  CHECK(m->jnt_limited[j] == 1);
  CHECK(m->jnt_range[2 * j] == Approx(lo).margin(1e-9));
  CHECK(m->jnt_range[2 * j + 1] == Approx(hi).margin(1e-9));
}
void check_gear(const mjModel* m, const char* name, double gear) {
  INFO("actuator " << name);
  const int a = actuator(m, name);
  CHECK(m->actuator_gear[6 * a] == Approx(gear));
  CHECK(m->actuator_ctrllimited[a] == 1);
  CHECK(m->actuator_ctrlrange[2 * a] == -1.0);
  CHECK(m->actuator_ctrlrange[2 * a + 1] == 1.0);
  // The actuator drives the joint of the same name (agents are mapped by name).
  CHECK(m->actuator_trnid[2 * a] == joint(m, name));
}

}  // namespace

TEST_CASE("mujoco models: single-agent observation and action sizes match Gymnasium v5", "[env][mujoco][unit]") {
  // spec 1.4: HalfCheetah 17 / 6, Ant 105 / 8, Hopper 11 / 3, Walker2d 17 / 6, Swimmer 8 / 2.
  const std::vector<std::tuple<const char*, Index, int>> expected = {
      {"HalfCheetah-2x3", 17, 6}, {"Ant-2x4", 105, 8}, {"Hopper-3x1", 11, 3}, {"Walker2d-2x3", 17, 6}, {"Swimmer-2x1", 8, 2}};
  for (const auto& [task, state_dim, nu] : expected) {
    INFO(task);
    MultiAgentMujoco env(task, 1);
    CHECK(env.state_dim() == state_dim);
    CHECK(env.model()->nu == nu);
  }
}

TEST_CASE("mujoco models: timesteps, integrators, frame skips and dt follow spec 1.4", "[env][mujoco][unit]") {
  struct Row {
    const char* task;
    double timestep;
    int integrator, frame_skip;
    double dt;
  };
  for (const Row& r : {Row{"HalfCheetah-2x3", 0.01, mjINT_EULER, 5, 0.05}, Row{"Ant-2x4", 0.01, mjINT_RK4, 5, 0.05},
                       Row{"Hopper-3x1", 0.002, mjINT_RK4, 4, 0.008}, Row{"Walker2d-2x3", 0.002, mjINT_RK4, 4, 0.008},
                       Row{"Swimmer-2x1", 0.01, mjINT_RK4, 4, 0.04}}) {
    INFO(r.task);
    MultiAgentMujoco env(r.task, 1);
    CHECK(env.model()->opt.timestep == r.timestep);
    CHECK(env.model()->opt.integrator == r.integrator);
    CHECK(env.frame_skip() == r.frame_skip);
    CHECK(env.dt() == Approx(r.dt).epsilon(1e-12));
  }
  MultiAgentMujoco sw("Swimmer-2x1", 1);
  CHECK(sw.model()->opt.viscosity == 0.1);
  CHECK(sw.model()->opt.density == 4000.0);
}

TEST_CASE("mujoco models: HalfCheetah joint ranges, stiffness, damping, gears and total mass", "[env][mujoco][unit]") {
  MultiAgentMujoco env("HalfCheetah-2x3", 1);
  const mjModel* m = env.model();
  CHECK(m->nq == 9);
  CHECK(m->nv == 9);
  // spec 1.5 table: range, stiffness, damping, gear.
  struct Row {
    const char* name;
    double lo, hi, stiffness, damping, gear;
  };
  for (const Row& r : {Row{"bthigh", -.52, 1.05, 240, 6, 120}, Row{"bshin", -.785, .785, 180, 4.5, 90},
                       Row{"bfoot", -.4, .785, 120, 3, 60}, Row{"fthigh", -1, .7, 180, 4.5, 120},
                       Row{"fshin", -1.2, .87, 120, 3, 60}, Row{"ffoot", -.5, .5, 60, 1.5, 30}}) {
    check_range(m, r.name, r.lo, r.hi);
    check_gear(m, r.name, r.gear);
    const int j = joint(m, r.name);
    CHECK(m->jnt_stiffness[j] == r.stiffness);
    CHECK(m->dof_damping[m->jnt_dofadr[j]] == r.damping);
    CHECK(m->dof_armature[m->jnt_dofadr[j]] == Approx(0.1));
  }
  for (const char* root : {"rootx", "rootz", "rooty"}) {
    const int j = joint(m, root);
    CHECK(m->jnt_limited[j] == 0);
    CHECK(m->jnt_stiffness[j] == 0.0);
    CHECK(m->dof_armature[m->jnt_dofadr[j]] == 0.0);
  }
  double mass = 0.0;
  for (int b = 0; b < m->nbody; ++b) mass += m->body_mass[b];
  CHECK(mass == Approx(14.0));  // settotalmass="14"
}

TEST_CASE("mujoco models: Ant sizes, body ids, joint ranges, gears and actuator order", "[env][mujoco][unit]") {
  MultiAgentMujoco env("Ant-2x4", 1);
  const mjModel* m = env.model();
  CHECK(m->nq == 15);
  CHECK(m->nv == 14);
  CHECK(m->nbody == 14);
  // Body ids of spec 1.3: 1 torso; 2/5/8/11 leg roots; 3/6/9/12 aux_i; 4/7/10/13 ankle bodies.
  CHECK(mj_name2id(m, mjOBJ_BODY, "torso") == 1);
  const char* legs[4] = {"front_left_leg", "front_right_leg", "back_leg", "right_back_leg"};
  for (int i = 0; i < 4; ++i) {
    CHECK(mj_name2id(m, mjOBJ_BODY, legs[i]) == 2 + 3 * i);
    CHECK(mj_name2id(m, mjOBJ_BODY, ("aux_" + std::to_string(i + 1)).c_str()) == 3 + 3 * i);
    CHECK(mj_name2id(m, mjOBJ_BODY, ("ankle_body_" + std::to_string(i + 1)).c_str()) == 4 + 3 * i);
  }
  for (const char* hip : {"hip_1", "hip_2", "hip_3", "hip_4"}) {
    check_range(m, hip, -30 * kDeg, 30 * kDeg);
    check_gear(m, hip, 150);
  }
  check_range(m, "ankle_1", 30 * kDeg, 70 * kDeg);
  check_range(m, "ankle_2", -70 * kDeg, -30 * kDeg);
  check_range(m, "ankle_3", -70 * kDeg, -30 * kDeg);
  check_range(m, "ankle_4", 30 * kDeg, 70 * kDeg);
  for (const char* ankle : {"ankle_1", "ankle_2", "ankle_3", "ankle_4"}) check_gear(m, ankle, 150);
  // Actuator order hip_4, ankle_4, hip_1, ankle_1, hip_2, ankle_2, hip_3, ankle_3 (spec 1.2).
  const char* order[8] = {"hip_4", "ankle_4", "hip_1", "ankle_1", "hip_2", "ankle_2", "hip_3", "ankle_3"};
  for (int a = 0; a < 8; ++a) CHECK(std::string(mj_id2name(m, mjOBJ_ACTUATOR, a)) == order[a]);
  // qpos order: free joint (7) then hip_1, ankle_1, ..., hip_4, ankle_4.
  CHECK(m->jnt_qposadr[joint(m, "hip_1")] == 7);
  CHECK(m->jnt_qposadr[joint(m, "ankle_4")] == 14);
}

TEST_CASE("mujoco models: Hopper, Walker2d and Swimmer ranges, gears and frictions", "[env][mujoco][unit]") {
  {
    MultiAgentMujoco env("Hopper-3x1", 1);
    const mjModel* m = env.model();
    check_range(m, "thigh_joint", -150 * kDeg, 0);
    check_range(m, "leg_joint", -150 * kDeg, 0);
    check_range(m, "foot_joint", -45 * kDeg, 45 * kDeg);
    for (const char* a : {"thigh_joint", "leg_joint", "foot_joint"}) check_gear(m, a, 200);
    CHECK(m->qpos0[1] == 1.25);  // rootz ref 1.25: qpos[1] is the absolute height
    CHECK(m->geom_friction[3 * mj_name2id(m, mjOBJ_GEOM, "foot_geom")] == 2.0);
  }
  {
    MultiAgentMujoco env("Walker2d-2x3", 1);
    const mjModel* m = env.model();
    for (const char* j : {"thigh_joint", "leg_joint", "thigh_left_joint", "leg_left_joint"}) check_range(m, j, -150 * kDeg, 0);
    for (const char* j : {"foot_joint", "foot_left_joint"}) check_range(m, j, -45 * kDeg, 45 * kDeg);
    for (const char* a : {"thigh_joint", "leg_joint", "foot_joint", "thigh_left_joint", "leg_left_joint", "foot_left_joint"})
      check_gear(m, a, 100);
    CHECK(m->geom_friction[3 * mj_name2id(m, mjOBJ_GEOM, "foot_geom")] == 1.9);  // v5: both feet 1.9
    CHECK(m->geom_friction[3 * mj_name2id(m, mjOBJ_GEOM, "foot_left_geom")] == 1.9);
    CHECK(m->qpos0[1] == 1.25);
  }
  {
    MultiAgentMujoco env("Swimmer-2x1", 1);
    const mjModel* m = env.model();
    check_range(m, "motor1_rot", -100 * kDeg, 100 * kDeg);
    check_range(m, "motor2_rot", -100 * kDeg, 100 * kDeg);
    check_gear(m, "motor1_rot", 150);
    check_gear(m, "motor2_rot", 150);
  }
}

TEST_CASE("mujoco partitions: every actuator is driven by exactly one agent", "[env][mujoco][unit]") {
  for (const auto& task : mj::known_tasks()) {
    INFO(task);
    MultiAgentMujoco env(task, 1);
    const mjModel* m = env.model();
    std::map<int, int> count;
    Index max_len = 0;
    for (Index i = 0; i < env.num_agents(); ++i) {
      for (int a : env.agent_actuators(i)) ++count[a];
      max_len = std::max(max_len, env.agent_action_dim(i));
    }
    CHECK(static_cast<int>(count.size()) == m->nu);
    for (const auto& [a, c] : count) {
      CHECK(a >= 0);
      CHECK(a < m->nu);
      CHECK(c == 1);
    }
    CHECK(env.action_dim() == max_len);
    // Behaviour: a distinct value per (agent, row) lands in ctrl of exactly that actuator.
    Matrix actions = Matrix::Zero(env.action_dim(), env.num_agents());
    for (Index i = 0; i < env.num_agents(); ++i)
      for (Index j = 0; j < env.agent_action_dim(i); ++j) actions(j, i) = 0.01f * static_cast<float>(1 + 10 * i + j);
    env.step(actions);
    for (Index i = 0; i < env.num_agents(); ++i)
      for (Index j = 0; j < env.agent_action_dim(i); ++j)
        CHECK(env.data(0)->ctrl[env.agent_actuators(i)[static_cast<std::size_t>(j)]] ==
              Approx(0.01 * (1 + 10 * i + j)).epsilon(1e-6));
  }
}

TEST_CASE("mujoco partitions: agents map to the named actuators of spec 1.2", "[env][mujoco][unit]") {
  const auto names = [](const MultiAgentMujoco& env, Index i) {
    std::vector<std::string> out;
    for (int a : env.agent_actuators(i)) out.emplace_back(mj_id2name(env.model(), mjOBJ_ACTUATOR, a));
    return out;
  };
  using V = std::vector<std::string>;
  MultiAgentMujoco hc("HalfCheetah-2x3", 1);
  CHECK(names(hc, 0) == V{"bthigh", "bshin", "bfoot"});
  CHECK(names(hc, 1) == V{"fthigh", "fshin", "ffoot"});
  MultiAgentMujoco ant("Ant-2x4", 1);
  CHECK(names(ant, 0) == V{"hip_1", "ankle_1", "hip_2", "ankle_2"});
  CHECK(names(ant, 1) == V{"hip_3", "ankle_3", "hip_4", "ankle_4"});
  CHECK(ant.agent_actuators(0) == std::vector<int>{2, 3, 4, 5});  // bracketed indices of spec 1.2
  CHECK(ant.agent_actuators(1) == std::vector<int>{6, 7, 0, 1});
  MultiAgentMujoco antd("Ant-2x4d", 1);
  CHECK(names(antd, 0) == V{"hip_1", "ankle_1", "hip_4", "ankle_4"});
  CHECK(names(antd, 1) == V{"hip_2", "ankle_2", "hip_3", "ankle_3"});
  MultiAgentMujoco ant4("Ant-4x2", 1);
  CHECK(ant4.num_agents() == 4);
  CHECK(names(ant4, 3) == V{"hip_4", "ankle_4"});
  MultiAgentMujoco w("Walker2d-2x3", 1);
  CHECK(names(w, 1) == V{"thigh_left_joint", "leg_left_joint", "foot_left_joint"});
  MultiAgentMujoco hop("Hopper-3x1", 1);
  CHECK(hop.num_agents() == 3);
  CHECK(names(hop, 2) == V{"foot_joint"});
  MultiAgentMujoco hc6("HalfCheetah-6x1", 1);
  CHECK(hc6.num_agents() == 6);
  CHECK(hc6.action_dim() == 1);
}

TEST_CASE("mujoco obsk: observation sizes for k = 0, 1, 2 match hand counts", "[env][mujoco][unit]") {
  // Per agent (unpadded), with the v1 globals. Hand counts (spec 1.3 for k = 1):
  //  HalfCheetah-2x3: own 3 joints x (qpos, qvel) = 6; + 1 qpos per shell; + 5 globals.
  //  HalfCheetah-6x1: bthigh 2 (+ bshin, fthigh) (+ bfoot, fshin); bfoot 2 (+ bshin) (+ bthigh).
  //  Ant-2x4: own 8 + 7 bodies x 6 = 50; shell 1 = hip3, hip4; shell 2 = ankle3, ankle4; + 11.
  //  Ant-4x2: 4 + 4 bodies x 6 = 28; shell 1 = 3 hips; shell 2 = 3 ankles; + 11.
  //  Hopper-3x1: thigh 2 (+ leg) (+ foot) + 5; leg 2 (+ thigh, foot) + 5.
  //  Swimmer-2x1: qpos 1 + qvel [slider, rotor] 2 (+ other rotor) + 2 globals.
  struct Row {
    const char* task;
    int k;
    std::vector<Index> per_agent;
  };
  const std::vector<Row> rows = {
      {"HalfCheetah-2x3", 0, {11, 11}},         {"HalfCheetah-2x3", 1, {12, 12}},
      {"HalfCheetah-2x3", 2, {13, 13}},         {"HalfCheetah-6x1", 0, {7, 7, 7, 7, 7, 7}},
      {"HalfCheetah-6x1", 1, {9, 9, 8, 9, 9, 8}}, {"HalfCheetah-6x1", 2, {11, 10, 9, 11, 10, 9}},
      {"Ant-2x4", 0, {61, 61}},                 {"Ant-2x4", 1, {63, 63}},
      {"Ant-2x4", 2, {65, 65}},                 {"Ant-2x4d", 1, {63, 63}},
      {"Ant-4x2", 0, {39, 39, 39, 39}},         {"Ant-4x2", 1, {42, 42, 42, 42}},
      {"Ant-4x2", 2, {45, 45, 45, 45}},         {"Walker2d-2x3", 0, {11, 11}},
      {"Walker2d-2x3", 1, {12, 12}},            {"Walker2d-2x3", 2, {13, 13}},
      {"Hopper-3x1", 0, {7, 7, 7}},             {"Hopper-3x1", 1, {8, 9, 8}},
      {"Hopper-3x1", 2, {9, 9, 9}},             {"Swimmer-2x1", 0, {5, 5}},
      {"Swimmer-2x1", 1, {6, 6}},               {"Swimmer-2x1", 2, {6, 6}},
  };
  for (const Row& r : rows) {
    INFO(r.task << " k=" << r.k);
    MujocoOptions opt;
    opt.agent_obsk = r.k;
    MultiAgentMujoco env(r.task, 2, opt);
    REQUIRE(env.num_agents() == static_cast<Index>(r.per_agent.size()));
    Index max_dim = 0;
    for (Index i = 0; i < env.num_agents(); ++i) {
      CHECK(env.agent_obs_dim(i) == r.per_agent[static_cast<std::size_t>(i)]);
      max_dim = std::max(max_dim, r.per_agent[static_cast<std::size_t>(i)]);
    }
    CHECK(env.obs_dim() == max_dim);
    // Shorter agents are zero-padded at the end of their column.
    for (Index c = 0; c < env.observations().cols(); ++c) {
      const Index len = env.agent_obs_dim(c % env.num_agents());
      CHECK(env.observations().col(c).tail(max_dim - len).isZero(0.0f));
    }
  }
  // The original repository has no globals: HalfCheetah-2x3 at k = 1 has 7 values.
  MujocoOptions orig;
  orig.global_categories = false;
  MultiAgentMujoco hc("HalfCheetah-2x3", 1, orig);
  CHECK(hc.obs_dim() == 7);
}

TEST_CASE("mujoco obsk: HalfCheetah-2x3 at k = 1 holds the named joints in label order", "[env][mujoco][unit]") {
  MultiAgentMujoco env("HalfCheetah-2x3", 1);
  const mjModel* m = env.model();
  Matrix a = Matrix::Constant(env.action_dim(), 2, 0.3f);
  for (int s = 0; s < 5; ++s) env.step(a);  // non-trivial velocities
  const mjData* d = env.data(0);
  const auto qpos = [&](const char* j) { return static_cast<float>(d->qpos[m->jnt_qposadr[joint(m, j)]]); };
  const auto qvel = [&](const char* j) { return static_cast<float>(d->qvel[m->jnt_dofadr[joint(m, j)]]); };
  // Agent 0 = back leg: own nodes sorted by label (bfoot < bshin < bthigh), qpos then qvel; the
  // neighbour fthigh's qpos; globals: qpos rootz, rooty; qvel rootx, rootz, rooty.
  const std::vector<float> want0 = {qpos("bfoot"),  qvel("bfoot"),  qpos("bshin"), qvel("bshin"),
                                    qpos("bthigh"), qvel("bthigh"), qpos("fthigh"), qpos("rootz"),
                                    qpos("rooty"),  qvel("rootx"),  qvel("rootz"), qvel("rooty")};
  const std::vector<float> want1 = {qpos("ffoot"),  qvel("ffoot"),  qpos("fshin"), qvel("fshin"),
                                    qpos("fthigh"), qvel("fthigh"), qpos("bthigh"), qpos("rootz"),
                                    qpos("rooty"),  qvel("rootx"),  qvel("rootz"), qvel("rooty")};
  for (std::size_t k = 0; k < want0.size(); ++k) {
    CHECK(env.observations()(static_cast<Index>(k), 0) == want0[k]);
    CHECK(env.observations()(static_cast<Index>(k), 1) == want1[k]);
  }
  // The state is the single-agent v5 observation: qpos[1:] then qvel.
  for (int k = 0; k < 8; ++k) CHECK(env.state()(k, 0) == static_cast<float>(d->qpos[k + 1]));
  for (int k = 0; k < 9; ++k) CHECK(env.state()(8 + k, 0) == static_cast<float>(d->qvel[k]));
  CHECK(env.observation_labels(0).front() == "qpos bfoot");
  CHECK(env.observation_labels(0)[6] == "qpos fthigh");
}

TEST_CASE("mujoco env: bad input raises remarl::Error naming the problem", "[env][mujoco][unit]") {
  CHECK_THROWS_WITH(MultiAgentMujoco("HalfCheetah-9x9", 1), Catch::Contains("unknown task") && Catch::Contains("Ant-2x4"));
  CHECK_THROWS_AS(MultiAgentMujoco("Hopper-3x1", 0), remarl::Error);
  MultiAgentMujoco env("Hopper-3x1", 2);
  CHECK_THROWS_WITH(env.step(Matrix::Zero(3, 6)), Catch::Contains("actions has shape 3 x 6"));
  Matrix nan = Matrix::Zero(env.action_dim(), 6);
  nan(0, 0) = std::nanf("");
  CHECK_THROWS_WITH(env.step(nan), Catch::Contains("non-finite"));
  CHECK_THROWS_WITH(mj::load_model("<mujoco><worldbody><body><joint type=\"hinge\" range=\"0 1\"/></body></worldbody></mujoco",
                                   "bad.xml"),
                    Catch::Contains("bad.xml"));
}
