// python/src/train_bindings.cpp — remarl.train / remarl.resume: remarl-train's harness in-process
// (examples/train/harness.hpp and its plug-ins, compiled into the module; docs/python.md#training).
// SPDX-License-Identifier: MIT
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <csignal>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <memory>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "py_env_family.hpp"
#include "remarl/train/stop_request.hpp"
#include "train/harness.hpp"
#include "train/sampled_actions.hpp"

namespace remarl_python {

namespace {

namespace fs = std::filesystem;
using remarl_train::Registry;
using remarl_train::Settings;

/// The KeyboardInterrupt (or other error) a signal handler raised during a run, kept until the
/// run has written its checkpoint and returned (accessed with the GIL held).
struct PendingError {
  PyObject *type = nullptr, *value = nullptr, *traceback = nullptr;
  [[nodiscard]] bool set() const noexcept { return type != nullptr; }
  static PendingError& get() {
    static PendingError e;
    return e;
  }
};

/// A session that asks Python for pending signals after each update (with the GIL taken for
/// that moment only) and forwards everything else to the harness's own session. A Ctrl-C
/// becomes remarl::request_stop(SIGINT): the Experiment writes a checkpoint at this update
/// boundary and returns, and the KeyboardInterrupt is raised once the run has stopped.
class InterruptibleSession final : public remarl::TrainingSession {
 public:
  explicit InterruptibleSession(std::unique_ptr<remarl::TrainingSession> inner) : inner_(std::move(inner)) {}
  [[nodiscard]] remarl::TrainingSession& inner() noexcept { return *inner_; }
  [[nodiscard]] int recursion_levels() const override { return inner_->recursion_levels(); }
  [[nodiscard]] std::vector<remarl::MetricSpec> metrics() const override { return inner_->metrics(); }
  remarl::UpdateReport update() override {
    remarl::UpdateReport u = inner_->update();
    py::gil_scoped_acquire gil;
    if (PyErr_CheckSignals() != 0) {
      PendingError& p = PendingError::get();
      if (!p.set()) PyErr_Fetch(&p.type, &p.value, &p.traceback);
      PyErr_Clear();
      remarl::request_stop(SIGINT);
    }
    return u;
  }
  remarl::EvalReport evaluate(std::int64_t episodes, std::uint64_t seed) override {
    return inner_->evaluate(episodes, seed);
  }
  void reseed(std::uint64_t seed) override { inner_->reseed(seed); }
  void save(remarl::CheckpointWriter& w, std::string_view prefix) const override { inner_->save(w, prefix); }
  [[nodiscard]] remarl::CheckpointGrowth checkpoint_growth() const override { return inner_->checkpoint_growth(); }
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
    Registry py_family;
    add_python_family(py_family);
    for (const auto& [p, f] : py_family.families()) r.add_family(f);
    for (const auto& [n, a] : py_family.algorithms()) r.add_algorithm(a);
    for (const auto& [n, a] : g.algorithms()) {
      const remarl_train::SessionFactory* factory = nullptr;
      try {
        factory = &py_family.factory(n, "python");
      } catch (const remarl::Error&) {
        continue;
      }
      r.add_factory(n, "python", [inner = *factory](const remarl_train::SessionRequest& req) {
        return std::unique_ptr<remarl::TrainingSession>(new InterruptibleSession(inner(req)));
      });
    }
    return r;
  }();
  return reg;
}

/// Runs `fn` with the GIL released. A Ctrl-C between two updates (a stop request: the run wrote
/// its checkpoint) or inside a Python env's step (Interrupted: the last checkpoint stays) is
/// re-raised as the KeyboardInterrupt.
template <class Fn>
void run_released(Fn&& fn) {
  remarl::clear_stop_request();
  bool interrupted = false;
  {
    py::gil_scoped_release release;
    try {
      fn();
    } catch (const Interrupted&) {
      interrupted = true;
    } catch (...) {
      remarl::clear_stop_request();
      throw;
    }
  }
  remarl::clear_stop_request();
  PendingError& p = PendingError::get();
  if (p.set()) {
    PyErr_Restore(p.type, p.value, p.traceback);
    p = PendingError{};
    throw py::error_already_set();
  }
  if (interrupted) throw py::error_already_set();
}

/// Where a run on a Python env records that env: `python_env.json` beside config.json (its
/// class and sizes), checked when the run is resumed.
fs::path python_env_file(const fs::path& dir) { return dir / "python_env.json"; }

nlohmann::json python_env_record(const PyEnvSpec& s, const std::string& cls) {
  nlohmann::json j{{"name", s.name},           {"class", cls},           {"num_envs", s.num_envs},
                   {"num_agents", s.num_agents}, {"obs_dim", s.obs_dim}, {"state_dim", s.state_dim},
                   {"discrete", s.discrete}};
  if (s.discrete) j["n_actions"] = s.n_actions;
  else j["act_dim"] = s.act_dim;
  return j;
}

/// "module.QualName" of an object's type.
std::string class_name(const py::handle& obj) {
  const py::handle t = obj.get_type();
  return std::string(py::str(t.attr("__module__"))) + "." + std::string(py::str(t.attr("__qualname__")));
}

/// The recorded env of a run on a Python env (python_env.json), checked as untrusted input.
PyEnvSpec read_python_env(const fs::path& dir, std::string* cls, const char* who) {
  const fs::path f = python_env_file(dir);
  std::ifstream in(f);
  REMARL_CHECK(in.good(), who, ": '", dir.string(), "' trained on a Python env but has no '", f.string(),
               "'; expected the file remarl.train wrote there");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    remarl::detail::fail(who, ": '", f.string(), "' is not valid JSON: ", e.what());
  }
  PyEnvSpec s;
  try {
    s.name = j.at("name").get<std::string>();
    if (cls != nullptr) *cls = j.at("class").get<std::string>();
    s.discrete = j.at("discrete").get<bool>();
    const auto size = [&](const char* key) {
      const auto v = j.at(key).get<std::int64_t>();
      REMARL_CHECK(v >= 1 && v <= (1 << 24), who, ": '", f.string(), "' has ", key, " = ", v, "; expected >= 1");
      return static_cast<Index>(v);
    };
    s.num_envs = size("num_envs");
    s.num_agents = size("num_agents");
    s.obs_dim = size("obs_dim");
    s.state_dim = size("state_dim");
    if (s.discrete) s.n_actions = size("n_actions");
    else s.act_dim = size("act_dim");
  } catch (const nlohmann::json::exception& e) {
    remarl::detail::fail(who, ": '", f.string(), "' lacks a field or has one of the wrong type (", e.what(),
                         "); expected name, class, num_envs, num_agents, obs_dim, state_dim, discrete and n_actions or act_dim");
  }
  return s;
}

