// remarl/objectives/pola_gradient.hpp — POLA-PG's outer gradient for a cooperative team (docs/algorithms/pola.md).
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_POLA_GRADIENT_HPP
#define REMARL_OBJECTIVES_POLA_GRADIENT_HPP

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/norm.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/categorical.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Settings of the POLA-PG outer gradient (docs/algorithms/pola.md, eq. P1–P13).
struct PolaSettings {
  double lr_in = 0.5;     ///< η_in: step size of the others' lookahead steps, plain gradient ascent (POLA's inner SGD)
  double beta_out = 2.0;  ///< β_out: KL(π^0_i ‖ π_i) penalty of the outer objective (eq. P4)
  /// h: the parameter-space length of the central differences: the Jacobian-vector products
  /// u_t = ⟨∇_θ log π_j, λ_j⟩ (eq. P8, log π_j at θ_j ± (h/‖λ_j‖)·λ_j) and, with more than one
  /// inner step, the Hessian-vector products of the others' inner objective (eq. P12).
  double jvp_step = 1e-2;
  /// n: the others' lookahead steps (eq. P10). With n = 1 β_in does not enter (its gradient
  /// vanishes at the reference) and the outer gradient is eq. P9.
  int inner_steps = 1;
  /// β_in: KL(π^0_j ‖ π_j) penalty of the others' inner objective (eq. P10); used from the second
  /// inner step on.
  double beta_in = 0.1;

  void validate() const {
    REMARL_CHECK(std::isfinite(lr_in) && lr_in >= 0, "remarl::PolaSettings: lr_in is ", lr_in,
                 ", expected a finite value >= 0 (0: no lookahead, the outer step is a KL-penalised PG step)");
    REMARL_CHECK(std::isfinite(beta_out) && beta_out >= 0, "remarl::PolaSettings: beta_out is ", beta_out,
                 ", expected a finite value >= 0");
    REMARL_CHECK(std::isfinite(jvp_step) && jvp_step > 0, "remarl::PolaSettings: jvp_step is ", jvp_step,
                 ", expected > 0");
    REMARL_CHECK(inner_steps >= 1 && inner_steps <= 64, "remarl::PolaSettings: inner_steps is ", inner_steps,
                 ", expected an integer in [1, 64]");
    REMARL_CHECK(std::isfinite(beta_in) && beta_in >= 0, "remarl::PolaSettings: beta_in is ", beta_in,
                 ", expected a finite value >= 0");
  }
  /// Forward + backward passes over one agent's minibatch columns per outer gradient of one agent,
  /// for a team of `agents` (the gradient evaluations of docs/algorithms/pola.md#cost):
  /// (N − 1)(3n − 1) + 1, i.e. 2N − 1 for one inner step.
  [[nodiscard]] std::int64_t gradient_passes(std::int64_t agents) const noexcept {
    return (agents - 1) * (3 * static_cast<std::int64_t>(inner_steps) - 1) + 1;
  }
  /// Forward-only passes over one agent's minibatch columns per outer gradient of one agent:
  /// 2 + (N − 1)(5n − 1), plus 3(N − 1)(n − 1) for the KL references when β_in > 0 and n > 1
  /// (4N − 2 for one inner step).
  [[nodiscard]] std::int64_t forward_passes(std::int64_t agents) const noexcept {
    const std::int64_t n = inner_steps;
    return 2 + (agents - 1) * (5 * n - 1) + (beta_in > 0 ? 3 * (agents - 1) * (n - 1) : 0);
  }
};

/// One minibatch of S joint samples, per agent: the actor's input columns, the stored actions,
/// masks, behaviour log-probs and alive flags; one team advantage per sample.
template <class T>
struct PolaBatch {
  using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  std::vector<Mat> inputs;        ///< per agent: input_dim × S
  std::vector<VectorI> actions;   ///< per agent: S
  std::vector<FlagMatrix> masks;  ///< per agent: n_actions × S
  std::vector<Vec> logp_old;      ///< per agent: log π_b(a|o), S
  std::vector<Flags> active;      ///< per agent: S (dead agents took no action: ratio 1, no loss)
  Vec advantages;                 ///< S (A_t, e.g. GAE normalised over the minibatch)
  [[nodiscard]] Index agents() const noexcept { return static_cast<Index>(inputs.size()); }
  [[nodiscard]] Index samples() const noexcept { return advantages.size(); }
};

