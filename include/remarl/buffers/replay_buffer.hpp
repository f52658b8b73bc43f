// remarl/buffers/replay_buffer.hpp — bounded, preallocated ring of batched transitions (off-policy).
// SPDX-License-Identifier: MIT
#ifndef REMARL_BUFFERS_REPLAY_BUFFER_HPP
#define REMARL_BUFFERS_REPLAY_BUFFER_HPP

#include <cstdint>
#include <string>
#include <string_view>

#include "remarl/buffers/rollout.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Sizes of a replay buffer. Exactly one of `n_actions` (discrete) and `action_dim` (continuous)
/// is > 0. A transition is one environment copy's step: N agents' observations, the state, the
/// joint action, the team reward, the next observations and state, terminated and truncated.
struct ReplaySpec {
  Index capacity = 1000000;  ///< transitions held before the oldest are overwritten
  Index num_envs = 1;        ///< E: transitions written per `add` (one per environment copy)
  Index num_agents = 1;      ///< N: agents per copy
  Index obs_dim = 1;         ///< rows of an agent's observation
  Index state_dim = 1;       ///< rows of a copy's global state
  Index n_actions = 0;       ///< discrete actions (0 for continuous)
  Index action_dim = 0;      ///< continuous action size (0 for discrete)

  /// Throws remarl::Error naming the first bad field and what is expected; `who` starts the
  /// message (a learner config that holds these sizes passes its own name).
  void validate(const char* who = "remarl::ReplaySpec") const {
    REMARL_CHECK(capacity >= 1, who, ": capacity is ", capacity, ", expected >= 1 (transitions held)");
    // The per-step sizes mean what they mean in a rollout: the same checks, the same messages.
    RolloutSpec{.num_steps = 1, .num_envs = num_envs, .num_agents = num_agents, .obs_dim = obs_dim,
                .state_dim = state_dim, .n_actions = n_actions, .action_dim = action_dim}
        .validate(who);
    REMARL_CHECK(num_envs <= capacity, who, ": num_envs is ", num_envs, " but capacity is ", capacity,
                 ", expected num_envs <= capacity (one add writes num_envs transitions)");
  }
  friend bool operator==(const ReplaySpec&, const ReplaySpec&) = default;
  [[nodiscard]] bool discrete() const noexcept { return n_actions > 0; }

  /// Bytes one transition occupies in the buffer (for sizing a 1e6-transition buffer):
  /// floats for o, o', s, s', the continuous joint action and the reward; int32 actions and two
  /// uint8 masks per agent when discrete; two uint8 flags.
  [[nodiscard]] Index bytes_per_transition() const noexcept {
    const Index floats = 2 * num_agents * obs_dim + 2 * state_dim + num_agents * action_dim + 1;
    const Index discrete_bytes =
        discrete() ? num_agents * static_cast<Index>(sizeof(std::int32_t)) + 2 * num_agents * n_actions : 0;
    return floats * static_cast<Index>(sizeof(Scalar)) + discrete_bytes + 2;
  }
};

/// The columns of n transitions in the layout of ReplayBuffer (one column per transition, or per
/// agent-transition t·N + i). ReplayBuffer (n = capacity) and ReplayBatch (n = B) are both this.
struct TransitionColumns {
  Matrix observations;           ///< obs_dim × n·N
  Matrix next_observations;      ///< obs_dim × n·N: the observations after the step (final ones if truncated)
  Matrix states;                 ///< state_dim × n
  Matrix next_states;            ///< state_dim × n
  VectorI actions;               ///< n·N (discrete)
  Matrix continuous_actions;     ///< action_dim × n·N (continuous)
  FlagMatrix action_masks;       ///< n_actions × n·N (discrete): masks of `observations`
  FlagMatrix next_action_masks;  ///< n_actions × n·N (discrete): masks of `next_observations`
  Vector rewards;                ///< n: team reward
  Flags terminated;              ///< n: the episode ended in a terminal state (no bootstrap)
  Flags truncated;               ///< n: the episode was cut by a time limit (bootstrap from s')

 protected:
  void allocate(const ReplaySpec& spec, Index n) {
    const Index cols = n * spec.num_agents;
    observations.setZero(spec.obs_dim, cols);
    next_observations.setZero(spec.obs_dim, cols);
    states.setZero(spec.state_dim, n);
    next_states.setZero(spec.state_dim, n);
    if (spec.discrete()) {
      actions.setZero(cols);
      action_masks.setOnes(spec.n_actions, cols);
      next_action_masks.setOnes(spec.n_actions, cols);
    } else {
      continuous_actions.setZero(spec.action_dim, cols);
    }
    rewards.setZero(n);
    terminated.setZero(n);
    truncated.setZero(n);
  }
};