/// The training and evaluation envs of a run on a Python env, their sizes checked against each
/// other (the GIL held; the objects stay owned by the caller).
PyEnvSource python_source(const std::string& name, const py::object& env, const py::object& eval_env, const char* who) {
  PyEnvSource src;
  src.train = PyEnvSpec::of(env, name, who);
  src.eval = PyEnvSpec::of(eval_env, name, who);
  REMARL_CHECK(src.eval.sizes() == src.train.sizes() && src.eval.discrete == src.train.discrete, who,
               ": eval_env has ", src.eval.sizes(), " but env has ", src.train.sizes(),
               "; expected the same sizes (num_envs may differ)");
  src.train_env = env.ptr();
  src.eval_env = eval_env.ptr();
  return src;
}

/// `remarl.train(config)`: `config_json` holds remarl-train's settings (the keys of its JSON
/// configs). Checks every seed's run directory first, as the CLI does; returns the run directories.
std::vector<std::string> train(const std::string& config_json, const py::object& env, const py::object& eval_env,
                               const std::string& env_name) {
  const Registry& reg = python_registry();
  // An env written in Python: its objects for the factories, its record for the run directories.
  std::optional<PyEnvSource> src;
  if (!env.is_none()) src = python_source(env_name, env, eval_env, "remarl.train");
  const PyEnvScope scope(src ? &*src : nullptr);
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
    const fs::path dir = remarl_train::run_directory(s, reg, seed);
    remarl_train::create_run_directory(dir);
    if (src) std::ofstream(python_env_file(dir)) << python_env_record(src->train, class_name(env)).dump(2) << "\n";
    remarl_train::write_run_config(s, reg, seed, dir);
  }
  run_released([&] {
    for (auto seed : seeds)
      if (remarl_train::run_one(s, reg, seed, remarl_train::run_directory(s, reg, seed), false, false, nullptr,
                                false) != 0)
        break;  // stopped (Ctrl-C): the later seeds keep their config.json and start on resume
  });
  return dirs;
}

