// remarl/objectives/qmix_mixer.hpp — QMIX's monotonic, state-conditioned mixer (FACMAC's `qmix`), a Mixer.
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_QMIX_MIXER_HPP
#define REMARL_OBJECTIVES_QMIX_MIXER_HPP

#include <cmath>
#include <utility>
#include <vector>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/objectives/mixer.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// QMIX (Rashid et al. 2018) as FACMAC's `QMixer` with `hypernet_layers: 2`
/// (specs/offpolicy.md, "Mixer"): for each column, with q the N utilities,
///
///   W_1 = |hyper_w1(s)| (N × E), b_1 = hyper_b1(s) (E), W_2 = |hyper_wf(s)| (E), V(s),
///   Q_tot = W_2ᵀ ELU(W_1ᵀ q + b_1) + V(s),
///
/// hyper_w1 = Linear(S,H) → ReLU → Linear(H, E·N), hyper_b1 = Linear(S,E),
/// hyper_wf = Linear(S,H) → ReLU → Linear(H,E), V = Linear(S,E) → ReLU → Linear(E,1).
/// |·| makes ∂Q_tot/∂q_j ≥ 0 (monotonic); `monotonic = false` drops it (FACMAC's
/// `qmix-nonmonotonic`). θ_F = [θ_w1; θ_b1; θ_wf; θ_V]. Models Mixer.
/// @tparam T float for training, double for gradient checks.
template <class T = Scalar>
class QmixMixer {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Network = nn::BasicMlp<T>;
  struct Workspace {
    typename Network::Cache w1, b1, wf, v;  ///< the four hypernetworks' forward passes
    Matrix q;                               ///< N × J utilities of the last forward
    Matrix pre, hidden;                     ///< E × J: W_1ᵀ q + b_1 and its ELU
    Matrix d_w1, d_b1, d_wf, d_v;           ///< gradients at the hypernetworks' outputs
    Vector q_tot;
  };

  /// @param embed E (FACMAC: 64 on MAMuJoCo, 32 on SMAC); @param hypernet_hidden H (64).
  QmixMixer(Index num_agents, Index state_dim, Index embed = 64, Index hypernet_hidden = 64, bool monotonic = true)
      : n_(num_agents), e_(embed), monotonic_(monotonic), w1_(checked({state_dim, hypernet_hidden, embed * num_agents})),
        b1_({state_dim, embed}), wf_({state_dim, hypernet_hidden, embed}), v_({state_dim, embed, 1}) {
    REMARL_CHECK(num_agents >= 1, "remarl::QmixMixer: num_agents is ", num_agents, ", expected >= 1");
  }

  [[nodiscard]] Index num_parameters() const noexcept {
    return w1_.num_parameters() + b1_.num_parameters() + wf_.num_parameters() + v_.num_parameters();
  }
  [[nodiscard]] Index num_agents() const noexcept { return n_; }
  [[nodiscard]] Index embed() const noexcept { return e_; }

  /// PyTorch's default Linear init for the four hypernetworks.
  void init(Eigen::Ref<Vector> theta, Rng& rng) const {
    check_shape(theta, num_parameters(), 1, "remarl::QmixMixer::init", "theta", "num_parameters() x 1");
    for (int k = 0; k < 4; ++k) net(k).init_uniform(part(theta, k), rng);
  }

  /// JaxMARL's QMIX init (`MixingNetwork(init_scale)`): every kernel of the four hypernetworks
  /// orthogonal with gain `kernel_scale` (the paper's 1e-3 on SMAX), every bias 0. The mixing
  /// weights |W_1(s)|, |W_2(s)| then start near 0, so Q_tot starts near V(s) ≈ 0.
  void init_orthogonal(Eigen::Ref<Vector> theta, Rng& rng, T kernel_scale) const {
    check_shape(theta, num_parameters(), 1, "remarl::QmixMixer::init_orthogonal", "theta", "num_parameters() x 1");
    REMARL_CHECK(std::isfinite(static_cast<double>(kernel_scale)) && kernel_scale > T(0),
                 "remarl::QmixMixer::init_orthogonal: kernel_scale is ", kernel_scale, ", expected > 0");
    for (int k = 0; k < 4; ++k) net(k).init_orthogonal(part(theta, k), rng, kernel_scale, kernel_scale);
  }

  /// Multiply-adds of one forward column: the four hypernetworks and the mixing (N·E + E).
  [[nodiscard]] Index multiply_adds() const noexcept {
    return w1_.multiply_adds() + b1_.multiply_adds() + wf_.multiply_adds() + v_.multiply_adds() + n_ * e_ + e_;
  }