/// B transitions drawn from a ReplayBuffer, allocated once and overwritten by each `sample`.
/// Same layout as the buffer with B columns (one per transition) or B·N (one per agent-transition,
/// column b·N + i); `indices(b)` is the buffer slot transition b came from.
class ReplayBatch : public TransitionColumns {
 public:
  ReplayBatch(const ReplaySpec& spec, Index batch_size) : spec_(spec), batch_size_(batch_size) {
    spec_.validate("remarl::ReplayBatch");
    REMARL_CHECK(batch_size >= 1, "remarl::ReplayBatch: batch_size is ", batch_size, ", expected >= 1");
    allocate(spec_, batch_size);
    indices.setZero(batch_size);
  }

  [[nodiscard]] const ReplaySpec& spec() const noexcept { return spec_; }
  [[nodiscard]] Index batch_size() const noexcept { return batch_size_; }

  Eigen::Matrix<Index, Eigen::Dynamic, 1> indices;  ///< B: buffer slots sampled

 private:
  ReplaySpec spec_;
  Index batch_size_;
};

/// A bounded ring of transitions, every matrix allocated at construction (1e6 continuous
/// transitions of MAMuJoCo size are a few hundred MB: see `ReplaySpec::bytes_per_transition`).
/// Layout, one column per transition slot t (or per agent-transition t·N + i), as the batched
/// environments write observations (`obs_dim × E·N`) and states (`state_dim × E`):
///
/// | member | shape | column |
/// |---|---|---|
/// | observations, next_observations | obs_dim × C·N | t·N + i |
/// | continuous_actions / actions | action_dim × C·N / C·N | t·N + i |
/// | action_masks, next_action_masks | n_actions × C·N (discrete) | t·N + i |
/// | states, next_states | state_dim × C | t |
/// | rewards, terminated, truncated | C | t |
///
/// `add` writes the E transitions of one batched env step at slots `cursor() … cursor()+E−1`
/// (mod C) and overwrites the oldest once full; `sample` draws B slots uniformly with replacement
/// from the `size()` filled ones through the caller's Rng into a preallocated ReplayBatch.
/// Neither allocates. `terminated` and `truncated` are kept apart: a truncated transition's
/// `next_observations` must be the copy's final observation (before its auto-reset), and its
/// target bootstraps; a terminated one's does not.
class ReplayBuffer : public TransitionColumns {
 public:
  explicit ReplayBuffer(const ReplaySpec& spec) : spec_(spec) {
    spec_.validate();
    allocate(spec_, spec_.capacity);
  }

  [[nodiscard]] const ReplaySpec& spec() const noexcept { return spec_; }
  [[nodiscard]] Index capacity() const noexcept { return spec_.capacity; }
  /// Filled slots: min(transitions added, capacity).
  [[nodiscard]] Index size() const noexcept { return size_; }
  /// Slot the next transition goes to.
  [[nodiscard]] Index cursor() const noexcept { return cursor_; }
  /// Transitions added since construction (or since the state that `load` restored).
  [[nodiscard]] std::int64_t num_added() const noexcept { return added_; }
  [[nodiscard]] bool full() const noexcept { return size_ == spec_.capacity; }
  /// Bytes held by the ring (capacity · bytes_per_transition).
  [[nodiscard]] Index bytes() const noexcept { return spec_.capacity * spec_.bytes_per_transition(); }

  /// Empties the buffer (contents stay allocated and are overwritten by later adds).
  void clear() noexcept {
    size_ = 0;
    cursor_ = 0;
    added_ = 0;
  }

