// expect: remarl::MultiAgentEnv: step must be callable as `void step\(const Actions& actions\)`
// step takes a non-const reference to the actions, which a runner's const actions do not bind to.
#include <cstdint>

#include "remarl/concepts/multi_agent_env.hpp"

using remarl::Index;

struct MutatingStep {
  using Actions = remarl::VectorI;
  Index num_envs() const;
  Index num_agents() const;
  Index obs_dim() const;
  Index state_dim() const;
  void reset(std::uint64_t seed);
  void step(Actions& a);
};

static_assert(remarl::check_multi_agent_env<MutatingStep>());
