// remarl/envs/meetup_re.hpp — the paper's names for recursive gradient ascent on Meet-up.
// SPDX-License-Identifier: MIT
#ifndef REMARL_ENVS_MEETUP_RE_HPP
#define REMARL_ENVS_MEETUP_RE_HPP

#include "remarl/core/abi.hpp"
#include "remarl/envs/meetup.hpp"
#include "remarl/envs/meetup_learner.hpp"
#include "remarl/recursion.hpp"

namespace remarl::inline REMARL_ABI_NAMESPACE::envs {

/// A composition header (like algorithms' re.hpp): the learner knows nothing of Recursion,
/// Recursion knows nothing of Meet-up; these aliases put them together.
/// Plain simultaneous gradient ascent: level 1 only (the baseline).
using MeetUpGa = Recursion<1, MeetUpLearner>;
/// One level of recursive reasoning (the paper's "Re-" variant, k = 2).
using MeetUpReGa = Recursion<2, MeetUpLearner>;
/// k levels of recursive reasoning, k fixed at compile time.
template <int K>
using MeetUpRecursiveGa = Recursion<K, MeetUpLearner>;
/// k chosen at run time: `MeetUpDynamicGa ga(k, game, theta, config);`.
using MeetUpDynamicGa = Recursion<Dynamic, MeetUpLearner>;

}  // namespace remarl::envs

#endif  // REMARL_ENVS_MEETUP_RE_HPP