  const Vector& forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& states,
                        const Eigen::Ref<const Matrix>& q, Workspace& ws) const {
    constexpr const char* where = "remarl::QmixMixer::forward";
    check_shape(theta, num_parameters(), 1, where, "theta", "num_parameters() x 1");
    check_shape(q, n_, states.cols(), where, "utilities q", "num_agents x the states' columns");
    const Index J = q.cols();
    const Matrix& hw1 = w1_.forward(part(theta, 0), states, ws.w1);
    const Matrix& hb1 = b1_.forward(part(theta, 1), states, ws.b1);
    const Matrix& hwf = wf_.forward(part(theta, 2), states, ws.wf);
    const Matrix& hv = v_.forward(part(theta, 3), states, ws.v);
    ws.q = q;
    ws.pre = hb1;
    if (ws.hidden.rows() != e_ || ws.hidden.cols() != J) ws.hidden.resize(e_, J);
    ws.q_tot.resize(J);
    for (Index c = 0; c < J; ++c) {
      // Column c of hw1 viewed as N × E row-major (pymarl's view(-1, n_agents, embed)): w(j, e) = hw1(j·E + e).
      for (Index j = 0; j < n_; ++j)
        for (Index e = 0; e < e_; ++e) ws.pre(e, c) += q(j, c) * weight(hw1(j * e_ + e, c));
      T total = hv(0, c);
      for (Index e = 0; e < e_; ++e) {
        const T x = ws.pre(e, c);
        ws.hidden(e, c) = x > T(0) ? x : std::expm1(x);  // ELU, α = 1
        total += weight(hwf(e, c)) * ws.hidden(e, c);
      }
      ws.q_tot(c) = total;
    }
    return ws.q_tot;
  }

  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq_tot,
                Eigen::Ref<Vector> dtheta, Matrix& dq) const {
    const Index J = ws.q.cols();
    REMARL_CHECK(dq_tot.size() == J && J > 0, "remarl::QmixMixer::backward: dq_tot has ", dq_tot.size(),
                 " entries vs expected ", J, " (the columns of the last forward); call forward first");
    const Matrix& hw1 = ws.w1.act.back();
    const Matrix& hwf = ws.wf.act.back();
    ws.d_w1.resize(e_ * n_, J);
    ws.d_b1.resize(e_, J);
    ws.d_wf.resize(e_, J);
    ws.d_v = dq_tot.transpose();  // ∂Q_tot/∂V = 1
    if (dq.rows() != n_ || dq.cols() != J) dq.resize(n_, J);
    dq.setZero();
    for (Index c = 0; c < J; ++c) {
      const T g = dq_tot(c);
      for (Index e = 0; e < e_; ++e) {
        const T x = ws.pre(e, c);
        ws.d_wf(e, c) = g * ws.hidden(e, c) * weight_slope(hwf(e, c));
        // ∂/∂pre = g W_2(e) ELU'(pre), ELU'(x) = 1 (x > 0) or e^x.
        const T dpre = g * weight(hwf(e, c)) * (x > T(0) ? T(1) : std::exp(x));
        ws.d_b1(e, c) = dpre;
        for (Index j = 0; j < n_; ++j) {
          const T w = hw1(j * e_ + e, c);
          ws.d_w1(j * e_ + e, c) = dpre * ws.q(j, c) * weight_slope(w);
          dq(j, c) += dpre * weight(w);
        }
      }
    }
    w1_.backward(part(theta, 0), ws.w1, ws.d_w1, part(dtheta, 0));
    b1_.backward(part(theta, 1), ws.b1, ws.d_b1, part(dtheta, 1));
    wf_.backward(part(theta, 2), ws.wf, ws.d_wf, part(dtheta, 2));
    v_.backward(part(theta, 3), ws.v, ws.d_v, part(dtheta, 3));
  }

 private:
  static std::vector<Index> checked(std::vector<Index> sizes) {
    for (const Index s : sizes)
      REMARL_CHECK(s >= 1, "remarl::QmixMixer: state_dim, embed and hypernet_hidden must be >= 1 (got ", s, ")");
    return sizes;
  }
  [[nodiscard]] T weight(T w) const { return monotonic_ ? std::abs(w) : w; }
  /// d weight(w) / dw (sign(w) for |w|; at 0 the subgradient 0).
  [[nodiscard]] T weight_slope(T w) const { return monotonic_ ? T((w > T(0)) - (w < T(0))) : T(1); }
  [[nodiscard]] const Network& net(int k) const { return k == 0 ? w1_ : k == 1 ? b1_ : k == 2 ? wf_ : v_; }
  [[nodiscard]] Index offset(int k) const {
    Index off = 0;
    for (int i = 0; i < k; ++i) off += net(i).num_parameters();
    return off;
  }
  template <class V>
  auto part(V&& theta, int k) const {
    return theta.segment(offset(k), net(k).num_parameters());
  }

  Index n_, e_;
  bool monotonic_;
  Network w1_, b1_, wf_, v_;
};

static_assert(Mixer<QmixMixer<float>> && Mixer<QmixMixer<double>>);

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_QMIX_MIXER_HPP