/// What one outer-gradient evaluation saw (eq. numbers of docs/algorithms/pola.md).
struct PolaGradientStats {
  double objective = 0.0;        ///< O_i = J(θ_i, θ'_−i) − β_out KL_i (eq. P4)
  double surrogate = 0.0;        ///< J(θ_i, θ'_−i), the team surrogate at the looked-ahead others (eq. P1)
  double kl = 0.0;               ///< KL_i(π^0_i ‖ π_i), mean over agent i's live samples (eq. P3)
  double lookahead_norm = 0.0;   ///< ‖θ^(n)_−i − θ^0_−i‖ (eq. P2, P10)
  double entropy = 0.0;          ///< mean entropy of π_i over agent i's live samples
  double max_abs_log_ratio = 0.0;  ///< the largest |log R| met (clamped at ±30)
};

/// POLA-PG's outer gradient for agent i of a cooperative team, on per-agent categorical actors
/// of one network architecture `Net` (float for training, double for gradient checks).
///
/// The team surrogate of the joint policy, with behaviour policy π_b (eq. P1):
///   J(θ) = (1/S) Σ_t A_t R_t(θ),   R_t = Π_j π_{θ_j}(a_j,t|o_j,t) / π_b(a_j,t|o_j,t).
/// The others take n lookahead steps of gradient ascent from θ^0_−i (eq. P2, P10):
///   θ^(s+1)_j = θ^(s)_j + η_in ∇_j F(θ_i, θ^(s)_−i),   F = J − β_in Σ_{j≠i} KL(π^0_j ‖ π_j),
/// and agent i maximises O_i(θ_i) = J(θ_i, θ^(n)_−i(θ_i)) − β_out KL_i(θ_i) (eq. P4). Its gradient
/// is one weighted score-function pass for agent i (eq. P9, P13):
///   ∇O_i = (1/S) Σ_t A_t ∇log π_i,t · [R^(n)_t + η_in Σ_s R^(s)_t u^(s)_t] − β_out ∇KL_i,
///   u^(s)_t = Σ_{j≠i} ⟨∇_{θ_j} log π_j,t|θ^(s)_j, λ^(s+1)_j⟩,
/// with the adjoints λ^(n) = ∇_−i J(θ_i, θ^(n)_−i) and λ^(s) = λ^(s+1) + η_in ∇²_{−i,−i}F(θ^(s)) λ^(s+1)
/// (eq. P11–P12). The cross Hessians H_{i,−i} factorise into that score-function pass and the
/// Jacobian-vector products u^(s), taken by central differences of two forward passes per other
/// agent; the Hessian-vector products ∇²_{−i,−i}F·λ (n ≥ 2 only) by a central difference of two
/// gradients of the others (`PolaSettings::jvp_step`). Cost per call: PolaSettings::gradient_passes
/// forward + backward and PolaSettings::forward_passes forward-only passes over one agent's S
/// columns (2N − 1 and 4N − 2 for n = 1).
template <class Net>
class PolaGradient {
 public:
  using T = typename Net::Scalar;
  using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;

  explicit PolaGradient(const Net& net) : net_(net) {}

