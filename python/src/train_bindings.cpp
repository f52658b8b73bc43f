// python/src/train_bindings.cpp — remarl.train / remarl.resume: remarl-train's harness in-process
// (examples/train/harness.hpp and its plug-ins, compiled into the module; docs/python.md#training).
// SPDX-License-Identifier: MIT
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "train/harness.hpp"

namespace remarl_python {

namespace {

namespace fs = std::filesystem;
using remarl_train::Registry;
using remarl_train::Settings;

/// Thrown out of a session's update when Python has a pending signal (Ctrl-C): the run stops
/// between two updates, its last checkpoint stays in place, and the Python error is re-raised.
struct Interrupted {};

/// A session that asks Python for pending signals before each update (with the GIL taken for
/// that moment only) and forwards everything else to the harness's own session.
class InterruptibleSession final : public remarl::TrainingSession {
 public:
  explicit InterruptibleSession(std::unique_ptr<remarl::TrainingSession> inner) : inner_(std::move(inner)) {}
  [[nodiscard]] int recursion_levels() const override { return inner_->recursion_levels(); }
  [[nodiscard]] std::vector<remarl::MetricSpec> metrics() const override { return inner_->metrics(); }
  remarl::UpdateReport update() override {
    {
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() != 0) throw Interrupted{};  // the Python error stays set
    }
    return inner_->update();
  }
  remarl::EvalReport evaluate(std::int64_t episodes, std::uint64_t seed) override {
    return inner_->evaluate(episodes, seed);
  }
  void reseed(std::uint64_t seed) override { inner_->reseed(seed); }
  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override { inner_->save(w, prefix); }
  void load(const remarl::CheckpointReader& r, std::string_view prefix) override { inner_->load(r, prefix); }
  void record_episode(const fs::path& file, std::uint64_t seed) override { inner_->record_episode(file, seed); }

 private:
  std::unique_ptr<remarl::TrainingSession> inner_;
};

/// remarl-train's registry with every factory's sessions made interruptible.
const Registry& python_registry() {
  static const Registry reg = [] {
    const Registry& g = Registry::global();
    Registry r;
    for (const auto& [n, a] : g.algorithms()) r.add_algorithm(a);
    for (const auto& [p, f] : g.families()) r.add_family(f);
    for (const auto& [n, a] : g.algorithms())
      for (const auto& [p, f] : g.families()) {
        const remarl_train::SessionFactory* factory = nullptr;
        try {
          factory = &g.factory(n, p);
        } catch (const remarl::Error&) {
          continue;  // no such pair
        }
        r.add_factory(n, p, [inner = *factory](const remarl_train::SessionRequest& req) {
          return std::unique_ptr<remarl::TrainingSession>(new InterruptibleSession(inner(req)));
        });
      }
    return r;
  }();
  return reg;
}

/// Runs `fn` with the GIL released; a Ctrl-C (Interrupted) is re-raised as the Python error set.
template <class Fn>
void run_released(Fn&& fn) {
  bool interrupted = false;
  {
    py::gil_scoped_release release;
    try {
      fn();
    } catch (const Interrupted&) {
      interrupted = true;
    }
  }
  if (interrupted) throw py::error_already_set();
}

/// `remarl.train(config)`: `config_json` holds remarl-train's settings (the keys of its JSON
/// configs). Checks every seed's run directory first, as the CLI does; returns the run directories.
std::vector<std::string> train(const std::string& config_json) {
  const Registry& reg = python_registry();
  Settings s(reg.all_settings(remarl_train::harness_settings(reg)));
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(config_json);
  } catch (const nlohmann::json::exception& e) {
    remarl::detail::fail("remarl.train: config is not valid JSON: ", e.what());
  }
  s.load_json(j, "remarl.train config:");
  remarl_train::resolve(s, reg);
  const auto& seeds = s.get_seeds("seeds");
  std::vector<std::string> dirs;
  for (auto seed : seeds) {
    const fs::path dir = remarl_train::run_directory(s, reg, seed);
    std::error_code ec;
    REMARL_CHECK(!fs::exists(dir / "config.json", ec), "remarl.train: run directory '", dir.string(),
                 "' already holds a run; continue it with remarl.resume('", dir.string(), "') or choose another out");
    dirs.push_back(dir.string());
  }
  for (auto seed : seeds) {
    remarl_train::create_run_directory(remarl_train::run_directory(s, reg, seed));
    remarl_train::write_run_config(s, reg, seed, remarl_train::run_directory(s, reg, seed));
  }
  run_released([&] {
    for (auto seed : seeds)
      remarl_train::run_one(s, reg, seed, remarl_train::run_directory(s, reg, seed), false, false, nullptr, false);
  });
  return dirs;
}

/// `remarl.resume(dir)`: remarl-train --resume DIR (a run directory or a parent of several).
std::vector<std::string> resume(const std::string& dir, bool previous, const std::string& progress,
                                std::int64_t threads) {
  const Registry& reg = python_registry();
  remarl_train::Cli cli(remarl_train::kAbout);  // no flags: the runs' config.json decide
  std::vector<std::pair<Settings, std::uint64_t>> jobs;
  std::vector<fs::path> dirs = remarl_train::find_run_dirs(dir);
  for (const auto& d : dirs) {
    auto job = remarl_train::load_run_settings(d, reg, cli);
    if (!progress.empty()) job.first.set_text("progress", progress, "remarl.resume:");
    if (threads > 0) job.first.set_text("threads", std::to_string(threads), "remarl.resume:");
    jobs.push_back(std::move(job));
  }
  run_released([&] {
    for (std::size_t i = 0; i < jobs.size(); ++i) {
      const bool started = previous || fs::exists(remarl::Experiment::checkpoint_path(dirs[i]));
      remarl_train::run_one(jobs[i].first, reg, jobs[i].second, dirs[i], started, previous, nullptr);
    }
  });
  std::vector<std::string> out;
  for (const auto& d : dirs) out.push_back(d.string());
  return out;
}

}  // namespace

void bind_train(py::module_& m) {
  m.def("_train", &train, py::arg("config_json"));
  m.def("_resume", &resume, py::arg("dir"), py::arg("previous") = false, py::arg("progress") = "",
        py::arg("threads") = 0);
  m.def("_algorithms", [] { return python_registry().algorithm_names(); });
}

}  // namespace remarl_python
