// remarl/algorithms/off_policy_parameters.hpp — what an off-policy actor-critic learner trains and checkpoints: actor, critic, targets, Adam, counters.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_OFF_POLICY_PARAMETERS_HPP
#define REMARL_ALGORITHMS_OFF_POLICY_PARAMETERS_HPP

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>

#include "remarl/algorithms/chunked_gradient.hpp"
#include "remarl/algorithms/off_policy_config.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The trained state of an off-policy actor-critic learner, the part OffPolicyLearner and
/// RecurrentOffPolicyLearner both compose: the actor's flat parameters θ_μ and the critic's θ_Q,
/// their target copies, one Adam each (nn::learner_adam_config with the configured lr and
/// adam_eps stored: the one rule of remarl's learners), one ChunkedGradient step each (the
/// config's gradient_chunks), and the counters. The learners step these fields directly (the
/// members are the part's interface); what has an invariant goes through the member functions:
/// the level snapshot (`save_state` / `restore`), the target updates, the checkpoint layout
/// (`save` / `load`) and the Gumbel noise of an iteration.
struct OffPolicyParameters {
  /// The level snapshot: what a level changes (the actor's parameters, its Adam state and steps).
  struct State {
    Vector actor;
    nn::Adam::State adam;
    std::int64_t actor_steps = 0;
  };

  /// Zero parameters of `actor_size` and `critic_size` (the learner initialises them, then calls
  /// copy_targets). `who` names the learner in error messages ("remarl::OffPolicyLearner").
  OffPolicyParameters(Index actor_size, Index critic_size, const OffPolicyConfig& config, const char* who)
      : actor(Vector::Zero(actor_size)),
        critic(Vector::Zero(critic_size)),
        actor_adam(actor_size, nn::learner_adam_config(config.lr, config.adam_eps, nn::AdamRate::kStored)),
        critic_adam(critic_size, nn::learner_adam_config(config.critic_lr, config.adam_eps, nn::AdamRate::kStored)),
        actor_step(actor_size, config.gradient_chunks),
        critic_step(critic_size, config.gradient_chunks),
        seed_(config.seed),
        chunks_(config.gradient_chunks),
        who_(who) {}

  Vector actor, critic, target_actor, target_critic;
  nn::Adam actor_adam, critic_adam;
  ChunkedGradient actor_step, critic_step;
  std::int64_t iterations = 0, actor_steps = 0, critic_steps = 0;

  /// Hard target update (and the initial copy): θ' ← θ for actor and critic.
  void copy_targets() {
    target_actor = actor;
    target_critic = critic;
  }
  /// Polyak averaging: θ' ← (1 − τ) θ' + τ θ for actor and critic.
  void polyak(double tau) {
    const auto t = static_cast<Scalar>(tau);
    target_actor = (Scalar(1) - t) * target_actor + t * actor;
    target_critic = (Scalar(1) - t) * target_critic + t * critic;
  }
  /// Spreads both steps' gradient chunks over `comm`'s ranks (ChunkedGradient::set_communicator).
  void set_communicator(Communicator* comm) {
    critic_step.set_communicator(comm);
    actor_step.set_communicator(comm);
  }

  /// The snapshot, into storage kept across iterations (returned by reference: a snapshot by
  /// value would allocate θ_μ and both Adam moments afresh every iteration).
  [[nodiscard]] const State& state() const {
    save_state(snapshot_);
    return snapshot_;
  }
  /// The snapshot written into `out` (same-size vectors: copied into its existing storage).
  void save_state(State& out) const {
    out.actor = actor;
    out.adam = actor_adam.state();
    out.actor_steps = actor_steps;
  }
  /// @throws remarl::Error when the snapshot is for another actor size.
  void restore(const State& s) {
    REMARL_CHECK(s.actor.size() == actor.size(), who_, "::restore: the snapshot holds ", s.actor.size(),
                 " actor parameters vs expected ", actor.size());
    actor = s.actor;
    actor_adam.restore(s.adam);
    actor_steps = s.actor_steps;
  }

  /// Discrete actions: the stream chunk c's Gumbel noise is drawn from in the current iteration
  /// (the same for every level of it: levels restore the actor, not this stream; different
  /// across iterations).
  [[nodiscard]] Rng gumbel_stream(Index c) const {
    return Rng::stream(seed_ ^ 0x6B3D5EULL, static_cast<std::uint64_t>(iterations) * static_cast<std::uint64_t>(chunks_) +
                                                static_cast<std::uint64_t>(c));
  }

  // ---- checkpoints -----------------------------------------------------------------------------
  /// Writes actor and critic with their Adam states (nn::put_adam_network), both targets and the
  /// counters under `prefix`. `Writer` as train/checkpoint.hpp's CheckpointWriter.
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    const std::string p(prefix);
    nn::put_adam_network(w, p + "actor", actor, actor_adam.state());
    nn::put_adam_network(w, p + "critic", critic, critic_adam.state());
    w.put(p + "target_actor", target_actor);
    w.put(p + "target_critic", target_critic);
    w.put(p + "iterations", iterations);
    w.put(p + "actor_steps", actor_steps);
    w.put(p + "critic_steps", critic_steps);
  }
  /// Reads what `save` wrote: every key and shape, every float (finite; Adam's second moments
  /// >= 0) and counter (0 … kMaxLoadedCounter) is checked before anything changes.
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    const std::string p(prefix), where = std::string(who_) + "::load";
    State st = state();
    nn::get_adam_network(r, p + "actor", st.actor, st.adam);
    Vector c = critic, ta = target_actor, tc = target_critic;
    nn::Adam::State cs = critic_adam.state();
    nn::get_adam_network(r, p + "critic", c, cs);
    r.get(p + "target_actor", ta, ta.size(), 1);
    r.get(p + "target_critic", tc, tc.size(), 1);
    const auto its = r.template get<std::int64_t>(p + "iterations");
    st.actor_steps = r.template get<std::int64_t>(p + "actor_steps");
    const auto cst = r.template get<std::int64_t>(p + "critic_steps");
    check_entry_finite(where, p + "target_actor", ta);
    check_entry_finite(where, p + "target_critic", tc);
    for (const auto& [key, v] : {std::pair{"iterations", its}, {"actor_steps", st.actor_steps}, {"critic_steps", cst}})
      check_entry_range(where, p + key, v, 0, kMaxLoadedCounter);
    restore(st);
    critic = std::move(c);
    critic_adam.restore(cs);
    target_actor = std::move(ta);
    target_critic = std::move(tc);
    iterations = its;
    critic_steps = cst;
  }

 private:
  mutable State snapshot_;  // state()'s storage, reused
  std::uint64_t seed_;
  int chunks_;
  const char* who_;
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_OFF_POLICY_PARAMETERS_HPP
