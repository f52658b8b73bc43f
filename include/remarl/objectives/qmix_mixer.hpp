// remarl/objectives/qmix_mixer.hpp — QMIX's monotonic, state-conditioned mixer (FACMAC's `qmix`), a Mixer.
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_QMIX_MIXER_HPP
#define REMARL_OBJECTIVES_QMIX_MIXER_HPP

#include <cmath>
#include <concepts>
#include <utility>
#include <vector>

#include "remarl/concepts/network.hpp"
#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/nn/network_calls.hpp"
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
/// @tparam HyperNet the hypernetworks' type: nn::BasicMlp<T> built from the sizes above, or a
/// user's float Network (concepts/network.hpp), four of them passed to the constructor with
/// those input and output sizes (their hidden layers are theirs).
template <class T = Scalar, class HyperNet = nn::BasicMlp<T>>
  requires(std::same_as<HyperNet, nn::BasicMlp<T>> || !std::same_as<T, remarl::Scalar> || Network<HyperNet>)
class QmixMixer {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using Hypernet = HyperNet;
  struct Workspace {
    typename Hypernet::Cache w1, b1, wf, v;  ///< the four hypernetworks' forward passes
    const Matrix* hw1 = nullptr;             ///< hyper_w1's output of the last forward (in `w1`)
    const Matrix* hwf = nullptr;             ///< hyper_wf's output of the last forward (in `wf`)
    Matrix q;                               ///< N × J utilities of the last forward
    Index replicas = 1;                     ///< utility columns per state column of the last forward
    Matrix pre, hidden;                     ///< E × J: W_1ᵀ q + b_1 and its ELU
    Matrix aw1, awf;                        ///< |W_1(s)|, |W_2(s)| per state column (monotonic)
    Matrix dpre;                            ///< E × J: ∂L/∂pre of the last backward
    Matrix sw1, swf;                        ///< d weight/dh of the hypernetwork outputs (sign or 1)
    Matrix d_w1, d_b1, d_wf, d_v;           ///< gradients at the hypernetworks' outputs
    Vector q_tot;
  };

  /// @param embed E (FACMAC: 64 on MAMuJoCo, 32 on SMAC); @param hypernet_hidden H (64).
  QmixMixer(Index num_agents, Index state_dim, Index embed = 64, Index hypernet_hidden = 64, bool monotonic = true)
    requires std::same_as<HyperNet, nn::BasicMlp<T>>
      : n_(num_agents), e_(embed), monotonic_(monotonic), w1_(checked({state_dim, hypernet_hidden, embed * num_agents})),
        b1_({state_dim, embed}), wf_({state_dim, hypernet_hidden, embed}), v_({state_dim, embed, 1}) {
    REMARL_CHECK(num_agents >= 1, "remarl::QmixMixer: num_agents is ", num_agents, ", expected >= 1");
  }
  /// User hypernetworks: hyper_w1 S → E·N, hyper_b1 S → E, hyper_wf S → E, V S → 1.
  /// @throws remarl::Error when their sizes do not fit (S = hyper_w1's input size).
  QmixMixer(Index num_agents, Index embed, HyperNet hyper_w1, HyperNet hyper_b1, HyperNet hyper_wf, HyperNet v,
            bool monotonic = true)
      : n_(num_agents), e_(embed), monotonic_(monotonic), w1_(std::move(hyper_w1)), b1_(std::move(hyper_b1)),
        wf_(std::move(hyper_wf)), v_(std::move(v)) {
    REMARL_CHECK(num_agents >= 1 && embed >= 1, "remarl::QmixMixer: num_agents ", num_agents, ", embed ", embed,
                 ", expected both >= 1");
    const Index S = w1_.input_size();
    const Index outs[4] = {embed * num_agents, embed, embed, 1};
    for (int k = 0; k < 4; ++k)
      REMARL_CHECK(net(k).input_size() == S && net(k).output_size() == outs[k], "remarl::QmixMixer: hypernetwork ",
                   k, " maps ", net(k).input_size(), " -> ", net(k).output_size(), " vs expected ", S, " -> ",
                   outs[k], " (hyper_w1: E*N, hyper_b1: E, hyper_wf: E, V: 1 outputs from the state)");
  }

  [[nodiscard]] Index num_parameters() const noexcept {
    return w1_.num_parameters() + b1_.num_parameters() + wf_.num_parameters() + v_.num_parameters();
  }
  [[nodiscard]] Index num_agents() const noexcept { return n_; }
  [[nodiscard]] Index embed() const noexcept { return e_; }

  /// PyTorch's default Linear init for the four hypernetworks.
  void init(Eigen::Ref<Vector> theta, Rng& rng) const {
    check_shape(theta, num_parameters(), 1, "remarl::QmixMixer::init", "theta", "num_parameters() x 1");
    for (int k = 0; k < 4; ++k) detail::init_default(net(k), part(theta, k), rng);
  }

