// tests/coordination_ppo.hpp — the coordination game and PPO settings the PPO unit tests train with.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TESTS_COORDINATION_PPO_HPP
#define REMARL_TESTS_COORDINATION_PPO_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "coordination_game.hpp"
#include "remarl/algorithms/ppo_learner.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/categorical.hpp"
#include "remarl/nn/clip_grad_norm.hpp"
#include "remarl/objectives/ppo_loss.hpp"

namespace remarl_test {

/// 4 copies of a 2-agent game with 3 contexts, 4 actions and horizon 3 (`dead`: an agent that is
/// never active, or -1).
inline CoordinationGame::Config small_game_config(remarl::Index dead = -1) {
  return {.num_envs = 4, .num_agents = 2, .contexts = 3, .n_actions = 4, .horizon = 3, .dead_agent = dead};
}

/// A PPO learner for that game: 8 steps per copy, 16 x 16 hidden units, entropy bonus 0.01.
inline remarl::PpoConfig small_ppo_config(std::uint64_t seed, int chunks = 1, int threads = 1) {
  CoordinationGame g(small_game_config());
  return remarl::PpoConfig{.num_agents = 2,
                           .obs_dim = g.obs_dim(),
                           .state_dim = g.state_dim(),
                           .n_actions = 4,
                           .num_envs = 4,
                           .num_steps = 8,
                           .hidden = {16, 16},
                           .lr = 1e-2,
                           .critic_lr = 5e-3,
                           .total_iterations = 10,
                           .ent_coef = 0.01,
                           .gradient_chunks = chunks,
                           .num_threads = threads,
                           .seed = seed};
}

/// The hand-written PPO actor step the bit-identity tests replay (clip 0.2, entropy 0.01, grad
/// norm 0.5, MAPPO's eq. 5: the self ratio only): from `logits` over C columns, the loss
/// gradient of the live columns (each weighted w), the actor's backward, the clip, one Adam step.
template <class Net>
void reference_actor_step(const Net& actor, remarl::Vector& theta, typename Net::Cache& cache,
                          const remarl::Matrix& logits, const remarl::FlagMatrix& masks, const remarl::VectorI& acts,
                          const remarl::Vector& logp_old, const remarl::Vector& adv, const remarl::Flags& live,
                          float w, remarl::Matrix& dy, remarl::nn::Adam& adam, float lr) {
  const remarl::Index C = logits.cols();
  remarl::nn::Categorical pi;
  pi.compute(logits, masks);
  remarl::Vector logp(C), w_lp = remarl::Vector::Zero(C), w_h = remarl::Vector::Zero(C);
  pi.log_prob(acts, logp);
  for (remarl::Index j = 0; j < C; ++j) {
    if (!live(j)) continue;
    const float r = std::exp(std::clamp(logp(j) - logp_old(j) + 0.0f, -30.0f, 30.0f));
    w_lp(j) = remarl::clipped_surrogate(r, adv(j), 0.2f).dloss_dlogp * w;
    w_h(j) = -0.01f * w;
  }
  dy.setZero();
  pi.log_prob_grad(acts, w_lp, dy);
  pi.entropy_grad(w_h, dy);
  remarl::Vector grad = remarl::Vector::Zero(theta.size());
  actor.backward(theta, cache, dy, grad);
  remarl::nn::clip_grad_norm({grad}, 0.5);
  adam.step(theta, grad, lr);
}

/// The hand-written critic minibatch step (value clip 0.2, grad norm 0.5) on samples
/// perm[mb·M, (mb+1)·M) of a feed-forward state critic, as plain MAPPO interleaves it.
template <class Net>
void reference_critic_step(const Net& critic, remarl::Vector& phi, typename Net::Cache& cache,
                           const remarl::RolloutBuffer& buf, const std::vector<remarl::Index>& perm, int mb,
                           remarl::Index M, remarl::Index E, const remarl::Matrix& ret, remarl::nn::Adam& adam,
                           float lr) {
  remarl::Matrix xs(buf.states.rows(), M), dv(1, M);
  for (remarl::Index q = 0; q < M; ++q) xs.col(q) = buf.states.col(perm[static_cast<std::size_t>(mb * M + q)]);
  const remarl::Matrix& v = critic.forward(phi, xs, cache);
  const float wv = 0.5f / static_cast<float>(M);
  for (remarl::Index q = 0; q < M; ++q) {
    const remarl::Index s = perm[static_cast<std::size_t>(mb * M + q)];
    dv(0, q) = remarl::clipped_value_loss(v(0, q), buf.values(s % E, s / E), ret(s % E, s / E), 0.2f).dloss_dv * wv;
  }
  remarl::Vector cgrad = remarl::Vector::Zero(phi.size());
  critic.backward(phi, cache, dv, cgrad);
  remarl::nn::clip_grad_norm({cgrad}, 0.5);
  adam.step(phi, cgrad, lr);
}

}  // namespace remarl_test

#endif  // REMARL_TESTS_COORDINATION_PPO_HPP
