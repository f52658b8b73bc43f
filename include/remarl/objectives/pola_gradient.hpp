// remarl/objectives/pola_gradient.hpp — POLA-PG's outer gradient for a cooperative team (docs/algorithms/pola.md).
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_POLA_GRADIENT_HPP
#define REMARL_OBJECTIVES_POLA_GRADIENT_HPP

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Core>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/categorical.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Settings of the POLA-PG outer gradient (docs/algorithms/pola.md, eq. P1–P9).
struct PolaSettings {
  double lr_in = 0.5;     ///< η_in: the others' one lookahead step, plain gradient ascent (POLA's inner SGD)
  double beta_out = 2.0;  ///< β_out: KL(π^0_i ‖ π_i) penalty of the outer objective (eq. P4)
  /// h: the parameter-space length of the central difference that gives the Jacobian-vector
  /// product u_t = ⟨∇_θ log π_j, v_j⟩ (eq. P8): log π_j at θ^0_j ± (h/‖v_j‖)·v_j.
  double jvp_step = 1e-2;

  void validate() const {
    REMARL_CHECK(std::isfinite(lr_in) && lr_in >= 0, "remarl::PolaSettings: lr_in is ", lr_in,
                 ", expected a finite value >= 0 (0: no lookahead, the outer step is a KL-penalised PG step)");
    REMARL_CHECK(std::isfinite(beta_out) && beta_out >= 0, "remarl::PolaSettings: beta_out is ", beta_out,
                 ", expected a finite value >= 0");
    REMARL_CHECK(std::isfinite(jvp_step) && jvp_step > 0, "remarl::PolaSettings: jvp_step is ", jvp_step,
                 ", expected > 0");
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
  double lookahead_norm = 0.0;   ///< ‖θ'_−i − θ^0_−i‖ = η_in ‖g_−i‖ (eq. P2)
  double entropy = 0.0;          ///< mean entropy of π_i over agent i's live samples
  double max_abs_log_ratio = 0.0;  ///< the largest |log R| met (clamped at ±30)
};

/// POLA-PG's outer gradient for agent i of a cooperative team, on per-agent categorical actors
/// of one network architecture `Net` (float for training, double for gradient checks).
///
/// The team surrogate of the joint policy, with behaviour policy π_b (eq. P1):
///   J(θ) = (1/S) Σ_t A_t R_t(θ),   R_t = Π_j π_{θ_j}(a_j,t|o_j,t) / π_b(a_j,t|o_j,t).
/// The others take one lookahead step of gradient ascent on J from θ^0_−i (eq. P2):
///   θ'_j(θ_i) = θ^0_j + η_in ∇_j J(θ_i, θ^0_−i),   j ≠ i,
/// and agent i maximises O_i(θ_i) = J(θ_i, θ'_−i(θ_i)) − β_out KL_i(θ_i) (eq. P4), whose gradient
/// (eq. P5–P9) is one weighted score-function pass for agent i:
///   ∇O_i = (1/S) Σ_t A_t ∇log π_i,t · [R'_t + η_in R^0_t u_t] − β_out ∇KL_i,
///   R'_t = R_t(θ_i, θ'_−i),  R^0_t = R_t(θ_i, θ^0_−i),  u_t = Σ_{j≠i} ⟨∇_{θ_j} log π_j,t|θ^0_j, v_j⟩,
///   v_j = ∇_j J(θ_i, θ'_−i).
/// The cross Hessian H_{i,−i} of J factorises into that score-function pass and the
/// Jacobian-vector products u_t, taken by a central difference of two forward passes per other
/// agent (`PolaSettings::jvp_step`). Cost per call, in passes over one agent's S columns:
/// 2N − 1 forward + backward passes (the others at θ^0 for g and at θ' for v; agent i at the
/// end) and 4N − 2 forward passes alone (agent i at θ_i and at its reference θ^0_i; the others
/// at θ^0, at θ' and at θ^0 ± εv). In gradient evaluations of one agent: 2N − 1.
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
    PolaGradientStats st;
    resize(N, S);
    grad.setZero(P);
    const T inv_s = T(1) / static_cast<T>(std::max<Index>(S, 1));
    // log ρ_i at θ_i, log ρ^0_j at θ^0_j (eq. P1's factors; 0 for dead agents).
    log_ratio(i, theta_i, b, lr_self_);
    for (Index j = 0; j < N; ++j)
      if (j != i) log_ratio(j, base[uz(j)], b, lr0_[uz(j)]);
    // R^0_t and the inner gradient g_j = (1/S) Σ_t A_t R^0_t ∇log π_j|θ^0_j (eq. P2).
    for (Index t = 0; t < S; ++t) {
      T sum = lr_self_(t);
      for (Index j = 0; j < N; ++j)
        if (j != i) sum += lr0_[uz(j)](t);
      r0_(t) = ratio_of(sum, st);
      w_(t) = b.advantages(t) * r0_(t) * inv_s;
    }
    double look_sq = 0.0;
    for (Index j = 0; j < N; ++j) {
      if (j == i) continue;
      Vec& th = lookahead_[uz(j)];
      th = base[uz(j)];
      g_.setZero(P);
      score_backward(j, base[uz(j)], b, w_, g_);
      th += static_cast<T>(s.lr_in) * g_;  // θ'_j = θ^0_j + η_in g_j
      look_sq += (static_cast<double>(s.lr_in) * g_.template cast<double>()).squaredNorm();
    }
    st.lookahead_norm = std::sqrt(look_sq);
    // R'_t at (θ_i, θ'_−i), J' (eq. P1), and v_j = (1/S) Σ_t A_t R'_t ∇log π_j|θ'_j (eq. P7).
    for (Index j = 0; j < N; ++j)
      if (j != i) log_ratio(j, lookahead_[uz(j)], b, lr1_[uz(j)]);
    double surrogate = 0.0;
    for (Index t = 0; t < S; ++t) {
      T sum = lr_self_(t);
      for (Index j = 0; j < N; ++j)
        if (j != i) sum += lr1_[uz(j)](t);
      r1_(t) = ratio_of(sum, st);
      w_(t) = b.advantages(t) * r1_(t) * inv_s;
      surrogate += static_cast<double>(w_(t));
    }
    st.surrogate = surrogate;
    u_.setZero(S);
    for (Index j = 0; j < N; ++j) {
      if (j == i) continue;
      g_.setZero(P);
      score_backward(j, lookahead_[uz(j)], b, w_, g_);  // g_ = v_j
      const double norm = std::sqrt(g_.template cast<double>().squaredNorm());
      if (!(norm > 0.0)) continue;
      // u_t += ⟨∇log π_j|θ^0_j, v_j⟩ by a central difference along v_j (eq. P8).
      const T eps = static_cast<T>(s.jvp_step / norm);
      probe_ = base[uz(j)] + eps * g_;
      log_prob(j, probe_, b, lp_plus_);
      probe_ = base[uz(j)] - eps * g_;
      log_prob(j, probe_, b, lp_minus_);
      for (Index t = 0; t < S; ++t)
        if (b.active[uz(j)](t)) u_(t) += (lp_plus_(t) - lp_minus_(t)) / (T(2) * eps);
    }
    // Agent i's weights, as a loss: −∂O/∂log π_i,t = −A_t (R'_t + η_in R^0_t u_t)/S (eq. P9).
    const T eta = static_cast<T>(s.lr_in);
    for (Index t = 0; t < S; ++t)
      w_(t) = b.active[uz(i)](t) ? -b.advantages(t) * (r1_(t) + eta * r0_(t) * u_(t)) * inv_s : T(0);
    // KL_i(π^0_i ‖ π_i) and its gradient (π_i − π^0_i per live column, eq. P3), with the score term.
    st.kl = kl_and_backward(i, theta_i, base[uz(i)], b, w_, static_cast<T>(s.beta_out), grad, st.entropy);
    st.objective = st.surrogate - s.beta_out * st.kl;
    return st;
  }

 private:
  static std::size_t uz(Index k) noexcept { return static_cast<std::size_t>(k); }
  static T ratio_of(T log_r, PolaGradientStats& st) {
    st.max_abs_log_ratio = std::max(st.max_abs_log_ratio, std::abs(static_cast<double>(log_r)));
    return std::exp(std::clamp<T>(log_r, T(-30), T(30)));
  }
  void resize(Index N, Index S) {
    lr0_.resize(uz(N));
    lr1_.resize(uz(N));
    lookahead_.resize(uz(N));
    lr_self_.resize(S);
    r0_.resize(S);
    r1_.resize(S);
    w_.resize(S);
    lp_plus_.resize(S);
    lp_minus_.resize(S);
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
  std::vector<Vec> lr0_, lr1_, lookahead_;
  Vec lr_self_, r0_, r1_, w_, wk_, u_, g_, probe_, lp_plus_, lp_minus_, h_;
  Mat dy_, p0_, logp0_;
};

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_POLA_GRADIENT_HPP
