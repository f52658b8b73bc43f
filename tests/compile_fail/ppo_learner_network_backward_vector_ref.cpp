// expect: remarl::Network: backward must take `Eigen::Ref<Vector> dtheta`, not `Vector& dtheta`
// A user's critic network whose backward takes its gradient as Vector&, given to MAPPO: the PPO
// learner checks its networks with check_network, so the first error names the fix.
#include "remarl/algorithms/re.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::Vector;

struct Tanh2 {
  struct Cache {};
  Index num_parameters() const { return 1; }
  Index input_size() const { return 1; }
  Index output_size() const { return 1; }
  void init(Eigen::Ref<Vector>, remarl::Rng&, float) const {}
  const Matrix& forward(Eigen::Ref<const Vector>, const Eigen::Ref<const Matrix>& x, Cache&) const;
  void backward(Eigen::Ref<const Vector>, Cache&, const Eigen::Ref<const Matrix>&, Vector& dtheta, Matrix*) const;
};

static_assert(sizeof(remarl::BasicMappo<remarl::nn::Mlp, Tanh2>) > 0);
