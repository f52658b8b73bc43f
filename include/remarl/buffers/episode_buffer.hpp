// remarl/buffers/episode_buffer.hpp — bounded, preallocated ring of whole episodes padded to the episode limit.
// SPDX-License-Identifier: MIT
#ifndef REMARL_BUFFERS_EPISODE_BUFFER_HPP
#define REMARL_BUFFERS_EPISODE_BUFFER_HPP

#include <algorithm>
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Sizes of an episode replay buffer (discrete actions with masks, as SMAX's).
struct EpisodeSpec {
  Index capacity = 5000;   ///< whole episodes held before the oldest is overwritten
  Index max_steps = 100;   ///< T: the episode limit; every episode is padded to T steps
  Index num_envs = 1;      ///< E: copies whose open episodes `add_step` extends
  Index num_agents = 1;    ///< N
  Index obs_dim = 1;
  Index state_dim = 1;
  Index n_actions = 2;

  /// Throws remarl::Error naming the first bad field; `who` starts the message.
  void validate(const char* who = "remarl::EpisodeSpec") const {
    const auto pos = [&](const char* name, Index v, Index lo) {
      REMARL_CHECK(v >= lo, who, ": ", name, " is ", v, ", expected >= ", lo);
    };
    pos("capacity", capacity, 1);
    pos("max_steps", max_steps, 1);
    pos("num_envs", num_envs, 1);
    pos("num_agents", num_agents, 1);
    pos("obs_dim", obs_dim, 1);
    pos("state_dim", state_dim, 1);
    pos("n_actions", n_actions, 1);
  }
  friend bool operator==(const EpisodeSpec&, const EpisodeSpec&) = default;

  /// Bytes one stored episode occupies: floats for (T+1) observations per agent, (T+1) states
  /// and T rewards; uint8 masks for (T+1) steps per agent; int32 actions; two uint8 flags per
  /// step; its int32 length.
  [[nodiscard]] Index bytes_per_episode() const noexcept {
    const Index t1 = max_steps + 1;
    const Index floats = t1 * num_agents * obs_dim + t1 * state_dim + max_steps;
    return floats * static_cast<Index>(sizeof(Scalar)) + t1 * num_agents * n_actions +
           (max_steps * num_agents + 1) * static_cast<Index>(sizeof(std::int32_t)) + 2 * max_steps;
  }
};

/// The columns of n episode slots, each padded to T steps (T + 1 observations: the last one is
/// the observation after the final step, which a truncated episode bootstraps from). Slot c,
/// step t, agent i: observation / mask column (c·(T+1) + t)·N + i, state column c·(T+1) + t,
/// action (c·T + t)·N + i, reward / terminated / filled entry c·T + t. Padding is zero (masks
/// all-available, filled 0).
struct EpisodeColumns {
  Matrix observations;      ///< obs_dim × n·(T+1)·N
  FlagMatrix action_masks;  ///< n_actions × n·(T+1)·N: availability (1 = available)
  Matrix states;            ///< state_dim × n·(T+1)
  VectorI actions;          ///< n·T·N
  Vector rewards;           ///< n·T: team reward of step t
  Flags terminated;         ///< n·T: 1 at the last step of an episode that ended in a terminal state
  Flags filled;             ///< n·T: 1 for t < the episode's length
  VectorI lengths;          ///< n: steps of each episode (1..T)

 protected:
  void allocate(const EpisodeSpec& s, Index n) {
    const Index t1 = s.max_steps + 1;
    observations.setZero(s.obs_dim, n * t1 * s.num_agents);
    action_masks.setOnes(s.n_actions, n * t1 * s.num_agents);
    states.setZero(s.state_dim, n * t1);
    actions.setZero(n * s.max_steps * s.num_agents);
    rewards.setZero(n * s.max_steps);
    terminated.setZero(n * s.max_steps);
    filled.setZero(n * s.max_steps);
    lengths.setZero(n);
  }
  /// Copies slot `src` of `from` into slot `dst` of this (same spec).
  void copy_slot(const EpisodeColumns& from, Index src, Index dst, const EpisodeSpec& s) {
    const Index t1 = s.max_steps + 1, T = s.max_steps, N = s.num_agents;
    observations.middleCols(dst * t1 * N, t1 * N) = from.observations.middleCols(src * t1 * N, t1 * N);
    action_masks.middleCols(dst * t1 * N, t1 * N) = from.action_masks.middleCols(src * t1 * N, t1 * N);
    states.middleCols(dst * t1, t1) = from.states.middleCols(src * t1, t1);
    actions.segment(dst * T * N, T * N) = from.actions.segment(src * T * N, T * N);
    rewards.segment(dst * T, T) = from.rewards.segment(src * T, T);
    terminated.segment(dst * T, T) = from.terminated.segment(src * T, T);
    filled.segment(dst * T, T) = from.filled.segment(src * T, T);
    lengths(dst) = from.lengths(src);
  }
  /// Zero padding in slot `c`.
  void clear_slot(Index c, const EpisodeSpec& s) {
    const Index t1 = s.max_steps + 1, T = s.max_steps, N = s.num_agents;
    observations.middleCols(c * t1 * N, t1 * N).setZero();
    action_masks.middleCols(c * t1 * N, t1 * N).setOnes();
    states.middleCols(c * t1, t1).setZero();
    actions.segment(c * T * N, T * N).setZero();
    rewards.segment(c * T, T).setZero();
    terminated.segment(c * T, T).setZero();
    filled.segment(c * T, T).setZero();
    lengths(c) = 0;
  }
};

/// B episodes drawn from an EpisodeBuffer, **time-major** so a recurrent network runs over them
/// as one sequence batch (nn::Gru's layout: step t in columns [t·B·N, (t+1)·B·N)):
///
/// | member | shape | column / entry |
/// |---|---|---|
/// | observations, action_masks | obs_dim / n_actions × (T+1)·B·N | (t·B + b)·N + i |
/// | states | state_dim × (T+1)·B | t·B + b |
/// | actions | T·B·N | (t·B + b)·N + i |
/// | rewards, terminated, filled | T·B | t·B + b |
///
/// `max_length` is the longest sampled episode: steps ≥ it are padding in every sampled
/// episode, so a learner may run its networks over the first max_length + 1 steps only.
class EpisodeBatch {
 public:
  EpisodeBatch(const EpisodeSpec& spec, Index batch_size) : spec_(spec), batch_size_(batch_size) {
    spec_.validate("remarl::EpisodeBatch");
    REMARL_CHECK(batch_size >= 1, "remarl::EpisodeBatch: batch_size is ", batch_size, ", expected >= 1");
    const Index t1 = spec.max_steps + 1, B = batch_size, N = spec.num_agents, T = spec.max_steps;
    observations.setZero(spec.obs_dim, t1 * B * N);
    action_masks.setOnes(spec.n_actions, t1 * B * N);
    states.setZero(spec.state_dim, t1 * B);
    actions.setZero(T * B * N);
    rewards.setZero(T * B);
    terminated.setZero(T * B);
    filled.setZero(T * B);
    lengths.setZero(B);
    indices.setZero(B);
  }
  [[nodiscard]] const EpisodeSpec& spec() const noexcept { return spec_; }
  [[nodiscard]] Index batch_size() const noexcept { return batch_size_; }

  Matrix observations;
  FlagMatrix action_masks;
  Matrix states;
  VectorI actions;
  Vector rewards;
  Flags terminated;
  Flags filled;
  VectorI lengths;                                  ///< B
  Eigen::Matrix<Index, Eigen::Dynamic, 1> indices;  ///< B: buffer slots sampled
  Index max_length = 0;                             ///< longest sampled episode

 private:
  EpisodeSpec spec_;
  Index batch_size_;
};

/// A bounded ring of whole episodes (pymarl's EpisodeBatch buffer, JaxMARL's episode buffer),
/// every matrix allocated at construction (`bytes()`: 5000 SMAX 3m episodes take ~0.3 GB).
///
/// Writing: `add_step` appends one batched env step to each copy's *open* episode (E staging
/// slots of the same layout); when a copy's episode ends (terminated or truncated), the final
/// observation, state and masks (the observation after the last step) are written at step L
/// and the episode is committed to the ring at `cursor()` (overwriting the oldest once full).
/// `discard_open()` forgets the open episodes (at an env reseed: they will not continue).
/// Sampling: `sample` draws B slots uniformly with replacement from the `size()` committed
/// ones using the caller's Rng only, into a preallocated EpisodeBatch. Neither allocates.
/// `save` / `load` round-trip the committed episodes, cursor and counters bit for bit (the
/// open episodes are not saved: remarl-train reseeds its env copies at checkpoints).
class EpisodeBuffer : public EpisodeColumns {
 public:
  explicit EpisodeBuffer(const EpisodeSpec& spec) : spec_(spec) {
    spec_.validate("remarl::EpisodeBuffer");
    allocate(spec_, spec_.capacity);
    open_.allocate_open(spec_);
    open_steps_.setZero(spec_.num_envs);
  }

  [[nodiscard]] const EpisodeSpec& spec() const noexcept { return spec_; }
  [[nodiscard]] Index capacity() const noexcept { return spec_.capacity; }
  [[nodiscard]] Index size() const noexcept { return size_; }
  [[nodiscard]] Index cursor() const noexcept { return cursor_; }
  /// Episodes committed since construction (or since the state `load` restored).
  [[nodiscard]] std::int64_t num_added() const noexcept { return added_; }
  /// Steps written so far into copy e's open episode.
  [[nodiscard]] Index open_steps(Index e) const { return open_steps_(e); }
  [[nodiscard]] Index bytes() const noexcept { return (spec_.capacity + spec_.num_envs) * spec_.bytes_per_episode(); }

  /// Forgets the open episodes (their steps are dropped).
  void discard_open() {
    for (Index e = 0; e < spec_.num_envs; ++e)
      if (open_steps_(e) > 0) open_.clear_slot(e, spec_);
    open_steps_.setZero();
  }
  /// Empties the ring and the open episodes.
  void clear() {
    discard_open();
    size_ = 0;
    cursor_ = 0;
    added_ = 0;
  }

  /// Appends one batched env step to every copy's open episode.
  /// @param obs obs_dim × E·N and @param masks n_actions × E·N: what the agents saw and could do;
  /// @param state state_dim × E; @param actions_in E·N actions taken; @param team_rewards E;
  /// @param term, @param trunc E flags of the step's end; for a copy that ended,
  /// @param final_obs, @param final_state, @param final_masks (same shapes as obs, state, masks)
  /// hold the observation after its last step (the env's final observation before its reset).
  /// @throws remarl::Error on wrong shapes, or when an episode runs past max_steps without ending.
  void add_step(const Eigen::Ref<const Matrix>& obs, const Eigen::Ref<const FlagMatrix>& masks,
                const Eigen::Ref<const Matrix>& state, const Eigen::Ref<const VectorI>& actions_in,
                const Eigen::Ref<const Vector>& team_rewards, const Eigen::Ref<const Flags>& term,
                const Eigen::Ref<const Flags>& trunc, const Eigen::Ref<const Matrix>& final_obs,
                const Eigen::Ref<const Matrix>& final_state, const Eigen::Ref<const FlagMatrix>& final_masks) {
    constexpr const char* where = "remarl::EpisodeBuffer::add_step";
    const Index E = spec_.num_envs, N = spec_.num_agents, T = spec_.max_steps, t1 = T + 1;
    check_shape(obs, spec_.obs_dim, E * N, where, "observations", "obs_dim x num_envs*num_agents");
    check_shape(masks, spec_.n_actions, E * N, where, "action masks", "n_actions x num_envs*num_agents");
    check_shape(state, spec_.state_dim, E, where, "state", "state_dim x num_envs");
    check_shape(actions_in, E * N, 1, where, "actions", "num_envs*num_agents x 1");
    check_shape(team_rewards, E, 1, where, "rewards", "num_envs x 1");
    check_shape(term, E, 1, where, "terminated", "num_envs x 1");
    check_shape(trunc, E, 1, where, "truncated", "num_envs x 1");
    check_shape(final_obs, spec_.obs_dim, E * N, where, "final observations", "obs_dim x num_envs*num_agents");
    check_shape(final_state, spec_.state_dim, E, where, "final state", "state_dim x num_envs");
    check_shape(final_masks, spec_.n_actions, E * N, where, "final masks", "n_actions x num_envs*num_agents");
    for (Index e = 0; e < E; ++e) {
      const Index t = open_steps_(e);
      const bool ends = term(e) != 0 || trunc(e) != 0;
      REMARL_CHECK(t < T && (t + 1 < T || ends), where, ": copy ", e, "'s episode runs past max_steps = ", T,
                   " without ending; build the buffer with the env's episode limit (EpisodeSpec::max_steps)");
      open_.observations.middleCols((e * t1 + t) * N, N) = obs.middleCols(e * N, N);
      open_.action_masks.middleCols((e * t1 + t) * N, N) = masks.middleCols(e * N, N);
      open_.states.col(e * t1 + t) = state.col(e);
      open_.actions.segment((e * T + t) * N, N) = actions_in.segment(e * N, N);
      open_.rewards(e * T + t) = team_rewards(e);
      open_.terminated(e * T + t) = term(e) != 0 ? 1 : 0;
      open_.filled(e * T + t) = 1;
      open_steps_(e) = t + 1;
      if (!ends) continue;
      open_.observations.middleCols((e * t1 + t + 1) * N, N) = final_obs.middleCols(e * N, N);
      open_.action_masks.middleCols((e * t1 + t + 1) * N, N) = final_masks.middleCols(e * N, N);
      open_.states.col(e * t1 + t + 1) = final_state.col(e);
      open_.lengths(e) = t + 1;
      copy_slot(open_, e, cursor_, spec_);
      open_.clear_slot(e, spec_);
      open_steps_(e) = 0;
      cursor_ = cursor_ + 1 == spec_.capacity ? 0 : cursor_ + 1;
      if (size_ < spec_.capacity) ++size_;
      ++added_;
    }
  }

  /// Draws `out.batch_size()` committed episodes uniformly with replacement using `rng` only
  /// and writes them time-major into `out`. Allocates nothing.
  void sample(Rng& rng, EpisodeBatch& out) const {
    REMARL_CHECK(size_ >= 1, "remarl::EpisodeBuffer::sample: no complete episode stored yet; add episodes first");
    REMARL_CHECK(out.spec() == spec_, "remarl::EpisodeBuffer::sample: the batch was built for another EpisodeSpec; "
                 "build it with EpisodeBatch(buffer.spec(), batch_size)");
    const Index B = out.batch_size(), N = spec_.num_agents, T = spec_.max_steps, t1 = T + 1;
    out.max_length = 0;
    for (Index b = 0; b < B; ++b) {
      const auto c = static_cast<Index>(rng.below(static_cast<std::uint64_t>(size_)));
      out.indices(b) = c;
      out.lengths(b) = lengths(c);
      out.max_length = std::max<Index>(out.max_length, lengths(c));
      for (Index t = 0; t < t1; ++t) {
        out.observations.middleCols((t * B + b) * N, N) = observations.middleCols((c * t1 + t) * N, N);
        out.action_masks.middleCols((t * B + b) * N, N) = action_masks.middleCols((c * t1 + t) * N, N);
        out.states.col(t * B + b) = states.col(c * t1 + t);
      }
      for (Index t = 0; t < T; ++t) {
        out.actions.segment((t * B + b) * N, N) = actions.segment((c * T + t) * N, N);
        out.rewards(t * B + b) = rewards(c * T + t);
        out.terminated(t * B + b) = terminated(c * T + t);
        out.filled(t * B + b) = filled(c * T + t);
      }
    }
  }

  /// Writes the committed episodes, cursor and counters under `prefix` (Writer as
  /// CheckpointWriter: `put(key, dense)`, `put(key, std::int64_t)`), with the spec so `load`
  /// refuses another one.
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    const std::string p(prefix);
    const Index n = size_, t1 = spec_.max_steps + 1, T = spec_.max_steps, N = spec_.num_agents;
    for (const auto& [name, v] : spec_fields()) w.put(p + name, static_cast<std::int64_t>(v));
    w.put(p + "size", static_cast<std::int64_t>(size_));
    w.put(p + "cursor", static_cast<std::int64_t>(cursor_));
    w.put(p + "added", added_);
    w.put(p + "observations", observations.leftCols(n * t1 * N));
    w.put(p + "action_masks", action_masks.leftCols(n * t1 * N));
    w.put(p + "states", states.leftCols(n * t1));
    w.put(p + "actions", actions.head(n * T * N));
    w.put(p + "rewards", rewards.head(n * T));
    w.put(p + "terminated", terminated.head(n * T));
    w.put(p + "filled", filled.head(n * T));
    w.put(p + "lengths", lengths.head(n));
  }

  /// Reads what `save` wrote under `prefix` (every key checked before the buffer changes); the
  /// open episodes are discarded.
  template <class Reader>
  void load(const Reader& r, std::string_view prefix) {
    const std::string p(prefix);
    for (const auto& [name, v] : spec_fields()) {
      const auto got = r.template get<std::int64_t>(p + name);
      REMARL_CHECK(got == v, "remarl::EpisodeBuffer::load: '", p, name, "' is ", got, " vs expected ", v,
                   " (this buffer's EpisodeSpec). Load into a buffer built with the checkpoint's settings");
    }
    const auto size = r.template get<std::int64_t>(p + "size");
    const auto cursor = r.template get<std::int64_t>(p + "cursor");
    const auto added = r.template get<std::int64_t>(p + "added");
    constexpr const char* where = "remarl::EpisodeBuffer::load";
    check_ring_counters(where, p, size, cursor, added, spec_.capacity);
    const Index n = static_cast<Index>(size), t1 = spec_.max_steps + 1, T = spec_.max_steps, N = spec_.num_agents;
    Matrix o, s;
    FlagMatrix m;
    VectorI a, len;
    Vector rw;
    Flags te, fi;
    r.get(p + "observations", o, spec_.obs_dim, n * t1 * N);
    r.get(p + "action_masks", m, spec_.n_actions, n * t1 * N);
    r.get(p + "states", s, spec_.state_dim, n * t1);
    r.get(p + "actions", a, n * T * N, 1);
    r.get(p + "rewards", rw, n * T, 1);
    r.get(p + "terminated", te, n * T, 1);
    r.get(p + "filled", fi, n * T, 1);
    r.get(p + "lengths", len, n, 1);
    check_entry_indices(where, p + "lengths", len, 1, T, "1..max_steps");
    check_entry_indices(where, p + "actions", a, 0, spec_.n_actions - 1, "action indices 0..n_actions - 1");
    check_entry_indices(where, p + "action_masks", m, 0, 1, "flags");
    check_entry_indices(where, p + "terminated", te, 0, 1, "flags");
    check_entry_finite(where, p + "observations", o);
    check_entry_finite(where, p + "states", s);
    check_entry_finite(where, p + "rewards", rw);
    for (Index c = 0; c < n; ++c)  // an episode fills exactly its first lengths(c) steps
      for (Index t = 0; t < T; ++t)
        REMARL_CHECK(fi(c * T + t) == (t < len(c) ? 1 : 0), where, ": entry '", p, "filled' element ", c * T + t,
                     " is ", int{fi(c * T + t)}, ", expected ", t < len(c) ? 1 : 0, " (episode ", c, " has length ",
                     len(c), ")");
    observations.leftCols(n * t1 * N) = o;
    action_masks.leftCols(n * t1 * N) = m;
    states.leftCols(n * t1) = s;
    actions.head(n * T * N) = a;
    rewards.head(n * T) = rw;
    terminated.head(n * T) = te;
    filled.head(n * T) = fi;
    lengths.head(n) = len;
    size_ = n;
    cursor_ = static_cast<Index>(cursor);
    added_ = added;
    discard_open();
  }

 private:
  struct Open : EpisodeColumns {
    void allocate_open(const EpisodeSpec& s) { allocate(s, s.num_envs); }
    void clear_slot(Index c, const EpisodeSpec& s) { EpisodeColumns::clear_slot(c, s); }
  };
  [[nodiscard]] std::array<std::pair<const char*, Index>, 7> spec_fields() const {
    return {{{"capacity", spec_.capacity}, {"max_steps", spec_.max_steps}, {"num_envs", spec_.num_envs},
             {"num_agents", spec_.num_agents}, {"obs_dim", spec_.obs_dim}, {"state_dim", spec_.state_dim},
             {"n_actions", spec_.n_actions}}};
  }

  EpisodeSpec spec_;
  Open open_;
  VectorI open_steps_;
  Index size_ = 0;
  Index cursor_ = 0;
  std::int64_t added_ = 0;
};

}  // namespace remarl

#endif  // REMARL_BUFFERS_EPISODE_BUFFER_HPP
