// tests/mujoco/dynamics_test.cpp — rollouts: termination, truncation, rewards, contacts, batching.
// SPDX-License-Identifier: MIT
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "alloc_counter.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/mujoco.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::Rng;
using remarl::envs::MujocoOptions;
using remarl::envs::MultiAgentMujoco;

namespace {

Matrix random_actions(const MultiAgentMujoco& env, Rng& rng) {
  Matrix a(env.action_dim(), env.num_envs() * env.num_agents());
  for (Index k = 0; k < a.size(); ++k) a.data()[k] = static_cast<float>(rng.uniform(-1.0, 1.0));
  return a;
}

}  // namespace

TEST_CASE("mujoco HalfCheetah: zero actions stay upright, never terminate and truncate at 1000", "[env][mujoco]") {
  MultiAgentMujoco env("HalfCheetah-2x3", 2);
  env.reset(3);
  const Matrix zero = Matrix::Zero(env.action_dim(), 4);
  const mjModel* m = env.model();
  const int torso = mj_name2id(m, mjOBJ_BODY, "torso");
  double max_tilt = 0.0, min_torso_z = 1e9;
  for (int t = 1; t <= 1000; ++t) {
    const mjData* d = env.data(0);
    env.step(zero);
    for (Index e = 0; e < 2; ++e) {
      REQUIRE(env.terminated()[e] == 0);
      REQUIRE(env.truncated()[e] == (t == 1000 ? 1 : 0));
    }
    if (t < 1000) {
      max_tilt = std::max(max_tilt, std::abs(d->qpos[2]));  // rooty
      min_torso_z = std::min(min_torso_z, d->xpos[3 * torso + 2]);
      CHECK(env.episode_step(0) == t);
      // Zero actions: the control cost is exactly 0 and the reward is the forward term.
      REQUIRE(env.reward_terms()[0].ctrl_cost == 0.0);
      REQUIRE(env.reward_terms()[0].total == env.reward_terms()[0].forward);
    }
  }
  CHECK(max_tilt < 0.5);      // upright: the torso's pitch never goes near a flip
  CHECK(min_torso_z > 0.2);   // and it does not lie on the floor
  CHECK(env.episode_step(0) == 0);  // auto-reset after truncation
  // The final state shows the truncated step, not the reset.
  CHECK(env.final_state().col(0) != env.state().col(0));
}

TEST_CASE("mujoco Hopper: a falling hopper terminates exactly by the v5 healthy rules", "[env][mujoco]") {
  MultiAgentMujoco env("Hopper-3x1", 8);
  env.reset(11);
  Rng rng(5);
  int terminations = 0;
  for (int t = 0; t < 400; ++t) {
    const Matrix a = random_actions(env, rng);
    env.step(a);
    for (Index e = 0; e < env.num_envs(); ++e) {
      // Recompute the rule from the state (qpos[1:], clip(qvel, ±10)) independently of the env:
      // z = qpos[1] > 0.7 and |angle = qpos[2]| < 0.2 (qpos[2:] and qvel within ±100 hold here).
      const bool ended = env.terminated()[e] != 0;
      const Matrix& s = ended ? env.final_state() : env.state();
      const double z = s(0, e), angle = s(1, e);
      const bool healthy_by_hand = z > 0.7 && angle > -0.2 && angle < 0.2;
      INFO("copy " << e << " step " << t << " z " << z << " angle " << angle);
      // float rounding of the state can only matter within 1e-6 of a threshold
      if (std::abs(z - 0.7) > 1e-5 && std::abs(std::abs(angle) - 0.2) > 1e-5) REQUIRE(ended == !healthy_by_hand);
      // v5 pays the healthy reward of 1 only on healthy steps.
      REQUIRE(env.reward_terms()[static_cast<std::size_t>(e)].healthy == (ended ? 0.0 : 1.0));
      terminations += ended ? 1 : 0;
      if (ended) {
        CHECK(env.truncated()[e] == 0);
        CHECK(env.episode_step(e) == 0);
      }
    }
  }
  CHECK(terminations >= 8);  // random hoppers fall within a few dozen steps
}

TEST_CASE("mujoco Walker2d: termination follows 0.8 < z < 2 and |angle| < 1", "[env][mujoco]") {
  MultiAgentMujoco env("Walker2d-2x3", 4);
  Rng rng(9);
  int terminations = 0;
  for (int t = 0; t < 300; ++t) {
    env.step(random_actions(env, rng));
    for (Index e = 0; e < env.num_envs(); ++e) {
      const bool ended = env.terminated()[e] != 0;
      const Matrix& s = ended ? env.final_state() : env.state();
      const double z = s(0, e), angle = s(1, e);
      if (std::abs(z - 0.8) > 1e-5 && std::abs(std::abs(angle) - 1.0) > 1e-5)
        REQUIRE(ended == !(z > 0.8 && z < 2.0 && angle > -1.0 && angle < 1.0));
      terminations += ended ? 1 : 0;
    }
  }
  CHECK(terminations >= 4);
}

