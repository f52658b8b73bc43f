// remarl/algorithms/value_critic.hpp — the value critic V(s) or V(o_i) and MAPPO's ValueNorm.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ALGORITHMS_VALUE_CRITIC_HPP
#define REMARL_ALGORITHMS_VALUE_CRITIC_HPP

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "remarl/algorithms/agent_input.hpp"
#include "remarl/concepts/network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/mlp.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// What the value function sees.
enum class CriticInput {
  kState,        ///< MAPPO: centralised V(s) on the copy's global state, one value per copy
  kObservation,  ///< IPPO: V(o_i) on [o_i ; one-hot agent id], one value per agent column
};

/// Running return statistics of MAPPO's ValueNorm (Yu et al. 2022): debiased exponential
/// moving averages, updated once per iteration with the batch's returns.
struct ValueNormStats {
  double mean = 0.0;     ///< EMA of the batch means of the returns
  double mean_sq = 0.0;  ///< EMA of the batch means of the squared returns
  double debias = 0.0;   ///< EMA of 1 (1 − β^n after n updates): divides the two above
  /// μ and σ = sqrt(max(E[R²] − μ², 1e-2)) (MAPPO's variance floor); (0, 1) before any update.
  [[nodiscard]] double mu() const noexcept { return debias > 0 ? mean / debias : 0.0; }
  [[nodiscard]] double sigma() const noexcept {
    if (!(debias > 0)) return 1.0;
    const double m = mean / debias;
    return std::sqrt(std::max(mean_sq / debias - m * m, 1e-2));
  }
  /// One update with a batch's mean return and mean squared return.
  void update(double batch_mean, double batch_mean_sq, double beta) noexcept {
    mean = beta * mean + (1.0 - beta) * batch_mean;
    mean_sq = beta * mean_sq + (1.0 - beta) * batch_mean_sq;
    debias = beta * debias + (1.0 - beta);
  }
};

/// MAPPO's ValueNorm: the critic learns returns standardised by running statistics, `(R − μ)/σ`,
/// and its outputs are de-standardised, `μ + σ·V`. Per batch: `observe(returns)` once (before
/// the critic's minibatches); the old values of the clipped loss are standardised with the
/// statistics before the batch (`old_value`), the targets with those after it (`target`).
/// Disabled, every map is the identity.
class ValueNorm {
 public:
  ValueNorm(bool enabled, double beta) : enabled_(enabled), beta_(beta) {
    REMARL_CHECK(beta > 0 && beta < 1, "remarl::ValueNorm: beta is ", beta, ", expected in (0, 1)");
  }
  [[nodiscard]] bool enabled() const noexcept { return enabled_; }
  [[nodiscard]] const ValueNormStats& stats() const noexcept { return stats_; }
  /// @throws remarl::Error (naming `who`) when `s` are not running statistics.
  void set_stats(const ValueNormStats& s, const char* who = "remarl::ValueNorm::set_stats") {
    REMARL_CHECK(std::isfinite(s.mean) && std::isfinite(s.mean_sq) && std::isfinite(s.debias) && s.debias >= 0 &&
                     s.debias <= 1 && s.mean_sq >= 0,
                 who, ": (mean ", s.mean, ", mean_sq ", s.mean_sq, ", debias ", s.debias,
                 ") are not running statistics (expected finite values, mean_sq >= 0, debias in [0, 1])");
    stats_ = s;
  }
  /// Marks a new batch: the next `observe` counts it (once, however often it is called).
  void new_batch() noexcept { pending_ = enabled_; }
  /// Adds one batch's returns (`rows × T`) to the statistics; with `active` (index `t·rows + r`)
  /// only the entries flagged 1 count.
  void observe(const Matrix& returns, const Flags* active) {
    if (!pending_) return;  // disabled, or this batch already counted
    old_ = {stats_.mu(), stats_.sigma()};
    double sum = 0.0, sum_sq = 0.0, n = 0.0;
    for (Index t = 0; t < returns.cols(); ++t)
      for (Index r = 0; r < returns.rows(); ++r) {
        if (active != nullptr && !(*active)(t * returns.rows() + r)) continue;
        const double v = returns(r, t);
        sum += v;
        sum_sq += v * v;
        n += 1.0;
      }
    if (n > 0) stats_.update(sum / n, sum_sq / n, beta_);
    new_ = {stats_.mu(), stats_.sigma()};
    pending_ = false;
  }
  /// A return standardised with the statistics after the batch (the critic's target).
  [[nodiscard]] Scalar target(Scalar ret) const noexcept {
    return enabled_ ? static_cast<Scalar>((ret - new_[0]) / new_[1]) : ret;
  }
  /// An old critic value standardised with the statistics it was predicted under.
  [[nodiscard]] Scalar old_value(Scalar v) const noexcept {
    return enabled_ ? static_cast<Scalar>((v - old_[0]) / old_[1]) : v;
  }
  /// De-standardises raw critic outputs in place (the current statistics).
  void denormalize(Vector& values) const {
    if (!enabled_) return;
    const auto mu = static_cast<Scalar>(stats_.mu()), sigma = static_cast<Scalar>(stats_.sigma());
    values = (values.array() * sigma + mu).matrix();
  }

