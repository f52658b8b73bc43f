// python/src/train_bindings.cpp — remarl.train / remarl.resume: remarl-train's harness in-process
// (examples/train/harness.hpp and its plug-ins, compiled into the module; docs/python.md#training).
// SPDX-License-Identifier: MIT
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <mutex>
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
  void check_loaded(std::int64_t updates, std::int64_t env_steps) const override {
    inner_->check_loaded(updates, env_steps);
  }
  void record_episode(const fs::path& file, std::uint64_t seed) override { inner_->record_episode(file, seed); }
  void act_greedy(const remarl::Matrix& obs, const remarl::FlagMatrix& masks, remarl::VectorI& actions) override {
    inner_->act_greedy(obs, masks, actions);
  }
  void act_greedy(const remarl::Matrix& obs, remarl::Matrix& actions) override { inner_->act_greedy(obs, actions); }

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
      const bool started = previous || remarl_train::run_started(dirs[i]);
      remarl_train::run_one(jobs[i].first, reg, jobs[i].second, dirs[i], started, previous, nullptr);
    }
  });
  std::vector<std::string> out;
  for (const auto& d : dirs) out.push_back(d.string());
  return out;
}

/// A trained policy (remarl.load_policy): the run's session rebuilt from its config.json with
/// its latest checkpoint, acting greedily on batched numpy observations.
class Policy {
 public:
  explicit Policy(const std::string& dir) {
    const Registry& reg = python_registry();
    REMARL_CHECK(fs::exists(fs::path(dir) / "config.json"), "remarl.load_policy: '", dir,
                 "' is not a run directory (no config.json); expected e.g. runs/smax-3m/remappo/seed-0");
    remarl_train::Cli cli(remarl_train::kAbout);
    trained_ = std::make_unique<remarl_train::TrainedSession>(
        remarl_train::load_trained_session(dir, reg, cli, "remarl.load_policy:"));
    const auto probe = make_env(trained_->settings.get_string("env"), 1, 0, 1);
    env = probe->name;
    num_agents = probe->num_agents;
    obs_dim = probe->obs_dim;
    discrete = probe->discrete;
    n_actions = probe->n_actions;
    act_dim = probe->act_dim;
    algo = trained_->settings.get_string("algo");
  }

  py::array act(const py::object& obs_obj, const py::object& avail_obj, bool greedy) {
    constexpr const char* who = "remarl.Policy.act";
    REMARL_CHECK(greedy, who, ": greedy = False (sampled actions) is not available yet; expected greedy = True");
    const auto obs = read_float(obs_obj, who, "obs");
    REMARL_CHECK(obs.ndim() == 3 && obs.shape(1) == num_agents && obs.shape(2) == obs_dim && obs.shape(0) >= 1, who,
                 ": obs has shape ", shape_text(obs), ", expected (num_envs, ", num_agents, ", ", obs_dim,
                 ") for '", env, "'");
    const Index E = obs.shape(0), cols = E * num_agents;
    const Eigen::Map<const remarl::Matrix> o(obs.data(), obs_dim, cols);
    const Guard guard(*this);
    if (discrete) {
      remarl::FlagMatrix masks = remarl::FlagMatrix::Ones(n_actions, cols);
      if (!avail_obj.is_none()) {
        const py::array a = py::array::ensure(avail_obj);
        REMARL_CHECK(a && a.ndim() == 3 && a.shape(0) == E && a.shape(1) == num_agents && a.shape(2) == n_actions, who,
                     ": avail_actions has shape ", a ? shape_text(a) : std::string("?"), ", expected (", E, ", ",
                     num_agents, ", ", n_actions, ")");
        REMARL_CHECK(a.dtype().kind() == 'b', who, ": avail_actions has dtype ", std::string(py::str(a.dtype())),
                     ", expected bool");
        const auto b = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(a);
        std::memcpy(masks.data(), b.data(), static_cast<std::size_t>(masks.size()));
        for (Index c = 0; c < cols; ++c)
          REMARL_CHECK(masks.col(c).any(), who, ": avail_actions[", c / num_agents, ", ", c % num_agents,
                       "] has no available action; expected at least one");
      }
      remarl::VectorI actions(cols);
      {
        py::gil_scoped_release release;
        trained_->session->act_greedy(o, masks, actions);
      }
      py::array_t<std::int64_t> out = new_array<std::int64_t>({E, num_agents});
      for (Index c = 0; c < cols; ++c) out.mutable_data()[c] = actions[c];
      return out;
    }
    remarl::Matrix actions;
    {
      py::gil_scoped_release release;
      trained_->session->act_greedy(o, actions);
    }
    REMARL_CHECK(actions.rows() >= act_dim && actions.cols() == cols, who, ": the policy returned ", actions.rows(),
                 " x ", actions.cols(), " actions, expected ", act_dim, " x ", cols);
    py::array_t<float> out = new_array<float>({E, num_agents, act_dim});
    for (Index c = 0; c < cols; ++c)
      for (Index j = 0; j < act_dim; ++j) out.mutable_data()[c * act_dim + j] = actions(j, c);
    return out;
  }

  std::string env, algo;
  Index num_agents = 0, obs_dim = 0, n_actions = 0, act_dim = 0;
  bool discrete = true;

 private:
  struct Guard {
    explicit Guard(Policy& p) : lock(p.busy_, std::try_to_lock) {
      REMARL_CHECK(lock.owns_lock(), "remarl.Policy.act: called from two threads at once; use one policy per thread");
    }
    std::unique_lock<std::mutex> lock;
  };
  static py::array_t<float, py::array::c_style | py::array::forcecast> read_float(const py::object& x, const char* who,
                                                                                   const char* what) {
    const py::array a = py::array::ensure(x);
    REMARL_CHECK(a && a.dtype().kind() == 'f', who, ": ", what, " has dtype ",
                 a ? std::string(py::str(a.dtype())) : std::string(py::str(x.get_type().attr("__name__"))),
                 ", expected float32");
    auto f = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
    const float* v = f.data();
    for (py::ssize_t i = 0; i < f.size(); ++i)
      REMARL_CHECK(std::isfinite(v[i]), who, ": ", what, " holds a non-finite value at flat index ", i, " (", v[i],
                   "); expected finite observations");
    return f;
  }
  std::unique_ptr<remarl_train::TrainedSession> trained_;
  std::mutex busy_;
};

}  // namespace

void bind_train(py::module_& m) {
  py::class_<Policy>(m, "Policy", "A trained policy loaded from a run directory (remarl.load_policy)")
      .def(py::init<const std::string&>(), py::arg("run_dir"))
      .def("act", &Policy::act, py::arg("obs"), py::arg("avail_actions") = py::none(), py::arg("greedy") = true)
      .def_readonly("env", &Policy::env)
      .def_readonly("algo", &Policy::algo)
      .def_readonly("num_agents", &Policy::num_agents)
      .def_readonly("obs_dim", &Policy::obs_dim)
      .def_readonly("discrete", &Policy::discrete)
      .def_property_readonly("n_actions", [](const Policy& p) -> py::object {
        return p.discrete ? py::object(py::int_(p.n_actions)) : py::object(py::none());
      })
      .def_property_readonly("act_dim", [](const Policy& p) -> py::object {
        return p.discrete ? py::object(py::none()) : py::object(py::int_(p.act_dim));
      });
  m.def("_train", &train, py::arg("config_json"));
  m.def("_resume", &resume, py::arg("dir"), py::arg("previous") = false, py::arg("progress") = "",
        py::arg("threads") = 0);
  m.def("_algorithms", [] { return python_registry().algorithm_names(); });
}

}  // namespace remarl_python