TEST_CASE("mujoco rewards: terms add up to the total and match hand computations", "[env][mujoco]") {
  for (const char* task : {"HalfCheetah-2x3", "Ant-2x4", "Hopper-3x1", "Walker2d-2x3", "Swimmer-2x1"}) {
    INFO(task);
    MultiAgentMujoco env(task, 3);
    const auto& robot = env.task().robot;
    Rng rng(2);
    for (int t = 0; t < 40; ++t) {
      const Matrix a = random_actions(env, rng);
      env.step(a);
      for (Index e = 0; e < env.num_envs(); ++e) {
        const auto& r = env.reward_terms()[static_cast<std::size_t>(e)];
        REQUIRE(r.total == Approx(r.forward + r.healthy - r.ctrl_cost - r.contact_cost).margin(1e-12));
        REQUIRE(r.forward == Approx(robot.forward_reward_weight * r.x_velocity).margin(1e-12));
        // ctrl cost = w_c · Σ a² over every agent's real action rows (ctrlrange ±1: ctrl = a).
        double sq = 0.0;
        for (Index i = 0; i < env.num_agents(); ++i)
          for (Index j = 0; j < env.agent_action_dim(i); ++j) sq += std::pow(static_cast<double>(a(j, e * env.num_agents() + i)), 2);
        REQUIRE(r.ctrl_cost == Approx(robot.ctrl_cost_weight * sq).epsilon(1e-9));
        // every agent receives the team reward
        for (Index i = 0; i < env.num_agents(); ++i) REQUIRE(env.rewards()(i, e) == static_cast<float>(r.total));
      }
    }
    CHECK(env.success().isZero());
    CHECK((env.agent_active().array() == 1).all());
  }
}

TEST_CASE("mujoco rewards: x velocity is the finite difference of the root position", "[env][mujoco]") {
  SECTION("HalfCheetah: qpos[0] (rootx), dt = 0.01 x 5") {
    MultiAgentMujoco env("HalfCheetah-2x3", 1);
    Rng rng(4);
    for (int t = 0; t < 50; ++t) {
      const double x0 = env.data(0)->qpos[0];
      env.step(random_actions(env, rng));
      const double x1 = env.data(0)->qpos[0];
      REQUIRE(env.reward_terms()[0].x_velocity == Approx((x1 - x0) / 0.05).margin(1e-9));
    }
  }
  SECTION("Ant: the torso's world x, dt = 0.01 x 5") {
    MultiAgentMujoco env("Ant-4x2", 1);
    Rng rng(4);
    const int torso = mj_name2id(env.model(), mjOBJ_BODY, "torso");
    for (int t = 0; t < 30; ++t) {
      const double x0 = env.data(0)->xpos[3 * torso];
      env.step(random_actions(env, rng));
      if (env.terminated()[0]) break;
      const double x1 = env.data(0)->xpos[3 * torso];
      REQUIRE(env.reward_terms()[0].x_velocity == Approx((x1 - x0) / 0.05).margin(1e-9));
    }
  }
  SECTION("Walker2d: dt = 0.002 x 4; a step against the measured mean qvel") {
    MultiAgentMujoco env("Walker2d-2x3", 1);
    const Matrix zero = Matrix::Zero(env.action_dim(), 2);
    const double x0 = env.data(0)->qpos[0];
    env.step(zero);
    REQUIRE(env.terminated()[0] == 0);
    const double x1 = env.data(0)->qpos[0];
    CHECK(env.reward_terms()[0].x_velocity == Approx((x1 - x0) / 0.008).margin(1e-9));
  }
}

TEST_CASE("mujoco Ant: cfrc_ext is non-zero standing on the floor, and contact cost and state use it", "[env][mujoco]") {
  MultiAgentMujoco env("Ant-2x4", 1);
  const Matrix zero = Matrix::Zero(env.action_dim(), 2);
  for (int t = 0; t < 40; ++t) {
    env.step(zero);
    REQUIRE(env.terminated()[0] == 0);
  }
  const mjModel* m = env.model();
  const mjData* d = env.data(0);
  REQUIRE(d->ncon > 0);  // resting on the floor
  double sum_abs = 0.0, clipped_sq = 0.0;
  for (int k = 0; k < 6 * m->nbody; ++k) {
    sum_abs += std::abs(d->cfrc_ext[k]);
    clipped_sq += std::pow(std::clamp(d->cfrc_ext[k], -1.0, 1.0), 2);
  }
  CHECK(sum_abs > 1.0);  // mj_rnePostConstraint ran (mj_step alone leaves cfrc_ext at 0)
  CHECK(env.reward_terms()[0].contact_cost == Approx(5e-4 * clipped_sq).epsilon(1e-12));
  CHECK(env.reward_terms()[0].contact_cost > 0.0);
  // state = qpos[2:] (13) + qvel (14) + clip(cfrc_ext[1:], -1, 1) (78)
  for (int k = 0; k < 78; ++k)
    REQUIRE(env.state()(27 + k, 0) == static_cast<float>(std::clamp(d->cfrc_ext[6 + k], -1.0, 1.0)));
  // The agents' cfrc_ext rows see the same clipped forces: agent 0's first body block.
  const auto labels = env.observation_labels(0);
  for (std::size_t k = 0; k < labels.size(); ++k)
    if (labels[k].rfind("cfrc_ext", 0) == 0) {
      for (Index r = 0; r < 6; ++r) CHECK(std::abs(env.observations()(static_cast<Index>(k) + r, 0)) <= 1.0f);
      break;
    }
}

