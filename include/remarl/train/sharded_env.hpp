// remarl/train/sharded_env.hpp — one batch of env copies stepped by several ranks (data-parallel collection).
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_SHARDED_ENV_HPP
#define REMARL_TRAIN_SHARDED_ENV_HPP

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// The batch of E = P · E_l environment copies that P ranks step together, seen by every rank
/// as one MultiAgentEnv of E copies (docs/distributed.md). Rank r's `local` env holds copies
/// [r·E_l, (r+1)·E_l) (it must draw copy e's random numbers from the stream of r·E_l + e, e.g.
/// SmaxOptions::first_copy, so that its copies are the one-process copies). `step(actions)`
/// takes the actions of all E copies, steps the local copies with their slice and all-gathers
/// every rank's outputs (observations, state, rewards, flags, masks, final observations and
/// state: one message per step), so every rank holds the whole batch's outputs, bit for bit
/// those of one env of E copies.
///
/// Why the policy is not sharded too: the actor's forward pass runs on every rank over the
/// whole batch (the runner samples all columns from one stream), because a product over E_l
/// columns need not give the same bits as one over E columns (GEMM blocking depends on the
/// width). Replicating it keeps a P-rank run bit-identical to one process; the environment
/// steps and the learner's gradient chunks (ChunkedGradient) are what the ranks share.
///
/// With one rank it is a pass-through: the outputs are the local env's matrices, nothing is copied.
///
/// @tparam Env a MultiAgentEnv (discrete or continuous actions)
template <MultiAgentEnv Env>
class ShardedEnv {
 public:
  using Actions = typename Env::Actions;

  /// `local` and `comm` are not owned and must outlive this object. The local env must hold
  /// copies [rank · E_l, (rank + 1) · E_l) of the batch.
  ShardedEnv(Env& local, Communicator& comm) : env_(local), comm_(comm), p_(comm.size()) {
    const Index El = local.num_envs(), N = local.num_agents();
    E_ = El * p_;
    if (p_ == 1) return;
    observations_.setZero(local.obs_dim(), E_ * N);
    final_observations_.setZero(local.obs_dim(), E_ * N);
    state_.setZero(local.state_dim(), E_);
    final_state_.setZero(local.state_dim(), E_);
    rewards_.setZero(N, E_);
    terminated_.setZero(E_);
    truncated_.setZero(E_);
    success_.setZero(E_);
    active_.setZero(E_ * N);
    if constexpr (kDiscrete) masks_.setZero(local.n_actions(), E_ * N);
    parts_ = parts();
    std::size_t bytes = 0;
    for (const Part& x : parts_) bytes += x.bytes;
    send_.resize(bytes);
    recv_.resize(bytes * static_cast<std::size_t>(p_));
  }
  ShardedEnv(const ShardedEnv&) = delete;
  ShardedEnv& operator=(const ShardedEnv&) = delete;

  // ---- Sizes ----------------------------------------------------------------------------------
  [[nodiscard]] Index num_envs() const noexcept { return E_; }
  [[nodiscard]] Index num_agents() const { return env_.num_agents(); }
  [[nodiscard]] Index obs_dim() const { return env_.obs_dim(); }
  [[nodiscard]] Index state_dim() const { return env_.state_dim(); }
  [[nodiscard]] Index n_actions() const
    requires requires(const Env& e) { e.n_actions(); }
  {
    return env_.n_actions();
  }
  [[nodiscard]] Index action_dim() const
    requires requires(const Env& e) { e.action_dim(); }
  {
    return env_.action_dim();
  }
  /// The copies this rank steps: [first_copy(), first_copy() + local().num_envs()).
  [[nodiscard]] Index first_copy() const noexcept { return env_.num_envs() * comm_.rank(); }
  [[nodiscard]] Env& local() noexcept { return env_; }
  /// Bytes one step's exchange receives on this rank (the other ranks' outputs).
  [[nodiscard]] std::size_t bytes_per_step() const noexcept {
    return send_.size() * static_cast<std::size_t>(p_ - 1);
  }

