// remarl/objectives/mixer.hpp — the Mixer concept (F(s, Q_1..Q_N) of FACMAC, eq. 10/12) and VdnMixer.
// SPDX-License-Identifier: MIT
#ifndef REMARL_OBJECTIVES_MIXER_HPP
#define REMARL_OBJECTIVES_MIXER_HPP

#include <concepts>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE {

/// Sizes a mixer reports: its flat parameter count.
template <class M>
concept HasMixerParameters = requires(const M& m) {
  typename M::Scalar;
  typename M::Workspace;
  { m.num_parameters() } -> std::convertible_to<Index>;
};

/// Q_tot = F(θ_F, s, q) for J columns: `states` state_dim × J, `q` N × J (row j = Q_j).
template <class M>
concept HasMix = HasMixerParameters<M> &&
    requires(const M& m, const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, 1>& theta,
             const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, Eigen::Dynamic>& x,
             typename M::Workspace& ws) {
  { m.forward(theta, x, x, ws) } -> std::convertible_to<const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, 1>&>;
};

/// Back-propagates dQ_tot (J) through the last forward: dθ_F += ∂L/∂θ_F, dq = ∂L/∂q (N × J).
template <class M>
concept HasMixBackward = HasMixerParameters<M> &&
    requires(const M& m, const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, 1>& v,
             Eigen::Ref<Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, 1>> dtheta,
             Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, Eigen::Dynamic>& dq, typename M::Workspace& ws) {
  m.backward(v, ws, v, dtheta, dq);
};

/// A state-conditioned mixing function F(s, Q_1..Q_N) (FACMAC's mixer), a pure function of its
/// flat parameters θ_F like every network here. Two optional members make the actor step
/// cheaper and are used when present (FactoredQCritic): `forward(θ, states, q, ws, R)` with
/// states of J/R columns, utility column c mixed under state column c / R (so R joint samples
/// of one transition share the state-conditioned part), and `backward_utilities(θ, ws,
/// dq_tot, dq)`, backward's dq without the parameter gradient. Models: VdnMixer (Σ_j Q_j, no parameters) and
/// QmixMixer (objectives/qmix_mixer.hpp: |W_1(s)|, |W_2(s)| from hypernetworks over s).
template <class M>
concept Mixer = HasMix<M> && HasMixBackward<M>;

/// Optional: `forward(θ, states, q, ws, replicas)`, states of J/R columns, utility column c mixed
/// under state column c / R.
template <class M>
concept MixerTakesReplicas = HasMix<M> &&
    requires(const M& m, const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, 1>& theta,
             const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, Eigen::Dynamic>& x,
             typename M::Workspace& ws) {
  { m.forward(theta, x, x, ws, Index{1}) } -> std::convertible_to<const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, 1>&>;
};

/// Optional: `backward_utilities(θ, ws, dq_tot, dq)`, backward's dq = ∂L/∂q without θ_F's gradient.
template <class M>
concept MixerHasBackwardUtilities = HasMixerParameters<M> &&
    requires(const M& m, const Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, 1>& v,
             Eigen::Matrix<typename M::Scalar, Eigen::Dynamic, Eigen::Dynamic>& dq, typename M::Workspace& ws) {
  m.backward_utilities(v, ws, v, dq);
};

namespace detail {
/// dq(j, c) = dq_tot(c), the utility gradient of a mixer with ∂Q_tot/∂Q_j = 1 (VDN, VDN-S),
/// after checking dq_tot against the `columns` of the last forward.
template <class Vec, class Mat>
void unit_mixer_gradient(const char* who, Index num_agents, Index columns, const Vec& dq_tot, Mat& dq) {
  REMARL_CHECK(num_agents >= 1 && dq_tot.size() == columns, who, "::backward: dq_tot has ", dq_tot.size(),
               " entries vs expected ", columns, " (the columns of the last forward); call forward first");
  if (dq.rows() != num_agents || dq.cols() != dq_tot.size()) dq.resize(num_agents, dq_tot.size());
  dq.rowwise() = dq_tot.transpose();
}
}  // namespace detail

/// VDN (Sunehag et al. 2017): Q_tot = Σ_j Q_j, ignoring the state; ∂Q_tot/∂Q_j = 1.
template <class T = Scalar>
class VdnMixer {
 public:
  using Scalar = T;
  using Vector = Eigen::Matrix<T, Eigen::Dynamic, 1>;
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  struct Workspace {
    Vector q_tot;        ///< J: the last forward's Q_tot
    Index num_agents = -1;
  };

  [[nodiscard]] Index num_parameters() const noexcept { return 0; }

  /// @param q N × J utilities; `states` is not used (VDN is not state-conditioned), nor is
  /// `replicas` (the optional argument of a mixer that shares one state column among R
  /// utility columns, QmixMixer's).
  const Vector& forward(const Eigen::Ref<const Vector>& /*theta*/, const Eigen::Ref<const Matrix>& /*states*/,
                        const Eigen::Ref<const Matrix>& q, Workspace& ws, Index /*replicas*/ = 1) const {
    ws.q_tot.noalias() = q.colwise().sum().transpose();
    ws.num_agents = q.rows();
    return ws.q_tot;
  }

  /// dq(j, c) = dq_tot(c): the sum passes the upstream gradient to every utility unchanged.
  void backward(const Eigen::Ref<const Vector>& /*theta*/, Workspace& ws, const Eigen::Ref<const Vector>& dq_tot,
                Eigen::Ref<Vector> /*dtheta*/, Matrix& dq) const {
    detail::unit_mixer_gradient("remarl::VdnMixer", ws.num_agents, ws.q_tot.size(), dq_tot, dq);
  }
  /// As backward (VDN has no parameters).
  void backward_utilities(const Eigen::Ref<const Vector>& /*theta*/, Workspace& ws,
                          const Eigen::Ref<const Vector>& dq_tot, Matrix& dq) const {
    detail::unit_mixer_gradient("remarl::VdnMixer", ws.num_agents, ws.q_tot.size(), dq_tot, dq);
  }
};

static_assert(Mixer<VdnMixer<float>> && Mixer<VdnMixer<double>>);

}  // namespace remarl

#endif  // REMARL_OBJECTIVES_MIXER_HPP