TEST_CASE("mujoco reset: noise has the v5 distribution around the initial state", "[env][mujoco]") {
  {
    MultiAgentMujoco env("Hopper-3x1", 64);  // qpos, qvel += U(±5e-3)
    env.reset(1);
    double max_dev = 0.0;
    for (Index e = 0; e < 64; ++e) {
      const mjData* d = env.data(e);
      for (int k = 0; k < env.model()->nq; ++k) max_dev = std::max(max_dev, std::abs(d->qpos[k] - env.model()->qpos0[k]));
      for (int k = 0; k < env.model()->nv; ++k) max_dev = std::max(max_dev, std::abs(d->qvel[k]));
    }
    CHECK(max_dev <= 5e-3);
    CHECK(max_dev > 4e-3);  // 768 uniform draws reach near the bound
  }
  {
    MultiAgentMujoco env("HalfCheetah-2x3", 64);  // qpos += U(±0.1); qvel += 0.1·N(0,1)
    env.reset(2);
    double max_qpos = 0.0, sum = 0.0, sum_sq = 0.0;
    int n = 0;
    for (Index e = 0; e < 64; ++e) {
      const mjData* d = env.data(e);
      for (int k = 0; k < 9; ++k) {
        max_qpos = std::max(max_qpos, std::abs(d->qpos[k] - env.model()->qpos0[k]));
        sum += d->qvel[k];
        sum_sq += d->qvel[k] * d->qvel[k];
        ++n;
      }
    }
    CHECK(max_qpos <= 0.1);
    const double mean = sum / n, sd = std::sqrt(sum_sq / n - mean * mean);
    CHECK(std::abs(mean) < 0.02);  // 4 standard errors of 0.1/sqrt(576)
    CHECK(sd == Approx(0.1).margin(0.015));
  }
}

TEST_CASE("mujoco batching: 1 and 2 threads give bit-identical rollouts and seeds are per copy", "[env][mujoco]") {
  for (const char* task : {"Hopper-3x1", "Ant-2x4"}) {
    INFO(task);
    remarl::ThreadPool pool(2);
    MultiAgentMujoco serial(task, 5), threaded(task, 5, {}, &pool);
    serial.reset(77);
    threaded.reset(77);
    Rng rng(1);
    int dones = 0;
    for (int t = 0; t < 150; ++t) {
      const Matrix a = random_actions(serial, rng);
      serial.step(a);
      threaded.step(a);
      REQUIRE(serial.observations() == threaded.observations());
      REQUIRE(serial.state() == threaded.state());
      REQUIRE(serial.rewards() == threaded.rewards());
      REQUIRE(serial.terminated() == threaded.terminated());
      REQUIRE(serial.truncated() == threaded.truncated());
      dones += serial.terminated().cast<int>().sum();
    }
    if (std::string(task) == "Hopper-3x1") CHECK(dones > 0);  // resets were exercised
  }
  // Copy e depends on (seed, e) only: copy 0 of a 1-copy batch equals copy 0 of a 3-copy batch.
  MultiAgentMujoco one("Walker2d-2x3", 1), three("Walker2d-2x3", 3);
  one.reset(5);
  three.reset(5);
  CHECK(one.state().col(0) == three.state().col(0));
  CHECK(three.state().col(0) != three.state().col(1));
  MultiAgentMujoco other("Walker2d-2x3", 1);
  other.reset(6);
  CHECK(other.state().col(0) != one.state().col(0));
}

