// remarl-train: a tiny learner × environment session, to test the harness without PPO or SMAX.
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_TOY_SESSION_HPP
#define REMARL_EXAMPLES_TRAIN_TOY_SESSION_HPP

#include <chrono>
#include <cmath>
#include <memory>
#include <thread>
#include <vector>

#include "registry.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl_train {

/// Two agents share a softmax policy over 3 actions per state (4 states). The team scores 1
/// when both play `state % 3`; an episode lasts 4 steps and is "won" with a return >= 3.
/// The update is a K-level policy gradient from the same base parameters (level k weights the
/// other agent's actions by its level-(k-1) / base probability ratio, as ReMAPPO's eq. 7 does),
/// plus a tabular value baseline ("critic"). Copies are stepped in a parallel_for, each with
/// its own Rng stream, and reduced in copy order, so results do not depend on the threads.
/// A learner-level Rng drops one random copy from each update's gradient: a stream that the
/// checkpoint must carry for resume to be exact.
class ToySession final : public remarl::TrainingSession {
 public:
  static constexpr int kStates = 4, kActions = 3, kLength = 4, kRollout = 8;

  ToySession(int levels, int num_envs, std::uint64_t seed, int threads, double lr, int delay_ms)
      : levels_(levels), num_envs_(num_envs), lr_(lr), delay_ms_(delay_ms), pool_(threads),
        theta_(remarl::VectorD::Zero(kStates * kActions)), value_(remarl::VectorD::Zero(kStates)),
        learner_rng_(remarl::Rng::stream(seed, 1)), copies_(static_cast<std::size_t>(num_envs)) {}

  [[nodiscard]] int recursion_levels() const override { return levels_ > 1 ? levels_ : 0; }
  /// The PPO family's statistic columns (the toy's policy-gradient analogues of them).
  [[nodiscard]] std::vector<remarl::MetricSpec> metrics() const override {
    std::vector<remarl::MetricSpec> m;
    for (const char* name : {"actor_loss", "critic_loss", "entropy", "approx_kl"})
      m.push_back({name, remarl::MetricSpec::Kind::kMean, true});
    return m;
  }

