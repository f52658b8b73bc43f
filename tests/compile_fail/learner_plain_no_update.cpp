// expect: remarl::Learner: update must be callable as `update\(const Policies& previous_level, int level\)`
// A learner whose update takes no previous-level policies.
#include "remarl/concepts/learner.hpp"

struct NoLevelInput {
  struct State {};
  using Policies = double;
  State state() const { return {}; }
  void restore(const State&) {}
  Policies policies() const { return 0.0; }
  void update() {}
};

static_assert(remarl::check_learner<NoLevelInput>());
