// expect: remarl::JointActionCritic: backward must be callable as `void backward\(const Eigen::Ref<const Vector>& theta, Workspace& ws
// A joint-action critic whose backward takes dtheta as Vector& (does not bind to a gradient segment).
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
  void backward(const Eigen::Ref<const Vector>&, Workspace&, const Eigen::Ref<const Vector>&, Vector& dtheta,
                Matrix& dq_da) const;
};

static_assert(remarl::check_joint_action_critic<Critic>());
