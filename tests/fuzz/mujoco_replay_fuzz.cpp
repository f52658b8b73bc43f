// libFuzzer target: the multi-agent MuJoCo replay writer (examples/common/mujoco_replay.hpp)
// driven by an arbitrary policy. The input picks the task, the environment options (time limit,
// frame skip, observation depth, reset noise) and the reset seed, then supplies every action as a
// byte or a raw double (NaN, infinities and huge values included: a policy loaded from a hostile
// checkpoint can return anything); the episode stops early where the input ends. A remarl::Error
// is a correct answer; anything else is a finding.
// SPDX-License-Identifier: MIT
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

#include "../../examples/common/mujoco_env.hpp"
#include "../../examples/common/mujoco_replay.hpp"
#include "fuzz_util.hpp"

namespace {
struct OutOfInput {};  // the input's actions are used up: the episode ends there
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::vector<std::string> tasks = remarl_examples::MujocoEnvFactory::family().tasks();
  remarl_fuzz::Bytes in(data, size);
  remarl::envs::MujocoOptions o;
  const std::string& task = tasks[in.byte() % tasks.size()];
  o.max_episode_steps = 1 + in.byte() % 64;  // short episodes keep an input fast
  o.frame_skip = in.byte() % 8;
  o.agent_obsk = in.byte() % 4;
  o.global_categories = (in.byte() & 1) != 0;
  if ((in.byte() & 1) != 0) o.reset_noise_scale = in.f64();
  const std::uint64_t seed = in.u64();
  try {
    auto env = remarl_examples::MujocoEnvFactory::make({.task = task, .copies = 1, .options = o, .seed = seed});
    std::ostringstream out;
    (void)remarl_examples::write_mujoco_episode(*env, out, [&](const remarl::Matrix& /*obs*/, remarl::Matrix& a) {
      if (in.empty()) throw OutOfInput{};
      for (remarl::Index i = 0; i < a.size(); ++i) {
        // Mostly in [-1, 1] from one byte; a 0xFF byte is followed by a raw double.
        const std::uint8_t b = in.byte();
        a.data()[i] = b == 0xFF ? in.f64() : (static_cast<double>(b) - 127.0) / 127.0;
      }
    });
  } catch (const remarl::Error& e) {
    remarl_fuzz::rejected(e);
  } catch (const OutOfInput&) {
  }
  return 0;
}