  /// JaxMARL's QMIX init (`MixingNetwork(init_scale)`): every kernel of the four hypernetworks
  /// orthogonal with gain `kernel_scale` (the paper's 1e-3 on SMAX), every bias 0. The mixing
  /// weights |W_1(s)|, |W_2(s)| then start near 0, so Q_tot starts near V(s) ≈ 0.
  void init_orthogonal(Eigen::Ref<Vector> theta, Rng& rng, T kernel_scale) const
    requires std::same_as<HyperNet, nn::BasicMlp<T>>
  {
    check_shape(theta, num_parameters(), 1, "remarl::QmixMixer::init_orthogonal", "theta", "num_parameters() x 1");
    REMARL_CHECK(std::isfinite(static_cast<double>(kernel_scale)) && kernel_scale > T(0),
                 "remarl::QmixMixer::init_orthogonal: kernel_scale is ", kernel_scale, ", expected > 0");
    for (int k = 0; k < 4; ++k) net(k).init_orthogonal(part(theta, k), rng, kernel_scale, kernel_scale);
  }

  /// Multiply-adds of one forward column: the four hypernetworks and the mixing (N·E + E).
  [[nodiscard]] Index multiply_adds() const noexcept
    requires requires(const HyperNet& h) { h.multiply_adds(); }
  {
    return w1_.multiply_adds() + b1_.multiply_adds() + wf_.multiply_adds() + v_.multiply_adds() + n_ * e_ + e_;
  }

