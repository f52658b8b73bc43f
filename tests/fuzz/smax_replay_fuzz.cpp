// libFuzzer target: the SMAX replay writer (examples/common/smax_replay.hpp) driven by an
// arbitrary policy. The input picks the map and the reset seed, then supplies one byte per agent
// and step as that agent's action, out-of-range values included (a policy loaded from a hostile
// checkpoint can return anything); the episode is written as remarl-train --play --record writes
// it, and stops early where the input ends. A remarl::Error is a correct answer; anything else is
// a finding.
// SPDX-License-Identifier: MIT
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "../../examples/common/smax_env.hpp"
#include "../../examples/common/smax_replay.hpp"
#include "fuzz_util.hpp"

namespace {

struct OutOfInput {};  // the input's actions are used up: the episode ends there

struct BytePolicy {
  remarl_fuzz::Bytes* in;
  remarl::Index n_actions;
  template <class Obs, class Masks>
  void act_greedy(const Obs& /*obs*/, const Masks& /*masks*/, remarl::VectorI& actions) {
    if (in->empty()) throw OutOfInput{};
    for (remarl::Index i = 0; i < actions.size(); ++i) {
      // 0..n_actions-1 mostly; 254 and 255 stand for -1 and n_actions.
      const int b = in->byte();
      actions[i] = b == 254 ? -1 : b == 255 ? static_cast<int>(n_actions) : b % static_cast<int>(n_actions);
    }
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::vector<std::string> maps = remarl_examples::SmaxEnvFactory::family().tasks();
  remarl_fuzz::Bytes in(data, size);
  const std::string& map = maps[in.byte() % maps.size()];
  const std::uint64_t seed = in.u64();
  try {
    const remarl::envs::Smax probe(map, 1);
    BytePolicy policy{&in, probe.n_actions()};
    remarl_examples::write_smax_episode(map, policy, remarl_fuzz::scratch_dir() / "smax.jsonl", seed);
  } catch (const remarl::Error& e) {
    remarl_fuzz::rejected(e);
  } catch (const OutOfInput&) {
  }
  return 0;
}
