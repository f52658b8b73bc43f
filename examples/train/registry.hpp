// remarl-train: the registry of algorithms and environment families (the plug-in points).
// SPDX-License-Identifier: MIT
#ifndef REMARL_EXAMPLES_TRAIN_REGISTRY_HPP
#define REMARL_EXAMPLES_TRAIN_REGISTRY_HPP

#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "../common/env_families.hpp"
#include "remarl/core/communicator.hpp"
#include "remarl/train/experiment.hpp"
#include "settings.hpp"

namespace remarl_train {

/// An algorithm the harness can train: its name (the --algo value), its recursion-level
/// defaults and the settings it reads beyond the harness's own (shared keys are declared once;
/// the first declaration wins).
struct AlgorithmInfo {
  std::string name;
  std::string description;
  int default_k = 1;  ///< K used when --k is 0 (the default)
  int min_k = 1, max_k = 1;
  std::vector<SettingSpec> settings;
  /// Shared settings whose default differs for this algorithm (e.g. the off-policy family's lr
  /// 1e-3 and num_envs 1); applied by `resolve` where neither a flag nor a config file set them.
  std::vector<std::pair<std::string, Value>> defaults;
  /// Its sessions can spread one run over the ranks of a communicator (SessionRequest::comm;
  /// docs/distributed.md). Others train one run per process (sweeps still spread the runs).
  bool data_parallel = false;
  /// Its sessions train a recurrent actor with `recurrent` = true (the PPO family on SMAX:
  /// mappo, remappo, ippo; docs/algorithms/remappo.md#recurrent). Others reject the setting.
  bool recurrent = false;
};

/// An environment family: the prefix before ':' in --env and its tasks. The bundled families are
/// declared and constructed in one place for remarl-train and remarl-env alike: a plug-in
/// registers `F::family()` and builds its environments with `F::make` of the family's
/// EnvFactory (examples/common/smax_env.hpp, mujoco_env.hpp).
using EnvFamilyInfo = remarl_examples::EnvFamily;

/// What a factory receives: resolved settings, the task after ':', the seed and thread count.
struct SessionRequest {
  const Settings& settings;
  std::string task;
  std::uint64_t seed = 0;
  int threads = 1;
  /// The ranks this one run is spread over (data-parallel, docs/distributed.md); nullptr is one
  /// process. A family that cannot split a run rejects a communicator of more than one rank.
  remarl::Communicator* comm = nullptr;
};
using SessionFactory = std::function<std::unique_ptr<remarl::TrainingSession>(const SessionRequest&)>;

/// The environment copies this rank steps in a data-parallel run: copies [first_copy,
/// first_copy + copies) of the run's `total_envs` (all of them without a communicator of more
/// than one rank). Every family's plug-in splits its copies this way (docs/distributed.md).
struct CopyShard {
  remarl::Index copies = 0;
  remarl::Index first_copy = 0;
};
/// @throws remarl::Error when the rank count does not divide total_envs.
inline CopyShard shard_copies(remarl::Index total_envs, const remarl::Communicator* comm) {
  if (comm == nullptr || comm->size() <= 1) return {total_envs, 0};
  REMARL_CHECK(total_envs % comm->size() == 0, "remarl-train: num_envs = ", total_envs, " copies over ",
               comm->size(), " ranks, expected the rank count to divide num_envs");
  const remarl::Index copies = total_envs / comm->size();
  return {copies, copies * comm->rank()};
}

/// Algorithms, env families and the (algorithm, family) factories that build sessions. A new
/// algorithm or env family is one source file that registers itself (see ppo_smax_plugin.cpp), the
/// CLI code reads only this registry.
class Registry {
 public:
  /// The registry of the remarl-train binary (filled by static registrars in its sources).
  static Registry& global() {
    static Registry r;
    return r;
  }

  void add_algorithm(AlgorithmInfo a) {
    const std::string n = a.name;
    algorithms_[n] = std::move(a);
  }
  void add_family(EnvFamilyInfo f) {
    const std::string p = f.prefix;
    families_[p] = std::move(f);
  }
  void add_factory(const std::string& algorithm, const std::string& family, SessionFactory f) {
    factories_[{algorithm, family}] = std::move(f);
  }

  [[nodiscard]] const std::map<std::string, AlgorithmInfo>& algorithms() const noexcept { return algorithms_; }
  [[nodiscard]] const std::map<std::string, EnvFamilyInfo>& families() const noexcept { return families_; }

  [[nodiscard]] std::vector<std::string> algorithm_names() const {
    std::vector<std::string> v;
    for (const auto& [n, a] : algorithms_) v.push_back(n);
    return v;
  }

  [[nodiscard]] const AlgorithmInfo& algorithm(const std::string& name) const {
    const auto it = algorithms_.find(name);
    if (it == algorithms_.end()) {
      std::string known;
      for (const auto& n : algorithm_names()) known += (known.empty() ? "" : ", ") + n;
      remarl::detail::fail("remarl-train: unknown algorithm '", name, "'; known algorithms: ", known);
    }
    return it->second;
  }

  /// Splits and checks FAMILY:TASK; errors list the known families or the family's tasks.
  [[nodiscard]] std::pair<std::string, std::string> parse_env(const std::string& spec) const {
    std::vector<EnvFamilyInfo> families;
    for (const auto& [p, f] : families_) families.push_back(f);
    return remarl_examples::parse_env_spec(families, spec, "remarl-train", "'env' = \"" + spec + "\"");
  }

  /// Every setting: the harness's own, then each algorithm's (first declaration of a key wins).
  [[nodiscard]] std::vector<SettingSpec> all_settings(const std::vector<SettingSpec>& harness) const {
    std::vector<SettingSpec> out = harness;
    std::set<std::string> seen;
    for (const auto& s : out) seen.insert(s.key);
    for (const auto& [n, a] : algorithms_)
      for (const auto& s : a.settings)
        if (seen.insert(s.key).second) out.push_back(s);
    return out;
  }

  /// The factory for (algorithm, family); errors list the supported pairs.
  [[nodiscard]] const SessionFactory& factory(const std::string& algorithm, const std::string& family) const {
    const auto it = factories_.find({algorithm, family});
    if (it == factories_.end()) {
      std::string known;
      for (const auto& [k, f] : factories_) known += (known.empty() ? "" : ", ") + k.first + " on " + k.second;
      remarl::detail::fail("remarl-train: algorithm '", algorithm, "' is not available for env family '", family,
                           "'; supported pairs: ", known);
    }
    return it->second;
  }

 private:
  std::map<std::string, AlgorithmInfo> algorithms_;
  std::map<std::string, EnvFamilyInfo> families_;
  std::map<std::pair<std::string, std::string>, SessionFactory> factories_;
};

}  // namespace remarl_train

#endif  // REMARL_EXAMPLES_TRAIN_REGISTRY_HPP
