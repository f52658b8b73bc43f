// expect: remarl::Network: forward must be a const member function
// forward is not const: a learner evaluates one network at several theta through a const reference.
#include "remarl/concepts/network.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::Vector;

struct Mutable {
  struct Cache {};
  Index num_parameters() const { return 1; }
  Index input_size() const { return 1; }
  Index output_size() const { return 1; }
  void init(Eigen::Ref<Vector>, remarl::Rng&, float) const {}
  const Matrix& forward(Eigen::Ref<const Vector>, const Eigen::Ref<const Matrix>& x, Cache&);
  void backward(Eigen::Ref<const Vector>, Cache&, const Eigen::Ref<const Matrix>&, Eigen::Ref<Vector>, Matrix*) const;
};

static_assert(remarl::check_network<Mutable>());