  /// Writes ∂(−O_i)/∂θ_i (the loss gradient, for a minimising optimiser) into `grad`, sized
  /// net.num_parameters(). `theta_i` is agent i's current parameters; `base[j]` every agent's θ^0_j
  /// (base[i] is agent i's KL reference). @throws remarl::Error on shapes that do not fit.
  PolaGradientStats loss_gradient(Index i, const Vec& theta_i, const std::vector<Vec>& base, const PolaBatch<T>& b,
                                  const PolaSettings& s, Vec& grad) {
    const Index N = b.agents(), S = b.samples(), P = net_.num_parameters();
    REMARL_CHECK(N >= 1 && i >= 0 && i < N && static_cast<Index>(base.size()) == N && theta_i.size() == P,
                 "remarl::PolaGradient: agent ", i, " of ", N, " agents, ", base.size(), " base parameter vectors, θ_i of ",
                 theta_i.size(), " vs ", P, " network parameters");
    REMARL_CHECK(s.inner_steps >= 1, "remarl::PolaGradient: inner_steps is ", s.inner_steps, ", expected >= 1");
    const int n = s.inner_steps;
    PolaGradientStats st;
    resize(N, S, n);
    grad.setZero(P);
    const T inv_s = T(1) / static_cast<T>(std::max<Index>(S, 1));
    const T eta = static_cast<T>(s.lr_in);
    // log ρ_i at θ_i (eq. P1's own factor; 0 where agent i is dead), the same at every iterate.
    log_ratio(i, theta_i, b, lr_self_);
    // The lookahead (eq. P2, P10): θ^(0) = θ^0, θ^(s+1)_j = θ^(s)_j + η_in ∇_j F(θ_i, θ^(s)_−i), keeping
    // every iterate and its joint ratio R^(s)_t = R_t(θ_i, θ^(s)_−i) for the reverse pass.
    for (Index j = 0; j < N; ++j)
      if (j != i) iter_[0][uz(j)] = base[uz(j)];
    for (int k = 0; k < n; ++k) {
      others_gradient(i, iter_[uz(k)], base, b, s, k > 0, st, r_[uz(k)], g_others_);
      for (Index j = 0; j < N; ++j)
        if (j != i) iter_[uz(k) + 1][uz(j)] = iter_[uz(k)][uz(j)] + eta * g_others_[uz(j)];
    }
    double look_sq = 0.0;
    for (Index j = 0; j < N; ++j)
      if (j != i) look_sq += squared_distance(iter_[uz(n)][uz(j)].data(), base[uz(j)].data(), P);
    st.lookahead_norm = std::sqrt(look_sq);
    // R^(n)_t at (θ_i, θ^(n)_−i), J at it (eq. P1), and λ^(n)_j = ∇_j J(θ_i, θ^(n)_−i) (eq. P6, P11).
    others_gradient(i, iter_[uz(n)], base, b, s, false, st, r1_, lambda_);
    double surrogate = 0.0;
    for (Index t = 0; t < S; ++t) surrogate += static_cast<double>(w_(t));  // w_t = A_t R^(n)_t / S
    st.surrogate = surrogate;
    // The reverse pass (eq. P11–P13): at every iterate s = n − 1, …, 0 the cross term adds
    // η_in R^(s)_t u^(s)_t to agent i's weights; below the last step the adjoint moves by the
    // others' Hessian-vector product.
    shaping_.setZero(S);
    for (int k = n - 1; k >= 0; --k) {
      u_.setZero(S);
      for (Index j = 0; j < N; ++j) {
        if (j == i) continue;
        const Vec& lam = lambda_[uz(j)];
        const double norm = std::sqrt(sum_of_squares(lam.data(), P));
        if (!(norm > 0.0)) continue;
        // u_t += ⟨∇log π_j|θ^(s)_j, λ_j⟩ by a central difference along λ_j (eq. P8).
        const T eps = static_cast<T>(s.jvp_step / norm);
        probe_ = iter_[uz(k)][uz(j)] + eps * lam;
        log_prob(j, probe_, b, lp_plus_);
        probe_ = iter_[uz(k)][uz(j)] - eps * lam;
        log_prob(j, probe_, b, lp_minus_);
        for (Index t = 0; t < S; ++t)
          if (b.active[uz(j)](t)) u_(t) += (lp_plus_(t) - lp_minus_(t)) / (T(2) * eps);
      }
      for (Index t = 0; t < S; ++t) shaping_(t) += eta * r_[uz(k)](t) * u_(t);
      if (k > 0) others_hvp(i, k, base, b, s);
    }
    // Agent i's weights, as a loss: −∂O/∂log π_i,t = −A_t (R^(n)_t + η_in Σ_s R^(s)_t u^(s)_t)/S (eq. P9, P13).
    for (Index t = 0; t < S; ++t)
      w_(t) = b.active[uz(i)](t) ? -b.advantages(t) * (r1_(t) + shaping_(t)) * inv_s : T(0);
    // KL_i(π^0_i ‖ π_i) and its gradient (π_i − π^0_i per live column, eq. P3), with the score term.
    double entropy = 0.0;
    st.kl = kl_and_backward(i, theta_i, base[uz(i)], b, w_, static_cast<T>(s.beta_out), grad, entropy);
    st.entropy = entropy;
    st.objective = st.surrogate - s.beta_out * st.kl;
    return st;
  }

