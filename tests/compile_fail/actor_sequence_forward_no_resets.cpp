// expect: remarl::SequenceNetwork: forward must be callable as `const Matrix& forward\(Eigen::Ref<const Vector> theta, const Eigen::Ref<const Matrix>& x, const Eigen::Ref<const Matrix>& h0, const Eigen::Ref<const FlagMatrix>& resets
// A user's recurrent actor (it has hidden_size()) whose forward forgets the episode-start resets:
// the multi-agent actor checks it as a SequenceNetwork and names the expected signature.
#include "remarl/algorithms/multi_agent_actor.hpp"

using remarl::Index;
using remarl::Matrix;
using remarl::Vector;

struct Gru2 {
  struct Cache {};
  Index num_parameters() const { return 1; }
  Index input_size() const { return 1; }
  Index output_size() const { return 1; }
  Index hidden_size() const { return 1; }
  void init(Eigen::Ref<Vector>, remarl::Rng&) const {}
  const Matrix& forward(Eigen::Ref<const Vector>, const Eigen::Ref<const Matrix>& x, const Eigen::Ref<const Matrix>& h0,
                        Cache&) const;
  void backward(Eigen::Ref<const Vector>, Cache&, const Eigen::Ref<const Matrix>&, Eigen::Ref<Vector>, Matrix*,
                Matrix*) const;
};

static_assert(sizeof(remarl::BasicMultiAgentActor<Gru2>) > 0);
