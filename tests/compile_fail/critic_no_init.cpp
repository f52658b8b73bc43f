// expect: remarl::OffPolicyCritic: init must be callable as `void init\(Eigen::Ref<Vector> theta, Rng& rng\) const`
// A JointActionCritic that OffPolicyLearner cannot initialise: init(theta, rng) is missing.
#include "remarl/concepts/joint_action_critic.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::Vector;

struct Critic {
  using Scalar = float;
  struct Workspace {};
  Index num_agents() const;
  Index action_dim() const;
  Index num_parameters() const;
  const Vector& q(const Eigen::Ref<const Vector>&, const remarl::JointActionBatch<float>&, Workspace&) const;
  void backward(const Eigen::Ref<const Vector>&, Workspace&, const Eigen::Ref<const Vector>&, Eigen::Ref<Vector>,
                Matrix&) const;
};

static_assert(remarl::JointActionCritic<Critic>);
static_assert(remarl::check_joint_action_critic<Critic, true>());