TEST_CASE("mujoco batching: step allocates nothing after warm-up", "[env][mujoco][no-malloc]") {
  for (const char* task : {"HalfCheetah-6x1", "Ant-2x4", "Hopper-3x1"}) {
    INFO(task);
    remarl::ThreadPool pool(2);
    MultiAgentMujoco env(task, 4, {}, &pool);
    Rng rng(3);
    std::vector<Matrix> actions;
    for (int k = 0; k < 8; ++k) actions.push_back(random_actions(env, rng));
    for (int t = 0; t < 10; ++t) env.step(actions[static_cast<std::size_t>(t % 8)]);
    remarl_test::AllocationScope scope;
    for (int t = 0; t < 100; ++t) env.step(actions[static_cast<std::size_t>(t % 8)]);  // includes auto-resets (Hopper)
    CHECK(scope.count() == 0u);
  }
}

TEST_CASE("mujoco memory: nstack leaves a wide margin and 64 copies stay small", "[env][mujoco]") {
  for (const auto& task : remarl::envs::mujoco::known_tasks()) {
    INFO(task);
    MultiAgentMujoco env(task, 2);
    Rng rng(8);
    for (int t = 0; t < 200; ++t) env.step(random_actions(env, rng));
    const mjModel* m = env.model();
    for (Index e = 0; e < 2; ++e) {
      const mjData* d = env.data(e);
      CHECK(d->maxuse_stack * 10 < m->nstack);
      CHECK(d->maxuse_con * 2 < m->nconmax);
      for (int w = 0; w < mjNWARNING; ++w) CHECK(d->warning[w].number == 0);
    }
    const double bytes_per_copy = m->nbuffer + 8.0 * m->nstack;
    CHECK(64.0 * bytes_per_copy < 64e6);  // < 1 MB per copy (the MuJoCo default is ~13 MB)
  }
}

TEST_CASE("mujoco healthy rules: thresholds and strictness on hand-built states", "[env][mujoco][unit]") {
  namespace mj = remarl::envs::mujoco;
  const auto rule = [](const MultiAgentMujoco& env, auto&& edit) {
    mj::DataPtr d = mj::make_data(env.model());
    mj_resetData(env.model(), d.get());
    edit(d.get());
    return env.is_healthy(d.get());
  };
  MultiAgentMujoco hop("Hopper-3x1", 1);  // z > 0.7, -0.2 < angle < 0.2, qpos[2:] and qvel in (-100, 100)
  CHECK(rule(hop, [](mjData*) {}));
  CHECK(rule(hop, [](mjData* d) { d->qpos[1] = 0.7001; }));
  CHECK_FALSE(rule(hop, [](mjData* d) { d->qpos[1] = 0.7; }));
  CHECK(rule(hop, [](mjData* d) { d->qpos[2] = 0.1999; }));
  CHECK_FALSE(rule(hop, [](mjData* d) { d->qpos[2] = 0.2; }));
  CHECK_FALSE(rule(hop, [](mjData* d) { d->qpos[2] = -0.2; }));
  CHECK(rule(hop, [](mjData* d) { d->qvel[4] = 99.9; }));
  CHECK_FALSE(rule(hop, [](mjData* d) { d->qvel[4] = 100.0; }));
  CHECK_FALSE(rule(hop, [](mjData* d) { d->qpos[3] = -100.0; }));
  CHECK(rule(hop, [](mjData* d) { d->qpos[0] = 500.0; }));  // rootx is not part of qpos[2:]
  MultiAgentMujoco walker("Walker2d-2x3", 1);  // 0.8 < z < 2, -1 < angle < 1
  CHECK(rule(walker, [](mjData*) {}));
  CHECK_FALSE(rule(walker, [](mjData* d) { d->qpos[1] = 0.8; }));
  CHECK(rule(walker, [](mjData* d) { d->qpos[1] = 1.999; }));
  CHECK_FALSE(rule(walker, [](mjData* d) { d->qpos[1] = 2.0; }));
  CHECK(rule(walker, [](mjData* d) { d->qpos[2] = -0.999; }));
  CHECK_FALSE(rule(walker, [](mjData* d) { d->qpos[2] = 1.0; }));
  CHECK(rule(walker, [](mjData* d) { d->qvel[3] = 1e3; }));  // no velocity rule for Walker2d
  MultiAgentMujoco ant("Ant-4x2", 1);  // finite state and 0.2 <= z <= 1.0
  CHECK(rule(ant, [](mjData*) {}));
  CHECK(rule(ant, [](mjData* d) { d->qpos[2] = 0.2; }));
  CHECK(rule(ant, [](mjData* d) { d->qpos[2] = 1.0; }));
  CHECK_FALSE(rule(ant, [](mjData* d) { d->qpos[2] = 0.1999; }));
  CHECK_FALSE(rule(ant, [](mjData* d) { d->qpos[2] = 1.0001; }));
  CHECK_FALSE(rule(ant, [](mjData* d) { d->qvel[5] = std::nan(""); }));
  MultiAgentMujoco hc("HalfCheetah-2x3", 1);  // never terminates
  CHECK(rule(hc, [](mjData* d) { d->qpos[1] = -5.0; d->qpos[2] = 3.0; }));
}
