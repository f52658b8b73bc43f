// remarl/train/episode_tracker.hpp — EpisodeStats and the per-copy return tracker every runner and evaluation shares.
// SPDX-License-Identifier: MIT
#ifndef REMARL_TRAIN_EPISODE_TRACKER_HPP
#define REMARL_TRAIN_EPISODE_TRACKER_HPP

#include "remarl/core/abi.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Episodes that finished during one collection or evaluation.
struct EpisodeStats {
  Index episodes = 0;        ///< completed episodes
  double mean_return = 0.0;  ///< mean over them of Σ_t (mean over agents of r_i,t)
  double win_rate = 0.0;     ///< fraction whose copy reported success() at the end
  Index env_steps = 0;       ///< copy-steps taken (num_steps · num_envs for a collection)
};

namespace detail {

/// Tracks per-copy running returns and folds finished episodes into EpisodeStats.
class EpisodeTracker {
 public:
  void reset(Index num_envs) {
    running_.setZero(num_envs);
    sum_ = 0.0;
    wins_ = 0;
    episodes_ = 0;
  }
  void begin() {
    sum_ = 0.0;
    wins_ = 0;
    episodes_ = 0;
  }
  /// Adds one step's team rewards (mean over agents) and closes finished episodes.
  /// Returns the number of episodes that ended at this step.
  template <class Env>
  Index add(const Env& env, Index limit = -1) {
    const Matrix& r = env.rewards();
    const Flags& term = env.terminated();
    const Flags& trunc = env.truncated();
    const Flags& succ = env.success();
    Index ended = 0;
    for (Index e = 0; e < running_.size(); ++e) {
      running_(e) += r.col(e).template cast<double>().mean();
      if (term(e) || trunc(e)) {
        if (limit < 0 || episodes_ < limit) {
          sum_ += running_(e);
          wins_ += succ(e) ? 1 : 0;
          ++episodes_;
          ++ended;
        }
        running_(e) = 0.0;
      }
    }
    return ended;
  }
  [[nodiscard]] Index episodes() const noexcept { return episodes_; }
  [[nodiscard]] EpisodeStats stats(Index env_steps) const {
    EpisodeStats s;
    s.episodes = episodes_;
    s.env_steps = env_steps;
    if (episodes_ > 0) {
      s.mean_return = sum_ / static_cast<double>(episodes_);
      s.win_rate = static_cast<double>(wins_) / static_cast<double>(episodes_);
    }
    return s;
  }

 private:
  VectorD running_;
  double sum_ = 0.0;
  Index wins_ = 0, episodes_ = 0;
};

}  // namespace detail

}  // namespace remarl

#endif  // REMARL_TRAIN_EPISODE_TRACKER_HPP