  /// Q_tot for the J columns of `q` (N × J). `states` holds state_dim × J/replicas columns:
  /// utility column c is mixed under state column c / replicas, so R joint samples of one
  /// transition (DeterministicJointCritic's N per transition) share one hypernetwork pass.
  const Vector& forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& states,
                        const Eigen::Ref<const Matrix>& q, Workspace& ws, Index replicas = 1) const {
    constexpr const char* where = "remarl::QmixMixer::forward";
    check_shape(theta, num_parameters(), 1, where, "theta", "num_parameters() x 1");
    REMARL_CHECK(replicas >= 1, where, ": replicas is ", replicas, ", expected >= 1");
    check_shape(q, n_, states.cols() * replicas, where, "utilities q", "num_agents x states.cols()*replicas");
    const Index J = q.cols(), R = replicas;
    const Matrix& hw1 = w1_.forward(part(theta, 0), states, ws.w1);
    const Matrix& hb1 = b1_.forward(part(theta, 1), states, ws.b1);
    const Matrix& hwf = wf_.forward(part(theta, 2), states, ws.wf);
    const Matrix& hv = v_.forward(part(theta, 3), states, ws.v);
    ws.hw1 = &hw1;
    ws.hwf = &hwf;
    ws.q = q;
    ws.replicas = R;
    // The mixing weights |W_1(s)|, |W_2(s)| (or W_1, W_2 when not monotonic), once per state column.
    const Matrix& w1 = mixing_weights(hw1, ws.aw1);
    const Matrix& wf = mixing_weights(hwf, ws.awf);
    if (ws.pre.rows() != e_ || ws.pre.cols() != J) ws.pre.resize(e_, J);
    for (Index c = 0; c < J; ++c) {
      const Index b = c / R;  // the state (hypernetwork) column of utility column c
      auto pre = ws.pre.col(c);
      pre = hb1.col(b);
      // Column b of w1 viewed as N × E row-major (pymarl's view(-1, n_agents, embed)): w(j, e) = w1(j·E + e, b).
      for (Index j = 0; j < n_; ++j) pre += q(j, c) * w1.col(b).segment(j * e_, e_);
    }
    // ELU (α = 1) as e^x − 1, on whole vectors: Eigen's expm1 is a scalar libm loop (3 % of a FACMAC
    // iteration); near 0 this loses relative, not absolute, precision (error about 1e-7).
    ws.hidden = (ws.pre.array() > T(0)).select(ws.pre.array(), ws.pre.array().exp() - T(1));
    ws.q_tot.resize(J);
    for (Index c = 0; c < J; ++c) ws.q_tot(c) = hv(0, c / R) + wf.col(c / R).dot(ws.hidden.col(c));
    return ws.q_tot;
  }

  /// dθ_F += ∂L/∂θ_F and dq = ∂L/∂q (N × J) through the last forward, for dq_tot = ∂L/∂Q_tot.
  /// With replicas R the hypernetworks' output gradients of a state column are summed over
  /// its R utility columns before their backward (the chain rule through the shared pass).
  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq_tot,
                Eigen::Ref<Vector> dtheta, Matrix& dq) const {
    const Index J = check_backward(ws, dq_tot), R = ws.replicas, S = J / R;
    const Matrix& hw1 = *ws.hw1;
    const Matrix& hwf = *ws.hwf;
    pre_gradient(ws, dq_tot, dq);
    slopes(hw1, ws.sw1);
    slopes(hwf, ws.swf);
    // The hypernetworks' output gradients, summed over the R utility columns of each state column.
    // d weight(w)/dw = sign(w) for |w| (0 at 0), 1 otherwise.
    ws.d_w1.setZero(e_ * n_, S);
    ws.d_b1.setZero(e_, S);
    ws.d_wf.setZero(e_, S);
    ws.d_v.setZero(1, S);
    for (Index c = 0; c < J; ++c) {
      const Index b = c / R;
      const T g = dq_tot(c);
      const auto dpre = ws.dpre.col(c).array();
      ws.d_v(0, b) += g;  // ∂Q_tot/∂V = 1
      ws.d_b1.col(b).array() += dpre;
      ws.d_wf.col(b).array() += g * ws.hidden.col(c).array() * ws.swf.col(b).array();
      for (Index j = 0; j < n_; ++j)
        ws.d_w1.col(b).segment(j * e_, e_).array() += dpre * ws.q(j, c) * ws.sw1.col(b).segment(j * e_, e_).array();
    }
    w1_.backward(part(theta, 0), ws.w1, ws.d_w1, part(dtheta, 0), nullptr);
    b1_.backward(part(theta, 1), ws.b1, ws.d_b1, part(dtheta, 1), nullptr);
    wf_.backward(part(theta, 2), ws.wf, ws.d_wf, part(dtheta, 2), nullptr);
    v_.backward(part(theta, 3), ws.v, ws.d_v, part(dtheta, 3), nullptr);
  }

  /// As backward, for dq = ∂L/∂q alone: no hypernetwork backward (an actor step's critic pass,
  /// FactoredQCritic::backward_actions). The same dq as backward's, bit for bit.
  void backward_utilities(const Eigen::Ref<const Vector>& /*theta*/, Workspace& ws,
                          const Eigen::Ref<const Vector>& dq_tot, Matrix& dq) const {
    check_backward(ws, dq_tot);
    pre_gradient(ws, dq_tot, dq);
  }

 private:
  static std::vector<Index> checked(std::vector<Index> sizes) {
    for (const Index s : sizes)
      REMARL_CHECK(s >= 1, "remarl::QmixMixer: state_dim, embed and hypernet_hidden must be >= 1 (got ", s, ")");
    return sizes;
  }
  /// J, the columns of the last forward, after checking dq_tot against them.
  static Index check_backward(const Workspace& ws, const Eigen::Ref<const Vector>& dq_tot) {
    const Index J = ws.q.cols();
    REMARL_CHECK(dq_tot.size() == J && J > 0, "remarl::QmixMixer::backward: dq_tot has ", dq_tot.size(),
                 " entries vs expected ", J, " (the columns of the last forward); call forward first");
    return J;
  }
  /// The mixing weights of hypernetwork outputs h: |h| (monotonic, written into `abs`) or h.
  const Matrix& mixing_weights(const Matrix& h, Matrix& abs) const {
    if (!monotonic_) return h;
    abs = h.cwiseAbs();
    return abs;
  }
  /// d weight(h)/dh entry by entry into `out`: sign(h) for |h| (the subgradient 0 at 0), 1 when not monotonic.
  void slopes(const Matrix& h, Matrix& out) const {
    if (monotonic_) {
      out = h.cwiseSign();
    } else {
      out.setOnes(h.rows(), h.cols());
    }
  }
  /// ws.dpre = ∂L/∂pre (E × J) and dq = ∂L/∂q through the last forward: ∂/∂pre = g W_2 ELU'(pre)
  /// with ELU'(x) = 1 (x > 0) or e^x = ELU(x) + 1.
  void pre_gradient(Workspace& ws, const Eigen::Ref<const Vector>& dq_tot, Matrix& dq) const {
    const Index J = ws.q.cols(), R = ws.replicas;
    const Matrix& w1 = monotonic_ ? ws.aw1 : *ws.hw1;
    const Matrix& wf = monotonic_ ? ws.awf : *ws.hwf;
    ws.dpre = (ws.pre.array() > T(0)).select(T(1), ws.hidden.array() + T(1));
    if (dq.rows() != n_ || dq.cols() != J) dq.resize(n_, J);
    for (Index c = 0; c < J; ++c) {
      const Index b = c / R;
      ws.dpre.col(c).array() *= dq_tot(c) * wf.col(b).array();
      for (Index j = 0; j < n_; ++j) dq(j, c) = ws.dpre.col(c).dot(w1.col(b).segment(j * e_, e_));
    }
  }
  [[nodiscard]] const Hypernet& net(int k) const { return k == 0 ? w1_ : k == 1 ? b1_ : k == 2 ? wf_ : v_; }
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
  Hypernet w1_, b1_, wf_, v_;
};

static_assert(Mixer<QmixMixer<float>> && Mixer<QmixMixer<double>>);

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_QMIX_MIXER_HPP