  /// Stores one batched continuous env step: E transitions.
  /// @param obs obs_dim × E·N (column e·N + i), @param state state_dim × E,
  /// @param actions_in action_dim × E·N, @param team_rewards E team rewards,
  /// @param terminated_flags, @param truncated_flags E flags each,
  /// @param next_obs obs_dim × E·N, @param next_state state_dim × E.
  void add(const Eigen::Ref<const Matrix>& obs, const Eigen::Ref<const Matrix>& state,
           const Eigen::Ref<const Matrix>& actions_in, const Eigen::Ref<const Vector>& team_rewards,
           const Eigen::Ref<const Flags>& terminated_flags, const Eigen::Ref<const Flags>& truncated_flags,
           const Eigen::Ref<const Matrix>& next_obs, const Eigen::Ref<const Matrix>& next_state) {
    REMARL_CHECK(!spec_.discrete(), "remarl::ReplayBuffer::add: this buffer holds discrete actions (n_actions = ",
                 spec_.n_actions, "); pass integer actions and the two action masks");
    check_shape(actions_in, spec_.action_dim, spec_.num_envs * spec_.num_agents, "remarl::ReplayBuffer::add",
                "actions", "action_dim x num_envs*num_agents");
    check_common(obs, state, team_rewards, terminated_flags, truncated_flags, next_obs, next_state);
    write(obs, state, team_rewards, terminated_flags, truncated_flags, next_obs, next_state, [&](Index dst, Index src) {
      continuous_actions.col(dst) = actions_in.col(src);
    });
  }

  /// Stores one batched discrete env step: E transitions, the joint action as E·N integers and
  /// the action masks of `obs` and of `next_obs` (n_actions × E·N each). Other parameters as the
  /// continuous `add`.
  void add(const Eigen::Ref<const Matrix>& obs, const Eigen::Ref<const Matrix>& state,
           const Eigen::Ref<const VectorI>& actions_in, const Eigen::Ref<const FlagMatrix>& masks,
           const Eigen::Ref<const Vector>& team_rewards, const Eigen::Ref<const Flags>& terminated_flags,
           const Eigen::Ref<const Flags>& truncated_flags, const Eigen::Ref<const Matrix>& next_obs,
           const Eigen::Ref<const Matrix>& next_state, const Eigen::Ref<const FlagMatrix>& next_masks) {
    REMARL_CHECK(spec_.discrete(), "remarl::ReplayBuffer::add: this buffer holds continuous actions (action_dim = ",
                 spec_.action_dim, "); pass an action_dim x num_envs*num_agents action matrix and no masks");
    const Index agent_cols = spec_.num_envs * spec_.num_agents;
    check_shape(actions_in, agent_cols, 1, "remarl::ReplayBuffer::add", "actions", "num_envs*num_agents x 1");
    check_shape(masks, spec_.n_actions, agent_cols, "remarl::ReplayBuffer::add", "action masks",
                "n_actions x num_envs*num_agents");
    check_shape(next_masks, spec_.n_actions, agent_cols, "remarl::ReplayBuffer::add", "next action masks",
                "n_actions x num_envs*num_agents");
    check_common(obs, state, team_rewards, terminated_flags, truncated_flags, next_obs, next_state);
    write(obs, state, team_rewards, terminated_flags, truncated_flags, next_obs, next_state, [&](Index dst, Index src) {
      actions(dst) = actions_in(src);
      action_masks.col(dst) = masks.col(src);
      next_action_masks.col(dst) = next_masks.col(src);
    });
  }

  /// Draws `out.batch_size()` slots uniformly (with replacement) from the `size()` filled ones,
  /// using `rng` only, and copies those transitions into `out`. Allocates nothing.
  void sample(Rng& rng, ReplayBatch& out) const {
    REMARL_CHECK(size_ >= 1, "remarl::ReplayBuffer::sample: the buffer is empty; add transitions first");
    REMARL_CHECK(out.spec() == spec_, "remarl::ReplayBuffer::sample: the batch was built for another ReplaySpec; "
                 "build it with ReplayBatch(buffer.spec(), batch_size)");
    const Index N = spec_.num_agents;
    for (Index b = 0; b < out.batch_size(); ++b) {
      const auto t = static_cast<Index>(rng.below(static_cast<std::uint64_t>(size_)));
      out.indices(b) = t;
      out.states.col(b) = states.col(t);
      out.next_states.col(b) = next_states.col(t);
      out.rewards(b) = rewards(t);
      out.terminated(b) = terminated(t);
      out.truncated(b) = truncated(t);
      out.observations.middleCols(b * N, N) = observations.middleCols(t * N, N);
      out.next_observations.middleCols(b * N, N) = next_observations.middleCols(t * N, N);
      if (spec_.discrete()) {
        out.actions.segment(b * N, N) = actions.segment(t * N, N);
        out.action_masks.middleCols(b * N, N) = action_masks.middleCols(t * N, N);
        out.next_action_masks.middleCols(b * N, N) = next_action_masks.middleCols(t * N, N);
      } else {
        out.continuous_actions.middleCols(b * N, N) = continuous_actions.middleCols(t * N, N);
      }
    }
  }

