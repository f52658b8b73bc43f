// remarl/algorithms/ppo_checkpoint.hpp — the PPO family pipeline's whole-state save / load.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PPO_CHECKPOINT_HPP
#define REMARL_ALGORITHMS_PPO_CHECKPOINT_HPP

#include <cstdint>
#include <string>
#include <string_view>

#include "remarl/algorithms/value_critic.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The checkpoint part of the PPO family: what a PpoPipeline (ppo_pipeline.hpp) holds, under
/// `prefix`. The update rules write their own keys after these (HAPPO's and POLA's per-agent
/// Adams, HAPPO's order Rng).

/// Writes everything the learner's future updates depend on under `prefix`: the actor, its
/// Adam moments and step, the iteration counter, the shuffle RNG, the critic, its Adam moments
/// and step, the critic's update counter and (with value_norm) the ValueNorm statistics.
/// `Writer` is duck-typed: `put(key, Vector)`, `put(key, std::int64_t)`, `put(key, double)`,
/// `put(key, const Rng&)` — train/checkpoint.hpp's CheckpointWriter (use `save_learner`).
template <class Pipe, class Writer>
void save_ppo_pipeline(const Pipe& pipe, Writer& w, std::string_view prefix) {
  const std::string p(prefix);
  nn::put_adam_network(w, p + "actor", pipe.theta_, pipe.adam_.state());
  w.put(p + "iteration", pipe.iteration_);
  w.put(p + "shuffle_rng", pipe.rng_);
  nn::put_adam_network(w, p + "critic", pipe.critic_theta_, pipe.critic_adam_.state());
  w.put(p + "critic_iteration", pipe.critic_iteration_);
  if (pipe.cfg_.value_norm) {
    const ValueNormStats& vn = pipe.value_norm_.stats();
    w.put(p + "value_norm_mean", vn.mean);
    w.put(p + "value_norm_mean_sq", vn.mean_sq);
    w.put(p + "value_norm_debias", vn.debias);
  }
}

/// Reads what save_ppo_pipeline wrote under `prefix` (shapes are checked against this learner's config:
/// load into a learner built with the same PpoConfig). `Reader` is duck-typed:
/// `get(key, Vector&, rows, cols)`, `get<T>(key)`, `get_rng(key)` (train/checkpoint.hpp's
/// CheckpointReader; use `load_learner`).
template <class Pipe, class Reader>
void load_ppo_pipeline(Pipe& pipe, const Reader& r, std::string_view prefix) {
  const std::string p(prefix);
  typename Pipe::State st;
  pipe.save_state(st);
  nn::get_adam_network(r, p + "actor", st.actor, st.adam);
  st.iteration = r.template get<std::int64_t>(p + "iteration");
  const Rng rng = r.get_rng(p + "shuffle_rng");
  st.rng = rng.state();
  st.rng_seed = rng.seed();
  Vector critic = pipe.critic_theta_;
  nn::Adam::State cs = pipe.critic_adam_.state();
  nn::get_adam_network(r, p + "critic", critic, cs);
  const auto critic_iteration = r.template get<std::int64_t>(p + "critic_iteration");
  ValueNormStats vn = pipe.value_norm_.stats();
  if (pipe.cfg_.value_norm)
    vn = {.mean = r.template get<double>(p + "value_norm_mean"),
          .mean_sq = r.template get<double>(p + "value_norm_mean_sq"),
          .debias = r.template get<double>(p + "value_norm_debias")};
  // Untrusted input (core/load_checks.hpp): one update takes epochs x minibatches Adam steps per
  // counted iteration; the ValueNorm statistics are finite EMAs of returns.
  constexpr const char* where = "remarl::PpoLearner::load";
  const std::int64_t per = std::int64_t{pipe.cfg_.num_epochs} * pipe.cfg_.num_minibatches;
  check_entry_range(where, p + "iteration", st.iteration, 0, kMaxLoadedCounter / per);
  check_entry_range(where, p + "critic_iteration", critic_iteration, 0, kMaxLoadedCounter / per);
  check_entry_range(where, p + "actor_adam_step", st.adam.step, 0, st.iteration * per,
                    "at most epochs x minibatches per iteration");
  check_entry_range(where, p + "critic_adam_step", cs.step, 0, critic_iteration * per,
                    "at most epochs x minibatches per critic iteration");
  if (pipe.cfg_.value_norm) {
    check_entry_real(where, p + "value_norm_debias", vn.debias, 0.0, 1.0, "an EMA of 1");
    check_entry_real(where, p + "value_norm_mean", vn.mean, -1e300, 1e300);
    check_entry_real(where, p + "value_norm_mean_sq", vn.mean_sq, 0.0, 1e300);
  }
  // Everything was read and checked: only now change the learner.
  pipe.set_critic_iteration(critic_iteration);
  pipe.set_value_norm_stats(vn);
  pipe.restore(st);
  pipe.critic_theta_ = critic;
  pipe.critic_adam_.restore(cs);
}

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PPO_CHECKPOINT_HPP
