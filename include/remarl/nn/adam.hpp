// remarl/nn/adam.hpp — Adam over one flat parameter vector, with snapshot/restore of its state.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_ADAM_HPP
#define REMARL_NN_ADAM_HPP

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <cstdint>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/load_checks.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn {

/// Adam hyper-parameters (Kingma & Ba 2015, Algorithm 1; PyTorch's names and defaults).
/// Build with designated initializers: `AdamConfig{.lr = 3e-4, .eps = 1e-5}`.
struct AdamConfig {
  double lr = 1e-3;      ///< step size α (> 0)
  double beta1 = 0.9;    ///< decay of the first moment, in [0, 1)
  double beta2 = 0.999;  ///< decay of the second moment, in [0, 1)
  double eps = 1e-8;     ///< added to √v̂ (> 0)

  /// Throws remarl::Error naming the bad field and its valid range.
  void validate() const {
    REMARL_CHECK(std::isfinite(lr) && lr > 0, "remarl::AdamConfig: lr = ", lr, ", expected a finite value > 0");
    REMARL_CHECK(beta1 >= 0 && beta1 < 1, "remarl::AdamConfig: beta1 = ", beta1, ", expected 0 <= beta1 < 1");
    REMARL_CHECK(beta2 >= 0 && beta2 < 1, "remarl::AdamConfig: beta2 = ", beta2, ", expected 0 <= beta2 < 1");
    REMARL_CHECK(std::isfinite(eps) && eps > 0, "remarl::AdamConfig: eps = ", eps, ", expected a finite value > 0");
  }
};

/// How a learner gives Adam its learning rate (learner_adam_config).
enum class AdamRate {
  kStored,   ///< the configured lr is the one Adam steps with (the off-policy and value-based learners)
  kPerStep,  ///< the learner passes its (annealed) lr to every step (the PPO family); the stored
             ///< lr is then a placeholder: the configured one, or 1 when that is 0 (which
             ///< AdamConfig rejects and an annealed run may ask for)
};

/// The one Adam configuration of remarl's learners: β1 = 0.9, β2 = 0.999, ε and lr as
/// configured (see AdamRate for the stored lr).
[[nodiscard]] inline AdamConfig learner_adam_config(double lr, double eps, AdamRate rate) {
  const bool placeholder = rate == AdamRate::kPerStep && !(lr > 0);
  return {.lr = placeholder ? 1.0 : lr, .beta1 = 0.9, .beta2 = 0.999, .eps = eps};
}

/// Adam on a flat parameter vector θ (minimises: θ ← θ − step). Bias-corrected exactly as
/// Kingma & Ba / torch.optim.Adam:
///   m ← β1 m + (1−β1) g,  v ← β2 v + (1−β2) g²,  t ← t + 1,
///   θ ← θ − lr · (m / (1−β1^t)) / (√(v / (1−β2^t)) + eps).
/// Its state (m, v, t) is a plain copyable `State`, so recursion levels can restart from the
/// same moments (a level's snapshot holds them: docs/recursion.md, "The Learner contract").
/// No allocation in `step`. @tparam T scalar of θ and the moments.
template <class T>
class BasicAdam {
 public:
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  /// Optimiser state: first and second moments and the number of steps taken.
  struct State {
    Vector m;
    Vector v;
    std::int64_t step = 0;
  };

  /// @param n number of parameters; @param config validated here.
  BasicAdam(Index n, AdamConfig config = {}) : config_(config) {
    config_.validate();
    REMARL_CHECK(n >= 0, "remarl::Adam: n = ", n, ", expected >= 0");
    state_.m = Vector::Zero(n);
    state_.v = Vector::Zero(n);
  }

  /// One Adam step with the configured learning rate.
  void step(Eigen::Ref<Vector> theta, Eigen::Ref<const Vector> grad) { step(theta, grad, static_cast<T>(config_.lr)); }

  /// One Adam step with learning rate `lr` (e.g. from a LinearSchedule, for annealing).
  void step(Eigen::Ref<Vector> theta, Eigen::Ref<const Vector> grad, T lr) {
    step_impl(theta, grad, lr, T(1), nullptr);
  }

  /// `grad *= grad_scale` (a gradient clip's factor; nothing is written when it is 1), then
  /// `step(theta, grad, lr)`, both in one pass: bit-identical to scaling first and stepping after.
  void step_scaled(Eigen::Ref<Vector> theta, Eigen::Ref<Vector> grad, T lr, T grad_scale) {
    step_impl(theta, grad, lr, grad_scale, grad_scale != T(1) ? grad.data() : nullptr);
  }

  [[nodiscard]] Index size() const noexcept { return state_.m.size(); }
  [[nodiscard]] const AdamConfig& config() const noexcept { return config_; }
  /// The current state (copy it for a snapshot).
  [[nodiscard]] const State& state() const noexcept { return state_; }
  /// Restores a snapshot taken with `state()`; sizes must match (no reallocation).
  void restore(const State& s) {
    check_shape(s.m, size(), 1, "remarl::Adam::restore", "state m", "the optimiser's parameter count");
    check_shape(s.v, size(), 1, "remarl::Adam::restore", "state v", "the optimiser's parameter count");
    REMARL_CHECK(s.step >= 0, "remarl::Adam::restore: step = ", s.step, ", expected >= 0");
    state_.m = s.m;
    state_.v = s.v;
    state_.step = s.step;
  }
  /// Zeroes the moments and the step count.
  void reset() {
    state_.m.setZero();
    state_.v.setZero();
    state_.step = 0;
  }

 private:

  /// Floats per block of the fused pass: θ, g, m and v blocks (4 × 8 KiB) stay in L1.
  static constexpr Index kBlock = 2048;

  void step_impl(Eigen::Ref<Vector> theta, Eigen::Ref<const Vector> grad, T lr, T grad_scale, T* scale_into) {
    const Index n = size();
    check_shape(theta, n, 1, "remarl::Adam::step", "theta", "the optimiser's parameter count");
    check_shape(grad, n, 1, "remarl::Adam::step", "grad", "the optimiser's parameter count");
    REMARL_CHECK(std::isfinite(static_cast<double>(lr)) && lr >= 0, "remarl::Adam::step: lr = ",
                 lr, ", expected a finite value >= 0");
    // 1 − β in double, then rounded once: 1.0f − 0.999f would be off by 1.3e-5 relative.
    const T b1 = static_cast<T>(config_.beta1), b2 = static_cast<T>(config_.beta2);
    const T one_minus_b1 = static_cast<T>(1.0 - config_.beta1);
    const T one_minus_b2 = static_cast<T>(1.0 - config_.beta2);
    ++state_.step;
    const double t = static_cast<double>(state_.step);
    // Bias corrections computed in double: β^t for large t underflows gracefully to 0.
    const T step_size = static_cast<T>(static_cast<double>(lr) / (1.0 - std::pow(config_.beta1, t)));
    const T inv_sqrt_bc2 = static_cast<T>(1.0 / std::sqrt(1.0 - std::pow(config_.beta2, t)));
    const T eps = static_cast<T>(config_.eps);
    const T* gd = scale_into != nullptr ? scale_into : grad.data();  // contiguous: Ref<const Vector>
    // One pass over θ, g, m and v in L1-sized blocks instead of three whole-vector passes (an
    // actor of 127 k parameters is 2 MB of state: three passes are three trips to L3). Every
    // element's arithmetic is the whole-vector form's expression and blocks start at multiples
    // of kBlock floats, so the result is bit-identical to it.
    for (Index b0 = 0; b0 < n; b0 += kBlock) {
      const Index len = std::min(kBlock, n - b0);
      if (scale_into != nullptr) Eigen::Map<Vector>(scale_into + b0, len) *= grad_scale;
      const Eigen::Map<const Vector> g(gd + b0, len);
      auto m = state_.m.segment(b0, len);
      auto v = state_.v.segment(b0, len);
      m = b1 * m + one_minus_b1 * g;
      v = b2 * v + one_minus_b2 * g.cwiseAbs2();
      theta.segment(b0, len).array() -= step_size * m.array() / (v.array().sqrt() * inv_sqrt_bc2 + eps);
    }
  }

  AdamConfig config_;
  State state_;
};

/// Adam on float parameters.
using Adam = BasicAdam<Scalar>;

/// Writes a network's parameters and its Adam state under `key`, `key_adam_m`, `key_adam_v`,
/// `key_adam_step`. `Writer` is duck-typed: `put(key, vector)`, `put(key, std::int64_t)`
/// (train/checkpoint.hpp's CheckpointWriter). Every learner's `save` uses this one layout.
template <class Writer, class Vec, class AdamState>
void put_adam_network(Writer& w, const std::string& key, const Vec& theta, const AdamState& adam) {
  w.put(key, theta);
  w.put(key + "_adam_m", adam.m);
  w.put(key + "_adam_v", adam.v);
  w.put(key + "_adam_step", adam.step);
}

/// Reads what put_adam_network wrote, checking the sizes against `theta` and `adam` as they are.
/// `Reader` is duck-typed: `get(key, vector&, rows, cols)`, `get<std::int64_t>(key)`.
template <class Reader, class Vec, class AdamState>
void get_adam_network(const Reader& r, const std::string& key, Vec& theta, AdamState& adam) {
  constexpr const char* where = "remarl::nn::get_adam_network";
  r.get(key, theta, theta.size(), 1);
  r.get(key + "_adam_m", adam.m, adam.m.size(), 1);
  r.get(key + "_adam_v", adam.v, adam.v.size(), 1);
  adam.step = r.template get<std::int64_t>(key + "_adam_step");
  check_entry_finite(where, key, theta);
  check_entry_finite(where, key + "_adam_m", adam.m);
  check_entry_finite(where, key + "_adam_v", adam.v);
  REMARL_CHECK(adam.v.size() == 0 || adam.v.minCoeff() >= 0, where, ": entry '", key, "_adam_v' holds ",
               adam.v.minCoeff(), ", expected second moments >= 0");
  check_entry_range(where, key + "_adam_step", adam.step, 0, kMaxLoadedCounter);
}

}  // namespace remarl::nn

#endif  // REMARL_NN_ADAM_HPP