  remarl::UpdateReport update() override {
    if (delay_ms_ > 0) std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms_));
    // Rollout: each copy fills its own samples.
    remarl::parallel_for(&pool_, num_envs_, [&](remarl::Index b, remarl::Index e) {
      for (remarl::Index c = b; c < e; ++c) rollout(copies_[static_cast<std::size_t>(c)]);
    });
    const auto skip = static_cast<std::size_t>(learner_rng_.below(static_cast<std::uint64_t>(num_envs_)));
    remarl::UpdateReport rep;
    rep.env_steps = static_cast<std::int64_t>(num_envs_) * kRollout;
    const remarl::VectorD base = theta_;
    remarl::VectorD prev = base, next = base;
    double actor_loss = 0.0;
    for (int k = 1; k <= levels_; ++k) {
      remarl::VectorD grad = remarl::VectorD::Zero(base.size());
      actor_loss = 0.0;
      for (std::size_t c = 0; c < copies_.size(); ++c) {
        if (c == skip && copies_.size() > 1) continue;
        for (const auto& s : copies_[c].samples) {
          const double adv = s.reward - value_(s.state);
          for (int i = 0; i < 2; ++i) {
            const int other = s.actions[1 - i];
            // Non-self factor pi^(k-1)(a_j) / pi(a_j) (eq. 7), a constant weight.
            const double w = prob(prev, s.state, other) / prob(base, s.state, other);
            for (int a = 0; a < kActions; ++a) {
              const double p = prob(base, s.state, a);
              grad(s.state * kActions + a) += w * adv * ((a == s.actions[i]) - p);
            }
            actor_loss -= w * adv * std::log(prob(base, s.state, s.actions[i]));
          }
        }
      }
      next = base + lr_ * grad / static_cast<double>(num_envs_);
      if (levels_ > 1) rep.level_steps.push_back(std::sqrt(squared_distance(next, prev)));
      prev = next;
    }
    theta_ = next;
    // Critic: one averaged regression step of V(s) toward the rewards (level 1 only).
    remarl::VectorD vg = remarl::VectorD::Zero(kStates);
    double critic_loss = 0.0, n = 0.0;
    for (const auto& copy : copies_)
      for (const auto& s : copy.samples) {
        vg(s.state) += s.reward - value_(s.state);
        critic_loss += 0.5 * (s.reward - value_(s.state)) * (s.reward - value_(s.state));
        n += 1.0;
      }
    value_ += 0.5 * vg / n;
    double entropy = 0.0;
    for (int st = 0; st < kStates; ++st)
      for (int a = 0; a < kActions; ++a) entropy -= prob(theta_, st, a) * std::log(prob(theta_, st, a)) / kStates;
    rep.metrics = {actor_loss / n, critic_loss / n, entropy, squared_distance(theta_, base)};
    rep.gradient_evaluations = levels_ + 1;
    for (auto& copy : copies_) {
      rep.train_return_sum += copy.finished_return_sum;
      rep.train_episodes += copy.finished;
      copy.finished_return_sum = 0.0;
      copy.finished = 0;
    }
    return rep;
  }

  remarl::EvalReport evaluate(std::int64_t episodes, std::uint64_t seed) override {
    remarl::Rng rng(seed);
    remarl::EvalReport r;
    for (std::int64_t ep = 0; ep < episodes; ++ep) {
      double ret = 0.0;
      for (int t = 0; t < kLength; ++t) {
        const int st = static_cast<int>(rng.below(kStates));
        int best = 0;
        for (int a = 1; a < kActions; ++a)
          if (theta_(st * kActions + a) > theta_(st * kActions + best)) best = a;
        ret += best == st % kActions ? 1.0 : 0.0;
      }
      r.win_rate += ret >= 3 ? 1.0 : 0.0;
      r.draw_rate += ret == 2 ? 1.0 : 0.0;
      r.mean_return += ret;
    }
    r.episodes = episodes;
    r.win_rate /= static_cast<double>(episodes);
    r.draw_rate /= static_cast<double>(episodes);
    r.mean_return /= static_cast<double>(episodes);
    return r;
  }

  void reseed(std::uint64_t seed) override {
    for (std::size_t c = 0; c < copies_.size(); ++c) {
      Copy& copy = copies_[c];
      copy.rng = remarl::Rng::stream(seed, c);
      copy.state = static_cast<int>(copy.rng.below(kStates));
      copy.t = 0;
      copy.ret = 0.0;
      copy.finished_return_sum = 0.0;
      copy.finished = 0;
    }
  }

  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override {
    const std::string p(prefix);
    w.put(p + "theta", theta_);
    w.put(p + "value", value_);
    w.put(p + "learner_rng", learner_rng_);
  }
  [[nodiscard]] remarl::CheckpointGrowth checkpoint_growth() const override { return {}; }  // fixed-size state only
  void load(const remarl::CheckpointReader& r, std::string_view prefix) override {
    const std::string p(prefix);
    r.get(p + "theta", theta_, theta_.size(), 1);
    r.get(p + "value", value_, value_.size(), 1);
    learner_rng_ = r.get_rng(p + "learner_rng");
  }

  [[nodiscard]] const remarl::VectorD& parameters() const noexcept { return theta_; }

 private:
  struct Sample {
    int state;
    int actions[2];
    double reward;
  };
  struct Copy {
    remarl::Rng rng;
    int state = 0, t = 0;
    double ret = 0.0, finished_return_sum = 0.0;
    std::int64_t finished = 0;
    std::vector<Sample> samples;
  };

  // A plain loop: GCC 12 warns (falsely) on Eigen's AVX-512 reduction of a double difference.
  [[nodiscard]] static double squared_distance(const remarl::VectorD& a, const remarl::VectorD& b) {
    double s = 0.0;
    for (remarl::Index i = 0; i < a.size(); ++i) s += (a(i) - b(i)) * (a(i) - b(i));
    return s;
  }

  [[nodiscard]] static double prob(const remarl::VectorD& th, int s, int a) {
    double z = 0.0, m = th(s * kActions);
    for (int b = 1; b < kActions; ++b) m = std::max(m, th(s * kActions + b));
    for (int b = 0; b < kActions; ++b) z += std::exp(th(s * kActions + b) - m);
    return std::exp(th(s * kActions + a) - m) / z;
  }

  void rollout(Copy& c) const {
    c.samples.clear();
    for (int t = 0; t < kRollout; ++t) {
      Sample s{c.state, {0, 0}, 0.0};
      for (int i = 0; i < 2; ++i) {
        double u = c.rng.uniform(), acc = 0.0;
        int a = kActions - 1;
        for (int b = 0; b < kActions; ++b) {
          acc += prob(theta_, c.state, b);
          if (u < acc) {
            a = b;
            break;
          }
        }
        s.actions[i] = a;
      }
      s.reward = (s.actions[0] == c.state % kActions && s.actions[1] == c.state % kActions) ? 1.0 : 0.0;
      c.samples.push_back(s);
      c.ret += s.reward;
      if (++c.t == kLength) {
        c.finished_return_sum += c.ret;
        ++c.finished;
        c.ret = 0.0;
        c.t = 0;
      }
      c.state = static_cast<int>(c.rng.below(kStates));
    }
  }

  int levels_, num_envs_;
  double lr_;
  int delay_ms_;
  mutable remarl::ThreadPool pool_;
  remarl::VectorD theta_, value_;
  remarl::Rng learner_rng_;
  std::vector<Copy> copies_;
};

/// Registers the toy algorithm ("toy", K in [1, 4]) and env family ("toy:match") in `reg`.
inline void register_toy(Registry& reg) {
  AlgorithmInfo a;
  a.name = "toy";
  a.description = "K-level policy gradient on the toy matching game (tests only)";
  a.default_k = 1;
  a.min_k = 1;
  a.max_k = 4;
  a.settings = {make_spec("toy_lr", Kind::kFloat, 0.5, "toy learning rate", {}, 0.0, 100.0, "toy"),
                make_spec("toy_delay_ms", Kind::kInt, std::int64_t{0}, "sleep per update (for kill tests)", {}, 0,
                          10000, "toy")};
  reg.add_algorithm(a);
  reg.add_family({"toy", "toy matching game", [] { return std::vector<std::string>{"match"}; }});
  reg.add_factory("toy", "toy", [](const SessionRequest& r) -> std::unique_ptr<remarl::TrainingSession> {
    return std::make_unique<ToySession>(static_cast<int>(r.settings.get_int("k")),
                                        static_cast<int>(r.settings.get_int("num_envs")), r.seed, r.threads,
                                        r.settings.get_float("toy_lr"),
                                        static_cast<int>(r.settings.get_int("toy_delay_ms")));
  });
}

/// A registry holding only the toy algorithm and game (built once; for tests).
inline const Registry& toy_registry() {
  static const Registry r = [] {
    Registry reg;
    register_toy(reg);
    return reg;
  }();
  return r;
}

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_TOY_SESSION_HPP
