// remarl-train: the recurrent off-policy session's factory (FACMAC / MADDPG and their Re- forms with
// GRU actors on SMAX, --recurrent true; recurrent_offpolicy_smax_plugin.cpp).
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_RECURRENT_OFFPOLICY_HPP
#define REMARL_EXAMPLES_TRAIN_RECURRENT_OFFPOLICY_HPP

#include <memory>

#include "registry.hpp"

namespace remarl_train {

/// A recurrent off-policy session on the request's SMAX map: MADDPG's central critic when
/// `maddpg`, else FACMAC's QMIX-mixed utilities; K levels from the `k` setting.
std::unique_ptr<remarl::TrainingSession> make_recurrent_offpolicy_smax(const SessionRequest& r, bool maddpg);

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_RECURRENT_OFFPOLICY_HPP
