// expect: remarl::MultiAgentEnv: the environment needs `const Matrix& final_observations\(\) const`
// A batched environment without the final observations of the copies that just ended.
#include <cstdint>

#include "remarl/concepts/multi_agent_env.hpp"

using remarl::Flags;
using remarl::Index;
using remarl::Matrix;

struct NoFinal {
  using Actions = remarl::VectorI;
  Index num_envs() const;
  Index num_agents() const;
  Index obs_dim() const;
  Index state_dim() const;
  void reset(std::uint64_t seed);
  void step(const Actions& a);
  const Matrix& observations() const;
  const Matrix& state() const;
  const Matrix& rewards() const;
  const Flags& terminated() const;
  const Flags& truncated() const;
  const Flags& success() const;
  const Flags& agent_active() const;
};

static_assert(remarl::check_multi_agent_env<NoFinal>());