 private:
  static std::size_t uz(Index k) noexcept { return static_cast<std::size_t>(k); }
  static T ratio_of(T log_r, PolaGradientStats& st) {
    st.max_abs_log_ratio = std::max(st.max_abs_log_ratio, std::abs(static_cast<double>(log_r)));
    return std::exp(std::clamp<T>(log_r, T(-30), T(30)));
  }
  void resize(Index N, Index S, int n) {
    lr0_.resize(uz(N));
    lambda_.resize(uz(N));
    g_others_.resize(uz(N));
    g_plus_.resize(uz(N));
    g_minus_.resize(uz(N));
    point_.resize(uz(N));
    iter_.resize(uz(n) + 1);
    for (auto& it : iter_) it.resize(uz(N));
    r_.resize(uz(n));
    for (auto& r : r_) r.resize(S);
    lr_self_.resize(S);
    r1_.resize(S);
    w_.resize(S);
    u_.resize(S);
    shaping_.resize(S);
    lp_plus_.resize(S);
    lp_minus_.resize(S);
  }
  /// The others' inner-objective gradients g_j = ∇_j F(θ_i, θ_−i) at `point` (eq. P10):
  /// (1/S) Σ_t A_t R_t ∇log π_j, minus β_in ∇KL(π^0_j ‖ π_j) when `with_kl` (it is 0 at θ^0);
  /// `ratio` receives R_t(θ_i, θ_−i). Uses lr_self_ (agent i's log ratio), overwrites lr0_ and w_.
  void others_gradient(Index i, const std::vector<Vec>& point, const std::vector<Vec>& base, const PolaBatch<T>& b,
                       const PolaSettings& s, bool with_kl, PolaGradientStats& st, Vec& ratio, std::vector<Vec>& g) {
    const Index N = b.agents(), S = b.samples(), P = net_.num_parameters();
    const T inv_s = T(1) / static_cast<T>(std::max<Index>(S, 1));
    for (Index j = 0; j < N; ++j)
      if (j != i) log_ratio(j, point[uz(j)], b, lr0_[uz(j)]);
    ratio.resize(S);
    for (Index t = 0; t < S; ++t) {
      T sum = lr_self_(t);
      for (Index j = 0; j < N; ++j)
        if (j != i) sum += lr0_[uz(j)](t);
      ratio(t) = ratio_of(sum, st);
      w_(t) = b.advantages(t) * ratio(t) * inv_s;
    }
    for (Index j = 0; j < N; ++j) {
      if (j == i) continue;
      g[uz(j)].setZero(P);
      if (with_kl && s.beta_in > 0) {
        double entropy = 0.0;
        kl_and_backward(j, point[uz(j)], base[uz(j)], b, w_, static_cast<T>(-s.beta_in), g[uz(j)], entropy);
      } else {
        score_backward(j, point[uz(j)], b, w_, g[uz(j)]);
      }
    }
  }
  /// λ^(s) = λ^(s+1) + η_in ∇²_{−i,−i}F(θ_i, θ^(s)_−i) λ^(s+1) (eq. P12), the Hessian-vector product
  /// by a central difference of the others' gradients at θ^(s)_−i ± ε λ, ε = h/‖λ‖ (joint norm).
  void others_hvp(Index i, int k, const std::vector<Vec>& base, const PolaBatch<T>& b, const PolaSettings& s) {
    const Index N = b.agents(), P = net_.num_parameters();
    double sq = 0.0;
    for (Index j = 0; j < N; ++j)
      if (j != i) sq += sum_of_squares(lambda_[uz(j)].data(), P);
    const double norm = std::sqrt(sq);
    if (!(norm > 0.0)) return;
    const T eps = static_cast<T>(s.jvp_step / norm);
    PolaGradientStats probe_stats;  // the probes' ratios are not the update's
    for (Index j = 0; j < N; ++j)
      if (j != i) point_[uz(j)] = iter_[uz(k)][uz(j)] + eps * lambda_[uz(j)];
    others_gradient(i, point_, base, b, s, true, probe_stats, ratio_probe_, g_plus_);
    for (Index j = 0; j < N; ++j)
      if (j != i) point_[uz(j)] = iter_[uz(k)][uz(j)] - eps * lambda_[uz(j)];
    others_gradient(i, point_, base, b, s, true, probe_stats, ratio_probe_, g_minus_);
    const T scale = static_cast<T>(s.lr_in) / (T(2) * eps);
    for (Index j = 0; j < N; ++j)
      if (j != i) lambda_[uz(j)] += scale * (g_plus_[uz(j)] - g_minus_[uz(j)]);
  }
  /// log π_{θ}(a_k|o_k) of agent k's stored actions.
  void log_prob(Index k, const Vec& theta, const PolaBatch<T>& b, Vec& out) {
    const Mat& y = net_.forward(theta, b.inputs[uz(k)], cache_);
    cat_.compute(y, b.masks[uz(k)]);
    out.resize(b.samples());
    cat_.log_prob(b.actions[uz(k)], out);
  }
  /// log ρ_k = log π_θ − log π_b on live columns, 0 on dead ones.
  void log_ratio(Index k, const Vec& theta, const PolaBatch<T>& b, Vec& out) {
    log_prob(k, theta, b, out);
    for (Index t = 0; t < b.samples(); ++t)
      out(t) = b.active[uz(k)](t) ? out(t) - b.logp_old[uz(k)](t) : T(0);
  }
  /// grad += Σ_t w_t ∇_θ log π_θ(a_k,t|o_k,t) over agent k's live columns.
  void score_backward(Index k, const Vec& theta, const PolaBatch<T>& b, const Vec& w, Vec& grad) {
    const Mat& y = net_.forward(theta, b.inputs[uz(k)], cache_);
    cat_.compute(y, b.masks[uz(k)]);
    wk_ = w;
    for (Index t = 0; t < b.samples(); ++t)
      if (!b.active[uz(k)](t)) wk_(t) = T(0);
    dy_.setZero(y.rows(), y.cols());
    cat_.log_prob_grad(b.actions[uz(k)], wk_, dy_);
    net_.backward(theta, cache_, dy_, grad);
  }
  /// KL_i = mean over live t of Σ_a π^0(a) (log π^0(a) − log π(a)); grad += ∇(score weights w) + β ∇KL_i.
  double kl_and_backward(Index i, const Vec& theta, const Vec& ref, const PolaBatch<T>& b, const Vec& w, T beta,
                         Vec& grad, double& entropy) {
    const Mat& y0 = net_.forward(ref, b.inputs[uz(i)], cache_);
    cat_.compute(y0, b.masks[uz(i)]);
    p0_ = cat_.probs();
    logp0_ = cat_.log_probs();
    const Mat& y = net_.forward(theta, b.inputs[uz(i)], cache_);
    cat_.compute(y, b.masks[uz(i)]);
    Index live = 0;
    for (Index t = 0; t < b.samples(); ++t) live += b.active[uz(i)](t) ? 1 : 0;
    const T inv_live = live > 0 ? T(1) / static_cast<T>(live) : T(0);
    double kl = 0.0, ent = 0.0;
    h_.resize(b.samples());
    cat_.entropy(h_);
    dy_.setZero(y.rows(), y.cols());
    for (Index t = 0; t < b.samples(); ++t) {
      if (!b.active[uz(i)](t)) continue;
      ent += static_cast<double>(h_(t));
      for (Index a = 0; a < y.rows(); ++a) {
        const T p0 = p0_(a, t);
        if (p0 > T(0)) kl += static_cast<double>(p0) * (static_cast<double>(logp0_(a, t)) - cat_.log_probs()(a, t));
        // ∂/∂z_a of −Σ p0 log π = π_a − p0_a (masked entries: both 0).
        dy_(a, t) = beta * inv_live * (cat_.probs()(a, t) - p0);
      }
    }
    wk_ = w;
    for (Index t = 0; t < b.samples(); ++t)
      if (!b.active[uz(i)](t)) wk_(t) = T(0);
    cat_.log_prob_grad(b.actions[uz(i)], wk_, dy_);
    net_.backward(theta, cache_, dy_, grad);
    entropy = ent * static_cast<double>(inv_live);
    return kl * static_cast<double>(inv_live);
  }

  const Net& net_;
  typename Net::Cache cache_;
  nn::BasicCategorical<T> cat_;
  std::vector<Vec> lr0_, lambda_, g_others_, g_plus_, g_minus_, point_;
  std::vector<std::vector<Vec>> iter_;  // θ^(s)_j, s = 0..n (entry i unused)
  std::vector<Vec> r_;                  // R^(s)_t, s = 0..n − 1
  Vec lr_self_, r1_, w_, wk_, u_, shaping_, probe_, lp_plus_, lp_minus_, h_, ratio_probe_;
  Mat dy_, p0_, logp0_;
};

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_POLA_GRADIENT_HPP