/// `remarl.resume(dir)`: remarl-train --resume DIR (a run directory or a parent of several).
std::vector<std::string> resume(const std::string& dir, bool previous, const std::string& progress,
                                std::int64_t threads, const py::object& env, const py::object& eval_env) {
  constexpr const char* who = "remarl.resume";
  const Registry& reg = python_registry();
  remarl_train::Cli cli(remarl_train::kAbout);  // no flags: the runs' config.json decide
  std::vector<std::pair<Settings, std::uint64_t>> jobs;
  std::vector<fs::path> dirs = remarl_train::find_run_dirs(dir);
  // Runs on a Python env: the env passed again must be the one recorded (class and sizes).
  std::optional<PyEnvSource> src;
  for (const auto& d : dirs) {
    if (!fs::exists(python_env_file(d))) {
      REMARL_CHECK(env.is_none(), who, ": '", d.string(), "' did not train on a Python env (no python_env.json); "
                   "expected env=None");
      continue;
    }
    std::string cls;
    const PyEnvSpec rec = read_python_env(d, &cls, who);
    REMARL_CHECK(!env.is_none(), who, ": '", d.string(), "' trained on the Python env '", rec.name, "' (", cls, ", ",
                 rec.sizes(), ", num_envs = ", rec.num_envs, "); pass it again: remarl.resume(run_dir, env=...)");
    if (!src) src = python_source(rec.name, env, eval_env, who);
    REMARL_CHECK(src->train.name == rec.name, who, ": '", d.string(), "' trained on the Python env '", rec.name,
                 "' but this resume trains on '", src->train.name, "'; expected one env per resume call");
    const std::string now = class_name(env);
    REMARL_CHECK(now == cls && src->train.sizes() == rec.sizes() && src->train.discrete == rec.discrete &&
                     src->train.num_envs == rec.num_envs,
                 who, ": '", d.string(), "' trained on ", cls, " (", rec.sizes(), ", num_envs = ", rec.num_envs,
                 ") but env is ", now, " (", src->train.sizes(), ", num_envs = ", src->train.num_envs,
                 "); expected the same env to continue the run");
  }
  const PyEnvScope scope(src ? &*src : nullptr);
  for (const auto& d : dirs) {
    auto job = remarl_train::load_run_settings(d, reg, cli);
    if (!progress.empty()) job.first.set_text("progress", progress, "remarl.resume:");
    if (threads > 0) job.first.set_text("threads", std::to_string(threads), "remarl.resume:");
    jobs.push_back(std::move(job));
  }
  run_released([&] {
    for (std::size_t i = 0; i < jobs.size(); ++i) {
      const bool started = previous || remarl_train::run_started(dirs[i]);
      if (remarl_train::run_one(jobs[i].first, reg, jobs[i].second, dirs[i], started, previous, nullptr) != 0)
        break;  // stopped (Ctrl-C)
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
  Policy(const std::string& dir, std::uint64_t seed) : rng_(seed) {
    const Registry& reg = python_registry();
    REMARL_CHECK(fs::exists(fs::path(dir) / "config.json"), "remarl.load_policy: '", dir,
                 "' is not a run directory (no config.json); expected e.g. runs/smax-3m/remappo/seed-0");
    remarl_train::Cli cli(remarl_train::kAbout);
    // A run on a Python env: its learner is rebuilt on a detached env of the recorded sizes.
    std::optional<PyEnvSource> src;
    if (fs::exists(python_env_file(dir))) {
      src.emplace();
      src->train = src->eval = read_python_env(dir, nullptr, "remarl.load_policy");
    }
    {
      const PyEnvScope scope(src ? &*src : nullptr);
      trained_ = std::make_unique<remarl_train::TrainedSession>(
          remarl_train::load_trained_session(dir, reg, cli, "remarl.load_policy:"));
    }
    algo = trained_->settings.get_string("algo");
    env = trained_->settings.get_string("env");
    if (src) {
      num_agents = src->train.num_agents;
      obs_dim = src->train.obs_dim;
      discrete = src->train.discrete;
      n_actions = src->train.n_actions;
      act_dim = src->train.act_dim;
      return;
    }
    const auto probe = make_env(env, 1, 0, 1);
    num_agents = probe->num_agents;
    obs_dim = probe->obs_dim;
    discrete = probe->discrete;
    n_actions = probe->n_actions;
    act_dim = probe->act_dim;
  }

  py::array act(const py::object& obs_obj, const py::object& avail_obj, bool greedy) {
    constexpr const char* who = "remarl.Policy.act";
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
      remarl_train::SampledActions* sampler = nullptr;
      if (!greedy) {
        auto* wrapped = dynamic_cast<InterruptibleSession*>(trained_->session.get());
        sampler = dynamic_cast<remarl_train::SampledActions*>(wrapped != nullptr ? &wrapped->inner()
                                                                                  : trained_->session.get());
        REMARL_CHECK(sampler != nullptr, who, ": greedy = False (sampled actions) is available for the PPO family "
                     "(mappo, remappo, ippo, happo, pola), not for '", algo, "'; expected greedy = True");
      }
      {
        py::gil_scoped_release release;
        if (sampler != nullptr) sampler->act_sampled(o, masks, rng_, actions);
        else trained_->session->act_greedy(o, masks, actions);
      }
      py::array_t<std::int64_t> out = new_array<std::int64_t>({E, num_agents});
      for (Index c = 0; c < cols; ++c) out.mutable_data()[c] = actions[c];
      return out;
    }
    REMARL_CHECK(greedy, who, ": greedy = False (sampled actions) is available for discrete actions (the PPO "
                 "family), not for the continuous actions of '", algo, "'; expected greedy = True");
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
  remarl::Rng rng_;  // greedy = False: the draws (load_policy's seed)
  std::mutex busy_;
};

}  // namespace

void bind_train(py::module_& m) {
  py::class_<Policy>(m, "Policy", "A trained policy loaded from a run directory (remarl.load_policy)")
      .def(py::init<const std::string&, std::uint64_t>(), py::arg("run_dir"), py::arg("seed") = 0)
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
  m.def("_train", &train, py::arg("config_json"), py::arg("env") = py::none(), py::arg("eval_env") = py::none(),
        py::arg("env_name") = "");
  m.def("_resume", &resume, py::arg("dir"), py::arg("previous") = false, py::arg("progress") = "",
        py::arg("threads") = 0, py::arg("env") = py::none(), py::arg("eval_env") = py::none());
  m.def("_python_env_stats", [] {
    const PyEnvStats& st = PyEnvStats::get();
    return py::make_tuple(st.steps.load(), static_cast<double>(st.nanoseconds.load()) * 1e-9);
  }, "(calls, seconds) of every Python env's reset and step calls in this process so far");
  m.def("_algorithms", [] { return python_registry().algorithm_names(); });
}

}  // namespace remarl_python
