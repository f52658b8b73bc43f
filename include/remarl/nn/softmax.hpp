// remarl/nn/softmax.hpp — masked, batched log-softmax shared by Categorical and GumbelSoftmax.
// SPDX-License-Identifier: MIT
#ifndef REMARL_NN_SOFTMAX_HPP
#define REMARL_NN_SOFTMAX_HPP

#include <Eigen/Core>
#include <cmath>
#include <limits>
#include <string_view>

#include "remarl/core/abi.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::nn::detail {

/// Reusable buffers of `masked_log_softmax` (resized only when the shape changes).
template <class T>
struct SoftmaxWorkspace {
  using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;
  using RowVector = Eigen::Matrix<T, 1, Eigen::Dynamic>;
  Matrix log_probs;  ///< n × B, −inf where masked
  Matrix probs;      ///< n × B, exactly 0 where masked
  Matrix maskf;      ///< n × B mask as 0/1 in T (vectorises the select)
  RowVector colmax;  ///< per-column max, then log-sum-exp
  RowVector colsum;
  bool masked = false;

  void resize(Index n, Index batch) {
    if (log_probs.rows() != n || log_probs.cols() != batch) {
      log_probs.resize(n, batch);
      probs.resize(n, batch);
      colmax.resize(batch);
      colsum.resize(batch);
    }
  }
};

/// Throws remarl::Error naming the first non-finite entry of `z` and its shape.
template <class Derived>
void check_finite_logits(const Eigen::MatrixBase<Derived>& z, std::string_view who, std::string_view what) {
  if (z.allFinite()) [[likely]] return;
  for (Index j = 0; j < z.cols(); ++j)
    for (Index i = 0; i < z.rows(); ++i)
      if (!std::isfinite(static_cast<double>(z(i, j))))
        ::remarl::detail::fail(who, ": ", what, " hold a non-finite value (", z(i, j), ") at row ", i, ", column ", j,
             " (", what, " ", z.rows(), " x ", z.cols(),
             "). Logits must be finite: exclude actions with the mask, not with -inf");
}

/// log-softmax and softmax of every column of `z` over the available entries (mask = 1), into
/// `ws`. Masked entries get log-probability −inf and probability exactly 0. `mask` may be null.
/// One vectorised finiteness check on `z` and one on the column maxima (all-zero mask columns).
template <class T>
void masked_log_softmax(const Eigen::Ref<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>>& z,
                        const Eigen::Ref<const FlagMatrix>* mask, SoftmaxWorkspace<T>& ws,
                        std::string_view who) {
  constexpr T kNegInf = -std::numeric_limits<T>::infinity();
  const Index n = z.rows(), batch = z.cols();
  REMARL_CHECK(n >= 1, who, ": logits have shape ", n, " x ", batch, ", expected at least 1 action row");
  check_finite_logits(z, who, "logits");
  ws.resize(n, batch);
  ws.masked = mask != nullptr;
  if (mask != nullptr) {
    check_shape(*mask, n, batch, who, "mask", "the logits' shape, n_actions x batch");
    if (ws.maskf.rows() != n || ws.maskf.cols() != batch) ws.maskf.resize(n, batch);
    ws.maskf = mask->template cast<T>();
    ws.log_probs = (ws.maskf.array() > T(0)).select(z, kNegInf);
  } else {
    ws.log_probs = z;
  }
  ws.colmax = ws.log_probs.colwise().maxCoeff();
  if (mask != nullptr && !(ws.colmax.array() > kNegInf).all()) [[unlikely]] {
    for (Index j = 0; j < batch; ++j)
      if (!(ws.colmax(j) > kNegInf))
        ::remarl::detail::fail(who, ": mask column ", j, " has no available action (mask ", mask->rows(), " x ",
             mask->cols(), ", logits ", n, " x ", batch,
             "). Every sample needs at least one action with mask = 1");
  }
  ws.log_probs.rowwise() -= ws.colmax;
  ws.probs = ws.log_probs.array().exp().matrix();
  // exp(−inf) is not guaranteed to be exactly 0 in Eigen's vectorised exp: zero masked entries.
  if (mask != nullptr) ws.probs.array() *= ws.maskf.array();
  ws.colsum = ws.probs.colwise().sum();  // >= 1: the max entry contributes exp(0)
  ws.probs.array().rowwise() /= ws.colsum.array();
  ws.colsum = ws.colsum.array().log().matrix();
  ws.log_probs.rowwise() -= ws.colsum;
}

}  // namespace remarl::nn::detail

#endif  // REMARL_NN_SOFTMAX_HPP