  // ---- Reset and step -------------------------------------------------------------------------
  void reset(std::uint64_t seed) {
    env_.reset(seed);
    exchange();
  }
  /// `actions` of all E copies (E · N entries / columns); this rank steps its slice.
  /// @throws remarl::Error when the actions do not cover the whole batch.
  void step(const Actions& actions) {
    const Index N = env_.num_agents(), cols = env_.num_envs() * N;
    if (p_ == 1) {
      env_.step(actions);
      return;
    }
    if constexpr (kDiscrete) {
      REMARL_CHECK(actions.size() == E_ * N, "remarl::ShardedEnv::step: ", actions.size(), " actions, expected ",
                   E_ * N, " (every copy's agents on every rank)");
      local_actions_ = actions.segment(first_copy() * N, cols);
    } else {
      REMARL_CHECK(actions.cols() == E_ * N, "remarl::ShardedEnv::step: ", actions.cols(),
                   " action columns, expected ", E_ * N, " (every copy's agents on every rank)");
      local_actions_ = actions.middleCols(first_copy() * N, cols);
    }
    env_.step(local_actions_);
    exchange();
  }

  // ---- Outputs (the whole batch) --------------------------------------------------------------
  [[nodiscard]] const Matrix& observations() const { return p_ == 1 ? env_.observations() : observations_; }
  [[nodiscard]] const Matrix& state() const { return p_ == 1 ? env_.state() : state_; }
  [[nodiscard]] const Matrix& rewards() const { return p_ == 1 ? env_.rewards() : rewards_; }
  [[nodiscard]] const Flags& terminated() const { return p_ == 1 ? env_.terminated() : terminated_; }
  [[nodiscard]] const Flags& truncated() const { return p_ == 1 ? env_.truncated() : truncated_; }
  [[nodiscard]] const Flags& success() const { return p_ == 1 ? env_.success() : success_; }
  [[nodiscard]] const Flags& agent_active() const { return p_ == 1 ? env_.agent_active() : active_; }
  [[nodiscard]] const Matrix& final_observations() const {
    return p_ == 1 ? env_.final_observations() : final_observations_;
  }
  [[nodiscard]] const Matrix& final_state() const { return p_ == 1 ? env_.final_state() : final_state_; }
  [[nodiscard]] const FlagMatrix& action_masks() const
    requires requires(const Env& e) { e.action_masks(); }
  {
    return p_ == 1 ? env_.action_masks() : masks_;
  }

 private:
  static constexpr bool kDiscrete = DiscreteMultiAgentEnv<Env>;

  // One output: the local env's array and the whole batch's; every output is copy-major, so
  // rank r's block sits at byte offset r · bytes of the whole-batch array.
  struct Part {
    const void* local;
    void* global;
    std::size_t bytes;
  };
  template <class M>
  static Part part(const M& local, M& global) {
    return {local.data(), global.data(), static_cast<std::size_t>(local.size()) * sizeof(typename M::Scalar)};
  }
  [[nodiscard]] std::vector<Part> parts() {
    std::vector<Part> v = {part(env_.observations(), observations_),
                           part(env_.state(), state_),
                           part(env_.rewards(), rewards_),
                           part(env_.terminated(), terminated_),
                           part(env_.truncated(), truncated_),
                           part(env_.success(), success_),
                           part(env_.agent_active(), active_),
                           part(env_.final_observations(), final_observations_),
                           part(env_.final_state(), final_state_)};
    if constexpr (kDiscrete) v.push_back(part(env_.action_masks(), masks_));
    return v;
  }

  void exchange() {
    if (p_ == 1) return;
    const std::vector<Part>& ps = parts_;
    std::size_t at = 0;
    for (const Part& x : ps) {
      std::memcpy(send_.data() + at, x.local, x.bytes);
      at += x.bytes;
    }
    comm_.all_gather_bytes(send_.data(), send_.size(), recv_.data());
    for (int r = 0; r < p_; ++r) {
      const std::byte* src = recv_.data() + static_cast<std::size_t>(r) * send_.size();
      for (const Part& x : ps) {
        std::memcpy(static_cast<std::byte*>(x.global) + static_cast<std::size_t>(r) * x.bytes, src, x.bytes);
        src += x.bytes;
      }
    }
  }

  Env& env_;
  Communicator& comm_;
  int p_ = 1;
  Index E_ = 0;
  Actions local_actions_;
  Matrix observations_, final_observations_, state_, final_state_, rewards_;
  Flags terminated_, truncated_, success_, active_;
  FlagMatrix masks_;
  std::vector<Part> parts_;
  std::vector<std::byte> send_, recv_;
};

}  // namespace remarl

#endif  // REMARL_TRAIN_SHARDED_ENV_HPP
