// remarl/objectives/vdn_state_mixer.hpp — VDN-S: Σ_j Q_j + V(s), FACMAC's `vdn-s` mixer, a Mixer.
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_VDN_STATE_MIXER_HPP
#define REMARL_OBJECTIVES_VDN_STATE_MIXER_HPP

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"
#include "remarl/nn/mlp.hpp"
#include "remarl/objectives/mixer.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// VDN with a state value (FACMAC's `VDNState`, specs/offpolicy.md "Other mixers"):
/// Q_tot = Σ_j Q_j + V(s), V = Linear(S, E) → ReLU → Linear(E, 1). ∂Q_tot/∂Q_j = 1, so it is
/// monotonic like VDN; θ_F is V's parameters. Models Mixer.
/// @tparam T float for training, double for gradient checks.
template <class T = Scalar>
class VdnStateMixer {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using StateNetwork = nn::BasicMlp<T>;  ///< V(s)'s network (not named `Network`: that is the concept)
  struct Workspace {
    typename StateNetwork::Cache v;  ///< V(s)'s forward pass
    Vector q_tot;               ///< J: the last forward's Q_tot
    Matrix dv;                  ///< 1 × J seed of V's backward
    Index num_agents = -1;
    Index replicas = 1;         ///< utility columns per state column of the last forward
  };

  /// @param embed E, V's hidden width (FACMAC's mixing_embed_dim: 64 on MAMuJoCo).
  VdnStateMixer(Index num_agents, Index state_dim, Index embed = 64) : n_(num_agents), v_({state_dim, embed, 1}) {
    REMARL_CHECK(num_agents >= 1, "remarl::VdnStateMixer: num_agents is ", num_agents, ", expected >= 1");
  }

  [[nodiscard]] Index num_parameters() const noexcept { return v_.num_parameters(); }
  [[nodiscard]] Index num_agents() const noexcept { return n_; }

  /// PyTorch's default Linear init for V.
  void init(Eigen::Ref<Vector> theta, Rng& rng) const { v_.init_uniform(theta, rng); }

  /// @param states state_dim × J/replicas; @param q N × J utilities, column c mixed under
  /// state column c / replicas (one V(s) pass per state column).
  const Vector& forward(const Eigen::Ref<const Vector>& theta, const Eigen::Ref<const Matrix>& states,
                        const Eigen::Ref<const Matrix>& q, Workspace& ws, Index replicas = 1) const {
    REMARL_CHECK(replicas >= 1, "remarl::VdnStateMixer::forward: replicas is ", replicas, ", expected >= 1");
    check_shape(q, n_, states.cols() * replicas, "remarl::VdnStateMixer::forward", "utilities q",
                "num_agents x states.cols()*replicas");
    const Matrix& v = v_.forward(theta, states, ws.v);
    ws.replicas = replicas;
    if (replicas == 1) {
      ws.q_tot.noalias() = (q.colwise().sum() + v).transpose();
    } else {
      ws.q_tot.resize(q.cols());
      for (Index c = 0; c < q.cols(); ++c) ws.q_tot(c) = q.col(c).sum() + v(0, c / replicas);
    }
    ws.num_agents = q.rows();
    return ws.q_tot;
  }

  /// dθ += V's gradient; dq(j, c) = dq_tot(c).
  void backward(const Eigen::Ref<const Vector>& theta, Workspace& ws, const Eigen::Ref<const Vector>& dq_tot,
                Eigen::Ref<Vector> dtheta, Matrix& dq) const {
    detail::unit_mixer_gradient("remarl::VdnStateMixer", ws.num_agents, ws.q_tot.size(), dq_tot, dq);
    if (ws.replicas == 1) {
      ws.dv = dq_tot.transpose();
    } else {  // V's output gradient of a state column: the sum over its replicas
      ws.dv.setZero(1, dq_tot.size() / ws.replicas);
      for (Index c = 0; c < dq_tot.size(); ++c) ws.dv(0, c / ws.replicas) += dq_tot(c);
    }
    v_.backward(theta, ws.v, ws.dv, dtheta);
  }

  /// As backward, for dq alone (∂Q_tot/∂Q_j = 1): V's backward is skipped.
  void backward_utilities(const Eigen::Ref<const Vector>& /*theta*/, Workspace& ws,
                          const Eigen::Ref<const Vector>& dq_tot, Matrix& dq) const {
    detail::unit_mixer_gradient("remarl::VdnStateMixer", ws.num_agents, ws.q_tot.size(), dq_tot, dq);
  }

 private:
  Index n_;
  StateNetwork v_;
};

static_assert(Mixer<VdnStateMixer<float>> && Mixer<VdnStateMixer<double>>);

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_VDN_STATE_MIXER_HPP