 private:
  bool enabled_;
  double beta_;
  bool pending_ = false;
  ValueNormStats stats_;
  std::array<double, 2> old_{0.0, 1.0}, new_{0.0, 1.0};  // (μ, σ) before / after this batch
};

/// Shape of a ValueCritic.
struct ValueCriticSpec {
  CriticInput input = CriticInput::kState;
  Index num_agents = 1;
  Index obs_dim = 1;
  Index state_dim = 1;
  std::vector<Index> hidden;
};

/// A value critic as a pure function of its flat parameters φ (the learner owns φ): MAPPO's
/// centralised V(s) on a copy's state (one value per copy), or IPPO's V(o_i) on
/// `[o_i ; one-hot i]` (one value per agent column `e·N + i`).
///
/// @tparam Net the value network (concepts/network.hpp), one output; `ValueCritic` is
/// `BasicValueCritic<nn::Mlp>`, built from `spec.hidden`.
template <class Net>
  requires(check_network<Net>())  // Network<Net>, with one static_assert naming what is missing
class BasicValueCritic {
 public:
  /// The network built from `spec.hidden` (Net constructible from the layer sizes, as nn::Mlp is).
  explicit BasicValueCritic(const ValueCriticSpec& spec)
    requires std::constructible_from<Net, std::vector<Index>>
      : BasicValueCritic(spec, Net(nn::layer_sizes(input_dim_of(spec), spec.hidden, 1))) {}

  /// A user-supplied value network: input state_dim (V(s)) or obs_dim + N (V(o_i) with the
  /// one-hot), one output; `spec.hidden` is not read.
  /// @throws remarl::Error when the network's sizes do not fit the spec.
  BasicValueCritic(const ValueCriticSpec& spec, Net net) : spec_(spec), net_(std::move(net)) {
    REMARL_CHECK(net_.input_size() == input_dim_of(spec) && net_.output_size() == 1,
                 "remarl::ValueCritic: the network maps ", net_.input_size(), " -> ", net_.output_size(), " vs ",
                 input_dim_of(spec), " -> 1 (", spec.input == CriticInput::kState ? "state_dim" : "obs_dim + N agents",
                 " -> one value); build the network with those sizes");
  }

  [[nodiscard]] const ValueCriticSpec& spec() const noexcept { return spec_; }
  /// True for V(o_i) (one value per agent column), false for V(s).
  [[nodiscard]] bool per_agent() const noexcept { return spec_.input == CriticInput::kObservation; }
  [[nodiscard]] const Net& network() const noexcept { return net_; }
  [[nodiscard]] Index input_dim() const noexcept { return static_cast<Index>(net_.input_size()); }
  [[nodiscard]] Index num_parameters() const noexcept { return static_cast<Index>(net_.num_parameters()); }

  /// PPO's initialisation: orthogonal, hidden gain √2, value head 1.
  void init(Vector& phi, Rng& init) const {
    phi.setZero(num_parameters());
    net_.init(phi, init, 1.0f);
  }

  /// Raw critic outputs of a batch: `state` (state_dim × E) for V(s), or `obs` (obs_dim × E·N).
  void values(const Vector& phi, const Matrix& obs, const Matrix& state, Vector& out) {
    if (per_agent()) {
      check_shape(obs, spec_.obs_dim, -1, "remarl::ValueCritic::values", "obs", "obs_dim rows");
      agent_inputs(obs, spec_.num_agents, x_);
      out = net_.forward(phi, x_, cache_).row(0).transpose();
    } else {
      check_shape(state, spec_.state_dim, -1, "remarl::ValueCritic::values", "state", "state_dim rows");
      out = net_.forward(phi, state, cache_).row(0).transpose();
    }
  }

 private:
  static Index input_dim_of(const ValueCriticSpec& s) noexcept {
    return s.input == CriticInput::kState ? s.state_dim : s.obs_dim + s.num_agents;
  }

  ValueCriticSpec spec_;
  Net net_;
  Matrix x_;
  typename Net::Cache cache_;
};

/// The value critic on remarl's MLP (the default network).
using ValueCritic = BasicValueCritic<nn::Mlp>;

}  // namespace remarl

#endif  // REMARL_ALGORITHMS_VALUE_CRITIC_HPP
