// remarl/algorithms/per_agent_adam.hpp — one Adam (and one gradient-norm clip) per agent over a joint actor θ.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_PER_AGENT_ADAM_HPP
#define REMARL_ALGORITHMS_PER_AGENT_ADAM_HPP

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/adam.hpp"
#include "remarl/nn/clip_grad_norm.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Per-agent optimisers over the flat θ of unshared actors (MultiAgentActor with `shared = false`):
/// agent i's parameters are network i's block `θ.segment(i·P, P)` and, for a Gaussian policy, its
/// log σ block `θ.segment(log_std_offset + i·A, A)`. `step(i, g, θ, lr, max_norm)` gathers agent
/// i's part of the joint gradient, clips it to `max_norm` on its own, takes agent i's Adam step
/// and writes the part back; the other agents' parameters and moments are untouched (a joint
/// Adam would decay their moments and move them). The sequential and opponent-shaping learners
/// (HAPPO, POLA) update one agent at a time with it.
class PerAgentAdam {
 public:
  using State = std::vector<nn::Adam::State>;

  PerAgentAdam() = default;
  /// @param agents N; @param net_params P; @param log_std_offset where the log σ blocks start in θ
  /// (N·P); @param log_std_dim A (0: no log σ, e.g. discrete actions).
  PerAgentAdam(Index agents, Index net_params, Index log_std_offset, Index log_std_dim, const nn::AdamConfig& config)
      : P_(net_params), ls_off_(log_std_offset), A_(log_std_dim) {
    REMARL_CHECK(agents >= 1 && net_params >= 1 && log_std_dim >= 0, "remarl::PerAgentAdam: ", agents, " agents, ",
                 net_params, " network parameters, log σ size ", log_std_dim, ", expected >= 1, >= 1, >= 0");
    adam_.assign(static_cast<std::size_t>(agents), nn::Adam(P_ + A_, config));
    theta_i_.setZero(P_ + A_);
    grad_i_.setZero(P_ + A_);
  }

  [[nodiscard]] Index agents() const noexcept { return static_cast<Index>(adam_.size()); }
  /// Parameters of one agent (P + A).
  [[nodiscard]] Index agent_size() const noexcept { return P_ + A_; }
  [[nodiscard]] const nn::Adam& optimizer(Index i) const { return adam_.at(static_cast<std::size_t>(i)); }

  /// Agent i's part of a joint vector (θ or a gradient) into `part` (size agent_size()).
  template <class From, class To>
  void gather(const From& full, Index i, To& part) const {
    part.head(P_) = full.segment(i * P_, P_);
    if (A_ > 0) part.tail(A_) = full.segment(ls_off_ + i * A_, A_);
  }
  /// The inverse of gather.
  template <class From, class To>
  void scatter(const From& part, Index i, To& full) const {
    full.segment(i * P_, P_) = part.head(P_);
    if (A_ > 0) full.segment(ls_off_ + i * A_, A_) = part.tail(A_);
  }

  /// Agent i's step from the joint gradient `grad` (only agent i's part is read): clip that part
  /// to `max_grad_norm`, Adam step with `lr` on agent i's part of `theta`. Returns the pre-clip norm.
  double step(Index i, const Vector& grad, Vector& theta, Scalar lr, double max_grad_norm) {
    gather(grad, i, grad_i_);
    return step_part(i, grad_i_, theta, lr, max_grad_norm);
  }
  /// Same with agent i's gradient already gathered (`grad_i`, size agent_size(); clipped in place).
  double step_part(Index i, Vector& grad_i, Vector& theta, Scalar lr, double max_grad_norm) {
    check_shape(grad_i, agent_size(), 1, "remarl::PerAgentAdam::step", "grad_i", "one agent's parameter count");
    gather(theta, i, theta_i_);
    const double norm = nn::clip_grad_norm({grad_i}, max_grad_norm);
    adam_.at(static_cast<std::size_t>(i)).step(theta_i_, grad_i, lr);
    scatter(theta_i_, i, theta);
    return norm;
  }

  /// Copies every agent's moments and step into `s` (reusing its storage).
  void state_into(State& s) const {
    s.resize(adam_.size());
    for (std::size_t i = 0; i < adam_.size(); ++i) {
      const auto& a = adam_[i].state();
      s[i].m = a.m;
      s[i].v = a.v;
      s[i].step = a.step;
    }
  }
  void restore(const State& s) {
    REMARL_CHECK(s.size() == adam_.size(), "remarl::PerAgentAdam::restore: the state has ", s.size(),
                 " agent optimisers, expected ", adam_.size());
    for (std::size_t i = 0; i < adam_.size(); ++i) adam_[i].restore(s[i]);
  }

  /// Writes `<prefix>agent<i>_adam_m`, `_v`, `_step` for every agent (train/checkpoint.hpp's writer).
  template <class Writer>
  void save(Writer& w, std::string_view prefix) const {
    for (std::size_t i = 0; i < adam_.size(); ++i) {
      const auto& a = adam_[i].state();
      const std::string k = key(prefix, i);
      w.put(k + "_m", a.m);
      w.put(k + "_v", a.v);
      w.put(k + "_step", a.step);
    }
  }
  /// Reads what `save` wrote into `s` (shapes checked against this object); changes nothing here.
  template <class Reader>
  void read(const Reader& r, std::string_view prefix, State& s) const {
    state_into(s);
    for (std::size_t i = 0; i < adam_.size(); ++i) {
      const std::string k = key(prefix, i);
      r.get(k + "_m", s[i].m, s[i].m.size(), 1);
      r.get(k + "_v", s[i].v, s[i].v.size(), 1);
      s[i].step = r.template get<std::int64_t>(k + "_step");
      check_entry_finite("remarl::PerAgentAdam::read", k + "_m", s[i].m);
      check_entry_finite("remarl::PerAgentAdam::read", k + "_v", s[i].v);
      check_entry_range("remarl::PerAgentAdam::read", k + "_step", s[i].step, 0, kMaxLoadedCounter);
    }
  }

 private:
  static std::string key(std::string_view prefix, std::size_t i) {
    return std::string(prefix) + "agent" + std::to_string(i) + "_adam";
  }

  Index P_ = 0, ls_off_ = 0, A_ = 0;
  std::vector<nn::Adam> adam_;
  Vector theta_i_, grad_i_;
};

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_PER_AGENT_ADAM_HPP