  /// Writes the filled slots, the cursor and the counters under `prefix`. `Writer` is
  /// duck-typed as PpoLearner::save's: `put(key, dense matrix)`, `put(key, std::int64_t)`
  /// (train/checkpoint.hpp's CheckpointWriter). Sizes are written too, so `load` refuses a
  /// checkpoint of another spec.
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    const std::string p(prefix);
    put_spec(w, p);
    w.put(p + "size", static_cast<std::int64_t>(size_));
    w.put(p + "cursor", static_cast<std::int64_t>(cursor_));
    w.put(p + "added", static_cast<std::int64_t>(added_));
    const Index n = size_, na = size_ * spec_.num_agents;
    w.put(p + "observations", observations.leftCols(na));
    w.put(p + "next_observations", next_observations.leftCols(na));
    w.put(p + "states", states.leftCols(n));
    w.put(p + "next_states", next_states.leftCols(n));
    if (spec_.discrete()) {
      w.put(p + "actions", actions.head(na));
      w.put(p + "action_masks", action_masks.leftCols(na));
      w.put(p + "next_action_masks", next_action_masks.leftCols(na));
    } else {
      w.put(p + "continuous_actions", continuous_actions.leftCols(na));
    }
    w.put(p + "rewards", rewards.head(n));
    w.put(p + "terminated", terminated.head(n));
    w.put(p + "truncated", truncated.head(n));
  }

  /// Reads what `save` wrote under `prefix` into this buffer (built with the same ReplaySpec).
  /// Everything is read and checked before the buffer changes. `Reader` is duck-typed:
  /// `get<std::int64_t>(key)`, `get(key, matrix&, rows, cols)` (CheckpointReader).
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    const std::string p(prefix);
    check_spec(r, p);
    const auto size = r.template get<std::int64_t>(p + "size");
    const auto cursor = r.template get<std::int64_t>(p + "cursor");
    const auto added = r.template get<std::int64_t>(p + "added");
    constexpr const char* where = "remarl::ReplayBuffer::load";
    check_ring_counters(where, p, size, cursor, added, spec_.capacity);
    const Index n = static_cast<Index>(size), na = n * spec_.num_agents;
    Matrix o, no, s, ns, ca;
    VectorI a;
    FlagMatrix m, nm;
    Vector rw;
    Flags te, tr;
    r.get(p + "observations", o, spec_.obs_dim, na);
    r.get(p + "next_observations", no, spec_.obs_dim, na);
    r.get(p + "states", s, spec_.state_dim, n);
    r.get(p + "next_states", ns, spec_.state_dim, n);
    if (spec_.discrete()) {
      r.get(p + "actions", a, na, 1);
      r.get(p + "action_masks", m, spec_.n_actions, na);
      r.get(p + "next_action_masks", nm, spec_.n_actions, na);
    } else {
      r.get(p + "continuous_actions", ca, spec_.action_dim, na);
    }
    r.get(p + "rewards", rw, n, 1);
    r.get(p + "terminated", te, n, 1);
    r.get(p + "truncated", tr, n, 1);
    if (spec_.discrete()) {
      check_entry_indices(where, p + "actions", a, 0, spec_.n_actions - 1, "action indices 0..n_actions - 1");
      check_entry_indices(where, p + "action_masks", m, 0, 1, "flags");
      check_entry_indices(where, p + "next_action_masks", nm, 0, 1, "flags");
    } else {
      check_entry_finite(where, p + "continuous_actions", ca);
    }
    check_entry_finite(where, p + "observations", o);
    check_entry_finite(where, p + "next_observations", no);
    check_entry_finite(where, p + "states", s);
    check_entry_finite(where, p + "next_states", ns);
    check_entry_finite(where, p + "rewards", rw);
    check_entry_indices(where, p + "terminated", te, 0, 1, "flags");
    check_entry_indices(where, p + "truncated", tr, 0, 1, "flags");
    // Everything was read and checked: only now change the buffer.
    observations.leftCols(na) = o;
    next_observations.leftCols(na) = no;
    states.leftCols(n) = s;
    next_states.leftCols(n) = ns;
    if (spec_.discrete()) {
      actions.head(na) = a;
      action_masks.leftCols(na) = m;
      next_action_masks.leftCols(na) = nm;
    } else {
      continuous_actions.leftCols(na) = ca;
    }
    rewards.head(n) = rw;
    terminated.head(n) = te;
    truncated.head(n) = tr;
    size_ = n;
    cursor_ = static_cast<Index>(cursor);
    added_ = added;
  }

 private:
  void check_common(const Eigen::Ref<const Matrix>& obs, const Eigen::Ref<const Matrix>& state,
                    const Eigen::Ref<const Vector>& rw, const Eigen::Ref<const Flags>& te,
                    const Eigen::Ref<const Flags>& tr, const Eigen::Ref<const Matrix>& next_obs,
                    const Eigen::Ref<const Matrix>& next_state) const {
    constexpr const char* where = "remarl::ReplayBuffer::add";
    const Index E = spec_.num_envs, cols = E * spec_.num_agents;
    check_shape(obs, spec_.obs_dim, cols, where, "observations", "obs_dim x num_envs*num_agents");
    check_shape(next_obs, spec_.obs_dim, cols, where, "next observations", "obs_dim x num_envs*num_agents");
    check_shape(state, spec_.state_dim, E, where, "state", "state_dim x num_envs");
    check_shape(next_state, spec_.state_dim, E, where, "next state", "state_dim x num_envs");
    check_shape(rw, E, 1, where, "rewards", "one team reward per env copy: num_envs x 1");
    check_shape(te, E, 1, where, "terminated", "num_envs x 1");
    check_shape(tr, E, 1, where, "truncated", "num_envs x 1");
  }

  /// Copies the E transitions into slots cursor … cursor+E−1 (mod capacity); `actions_at(dst,
  /// src)` copies agent column src of the input to agent column dst of the ring.
  template <class CopyActions>
  void write(const Eigen::Ref<const Matrix>& obs, const Eigen::Ref<const Matrix>& state,
             const Eigen::Ref<const Vector>& rw, const Eigen::Ref<const Flags>& te, const Eigen::Ref<const Flags>& tr,
             const Eigen::Ref<const Matrix>& next_obs, const Eigen::Ref<const Matrix>& next_state,
             CopyActions&& actions_at) {
    const Index N = spec_.num_agents;
    for (Index e = 0; e < spec_.num_envs; ++e) {
      const Index t = cursor_;
      states.col(t) = state.col(e);
      next_states.col(t) = next_state.col(e);
      rewards(t) = rw(e);
      terminated(t) = te(e);
      truncated(t) = tr(e);
      observations.middleCols(t * N, N) = obs.middleCols(e * N, N);
      next_observations.middleCols(t * N, N) = next_obs.middleCols(e * N, N);
      for (Index i = 0; i < N; ++i) actions_at(t * N + i, e * N + i);
      cursor_ = cursor_ + 1 == spec_.capacity ? 0 : cursor_ + 1;
      if (size_ < spec_.capacity) ++size_;
      ++added_;
    }
  }

  template <class Writer>
  void put_spec(Writer& w, const std::string& p) const {
    w.put(p + "capacity", static_cast<std::int64_t>(spec_.capacity));
    w.put(p + "num_envs", static_cast<std::int64_t>(spec_.num_envs));
    w.put(p + "num_agents", static_cast<std::int64_t>(spec_.num_agents));
    w.put(p + "obs_dim", static_cast<std::int64_t>(spec_.obs_dim));
    w.put(p + "state_dim", static_cast<std::int64_t>(spec_.state_dim));
    w.put(p + "n_actions", static_cast<std::int64_t>(spec_.n_actions));
    w.put(p + "action_dim", static_cast<std::int64_t>(spec_.action_dim));
  }
  template <class Reader>
  void check_spec(const Reader& r, const std::string& p) const {
    const auto field = [&](const char* name, Index expected) {
      const auto got = r.template get<std::int64_t>(p + name);
      REMARL_CHECK(got == expected, "remarl::ReplayBuffer::load: '", p, name, "' is ", got, " vs expected ", expected,
                   " (this buffer's ReplaySpec). Load into a buffer built with the checkpoint's settings");
    };
    field("capacity", spec_.capacity);
    field("num_envs", spec_.num_envs);
    field("num_agents", spec_.num_agents);
    field("obs_dim", spec_.obs_dim);
    field("state_dim", spec_.state_dim);
    field("n_actions", spec_.n_actions);
    field("action_dim", spec_.action_dim);
  }

  ReplaySpec spec_;
  Index size_ = 0;
  Index cursor_ = 0;
  std::int64_t added_ = 0;
};

}  // namespace remarl

#endif  // REMARL_BUFFERS_REPLAY_BUFFER_HPP
