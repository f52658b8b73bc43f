// remarl-env's "mujoco" family: --info, --random-episodes and --record for MultiAgentMujoco tasks.
// SPDX-License-Identifier: MIT
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "../common/mujoco_env.hpp"
#include "family.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"

namespace remarl_env {
namespace {

using remarl::Index;
using remarl::Matrix;
using remarl::envs::MultiAgentMujoco;
using remarl_examples::MujocoEnvFactory;

void fill_uniform(Matrix& a, remarl::Rng& rng) {
  for (Index k = 0; k < a.size(); ++k) a.data()[k] = static_cast<float>(rng.uniform(-1.0, 1.0));
}

/// Mean return and length of the first N episodes finished by a uniform random policy (episodes
/// are counted in (step, copy) order, so the figures depend on the seed only).
int random_episodes(const std::string& task, const Options& opt) {
  std::unique_ptr<remarl::ThreadPool> pool;
  if (opt.threads > 1) pool = std::make_unique<remarl::ThreadPool>(opt.threads);
  const Index copies = std::max<Index>(1, std::min<Index>(opt.num_envs, opt.random_episodes));
  const auto env_ptr = MujocoEnvFactory::make({.task = task, .copies = copies, .seed = opt.seed, .pool = pool.get()});
  MultiAgentMujoco& env = *env_ptr;
  remarl::Rng rng = remarl::Rng::stream(opt.seed, 0xAC7105ULL);
  Matrix actions(env.action_dim(), env.num_envs() * env.num_agents());
  std::vector<double> ret(static_cast<std::size_t>(copies), 0.0);
  std::vector<long> len(static_cast<std::size_t>(copies), 0);
  double sum_return = 0.0, sum_length = 0.0;
  long done = 0, terminated = 0;
  while (done < opt.random_episodes) {
    fill_uniform(actions, rng);
    env.step(actions);
    for (Index e = 0; e < copies && done < opt.random_episodes; ++e) {
      const auto c = static_cast<std::size_t>(e);
      ret[c] += env.rewards()(0, e);
      ++len[c];
      if (env.terminated()[e] || env.truncated()[e]) {
        sum_return += ret[c];
        sum_length += static_cast<double>(len[c]);
        terminated += env.terminated()[e];
        ++done;
        ret[c] = 0.0;
        len[c] = 0;
      }
    }
  }
  nlohmann::json out = {{"task", task},
                        {"episodes", done},
                        {"seed", opt.seed},
                        {"mean_return", sum_return / static_cast<double>(done)},
                        {"mean_episode_length", sum_length / static_cast<double>(done)},
                        {"terminated", terminated},
                        {"truncated", done - terminated}};
  std::printf("%s\n", out.dump().c_str());
  return 0;
}

/// The geometry the renderer needs: bodies and geoms (type, size, owning body).
nlohmann::json model_header(const MultiAgentMujoco& env) {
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
nlohmann::json frame(const mjModel* m, mjData* scratch, const double* qpos, long t, double reward, bool last) {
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

/// Records one episode of copy 0 under a uniform random policy as JSON Lines: a model line,
/// then one frame per step from the reset state to the terminal (or truncated) state.
int record(const std::string& task, const Options& opt) {
  const auto env_ptr = MujocoEnvFactory::make({.task = task, .copies = 1, .seed = opt.seed});
  MultiAgentMujoco& env = *env_ptr;
  remarl::Rng rng = remarl::Rng::stream(opt.seed, 0xAC7105ULL);
  const mjModel* m = env.model();
  remarl::envs::mujoco::DataPtr scratch = remarl::envs::mujoco::make_data(m);
  std::ofstream out(opt.record);
  if (!out) {
    std::fprintf(stderr, "remarl-env: cannot write '%s'\n", opt.record.c_str());
    return 1;
  }
  out << model_header(env).dump() << '\n';
  out << frame(m, scratch.get(), env.data(0)->qpos, 0, 0.0, false).dump() << '\n';
  Matrix actions(env.action_dim(), env.num_agents());
  double total = 0.0;
  long t = 0;
  for (;;) {
    fill_uniform(actions, rng);
    env.step(actions);
    ++t;
    const double r = env.rewards()(0, 0);
    total += r;
    const bool last = env.terminated()[0] || env.truncated()[0];
    const double* q = last ? env.final_qpos().col(0).data() : env.data(0)->qpos;
    out << frame(m, scratch.get(), q, t, r, last).dump() << '\n';
    if (last) break;
  }
  nlohmann::json summary = {{"task", task}, {"record", opt.record}, {"frames", t + 1}, {"return", total},
                            {"terminated", env.terminated()[0] != 0}};
  std::printf("%s\n", summary.dump().c_str());
  return 0;
}

int run(const std::string& task, const Options& opt) {
  if (opt.info) {
    const auto env_ptr = MujocoEnvFactory::make({.task = task, .copies = 1, .seed = opt.seed});
    const MultiAgentMujoco& env = *env_ptr;
    nlohmann::json info = {{"n_agents", env.num_agents()},
                           {"obs_dim", env.obs_dim()},
                           {"state_dim", env.state_dim()},
                           {"action_dim", env.action_dim()}};
    std::printf("%s\n", info.dump().c_str());
  }
  if (opt.random_episodes > 0) {
    const int rc = random_episodes(task, opt);
    if (rc != 0) return rc;
  }
  if (!opt.record.empty()) return record(task, opt);
  return 0;
}

}  // namespace

Family mujoco_family() { return {MujocoEnvFactory::family(), &run}; }

}  // namespace remarl_env
