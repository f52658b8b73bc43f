// python/src/py_env.hpp — an environment written in Python, seen by remarl's runners as a
// MultiAgentEnv (remarl.train(config, env=...); docs/python.md#your-own-environment).
// SPDX-License-Identifier: MIT
#ifndef REMARL_PYTHON_PY_ENV_HPP
#define REMARL_PYTHON_PY_ENV_HPP

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <atomic>
#include <ctime>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/types.hpp"
#include "vec_env.hpp"

namespace remarl_python {

/// Thrown out of a session when Python has a KeyboardInterrupt pending (restored as the Python
/// error set): the run stops, its last checkpoint stays in place.
struct Interrupted {};

/// The sizes of a Python env (its attributes num_envs, num_agents, obs_dim, state_dim, discrete,
/// n_actions or act_dim) and the name its runs are filed under ("python:NAME").
struct PyEnvSpec {
  std::string name;
  Index num_envs = 0, num_agents = 0, obs_dim = 0, state_dim = 0, n_actions = 0, act_dim = 0;
  bool discrete = true;

  /// "num_agents = 2, obs_dim = 5, state_dim = 8, n_actions = 3" (num_envs aside: evaluation may
  /// use an env with other copies).
  [[nodiscard]] std::string sizes() const {
    return "num_agents = " + std::to_string(num_agents) + ", obs_dim = " + std::to_string(obs_dim) +
           ", state_dim = " + std::to_string(state_dim) +
           (discrete ? ", n_actions = " + std::to_string(n_actions) : ", act_dim = " + std::to_string(act_dim));
  }
  /// Reads and checks the attributes of `env` (the GIL held). Errors name the attribute.
  static PyEnvSpec of(const py::handle& env, const std::string& name, const char* who) {
    PyEnvSpec s;
    s.name = name;
    const auto size = [&](const char* attr) -> Index {
      REMARL_CHECK(py::hasattr(env, attr), who, ": the env (", std::string(py::str(env.get_type().attr("__name__"))),
                   ") has no attribute '", attr, "'; expected the batched env surface of remarl.make (docs/python.md)");
      const py::object v = env.attr(attr);
      REMARL_CHECK(py::isinstance<py::int_>(v) && !py::isinstance<py::bool_>(v) && v.cast<long long>() >= 1 &&
                       v.cast<long long>() <= (1LL << 24),
                   who, ": env.", attr, " = ", std::string(py::repr(v)), "; expected an integer >= 1");
      return static_cast<Index>(v.cast<long long>());
    };
    s.num_envs = size("num_envs");
    s.num_agents = size("num_agents");
    s.obs_dim = size("obs_dim");
    s.state_dim = size("state_dim");
    REMARL_CHECK(py::hasattr(env, "discrete") && py::isinstance<py::bool_>(env.attr("discrete")), who,
                 ": env.discrete is missing or not a bool; expected True (integer actions, n_actions) or False "
                 "(float32 actions in [-1, 1], act_dim)");
    s.discrete = env.attr("discrete").cast<bool>();
    if (s.discrete) s.n_actions = size("n_actions");
    else s.act_dim = size("act_dim");
    return s;
  }
};

/// CPU time of the calling thread spent in the Python env's reset and step calls (taking the GIL,
/// the env's own work, the checks and copies), summed over every PyEnv of the process
/// (remarl._python_env_stats; benchmarks/python/env_step.py). CPU time, not wall time: on a shared
/// machine wall time also counts other processes' work.
struct PyEnvStats {
  std::atomic<std::int64_t> steps{0}, nanoseconds{0};
  static PyEnvStats& get() {
    static PyEnvStats s;
    return s;
  }
};

/// A batched env written in Python (any object with reset(seed=...) and step(actions) returning
/// remarl.make's arrays), as remarl's MultiAgentEnv: `num_envs` copies, discrete (`Actions` =
/// VectorI, with masks) or continuous (`Actions` = Matrix in [-1, 1]). Each reset or step is one
/// call into Python with the GIL taken for that call only; every array returned is checked
/// (dtype, shape, finite values) and copied into the matrices the runners read, and a failure
/// is a remarl::Error naming the field, the shape or dtype seen and the one expected. An
/// exception raised inside the env becomes a remarl::Error carrying its type and message (a
/// KeyboardInterrupt: Interrupted, the Python error kept set).
///
/// `env` is borrowed (its owner, remarl.train's caller, outlives the run). A null `env` is a
/// detached env of the given sizes: reset writes zeros and every action available, step fails
/// (remarl.load_policy rebuilds a run's learner without its Python env).
template <bool kDiscrete>
class PyEnv {
 public:
  using Actions = std::conditional_t<kDiscrete, remarl::VectorI, remarl::Matrix>;

  PyEnv(const PyEnvSpec& spec, PyObject* env) : spec_(spec), env_(env) {
    const Index E = spec.num_envs, C = E * spec.num_agents;
    obs_.setZero(spec.obs_dim, C);
    final_obs_.setZero(spec.obs_dim, C);
    state_.setZero(spec.state_dim, E);
    final_state_.setZero(spec.state_dim, E);
    rewards_.setZero(spec.num_agents, E);
    terminated_.setZero(E);
    truncated_.setZero(E);
    success_.setZero(E);
    active_.setOnes(C);
    if constexpr (kDiscrete) masks_.setOnes(spec.n_actions, C);
  }

  [[nodiscard]] Index num_envs() const noexcept { return spec_.num_envs; }
  [[nodiscard]] Index num_agents() const noexcept { return spec_.num_agents; }
  [[nodiscard]] Index obs_dim() const noexcept { return spec_.obs_dim; }
  [[nodiscard]] Index state_dim() const noexcept { return spec_.state_dim; }
  [[nodiscard]] Index n_actions() const noexcept
    requires kDiscrete
  {
    return spec_.n_actions;
  }
  [[nodiscard]] Index action_dim() const noexcept
    requires(!kDiscrete)
  {
    return spec_.act_dim;
  }
  [[nodiscard]] const remarl::FlagMatrix& action_masks() const noexcept
    requires kDiscrete
  {
    return masks_;
  }

  void reset(std::uint64_t seed) {
    terminated_.setZero();
    truncated_.setZero();
    success_.setZero();
    rewards_.setZero();
    if (env_ == nullptr) return;
    call([&] {
      const py::object r = method("reset")(py::arg("seed") = seed);
      const py::tuple t = result(r, 2, "reset()", "(obs, info)");
      read_obs(t[0], "reset() -> obs", obs_);
      read_info(t[1], "reset()", false);
    });
  }

  void step(const Actions& actions) {
    REMARL_CHECK(env_ != nullptr, "remarl: this session's environment came from Python and is not attached (a "
                 "policy loaded with remarl.load_policy acts with policy.act; train with remarl.train(config, env=...))");
    call([&] {
      const py::object r = method("step")(to_numpy(actions));
      const py::tuple t = result(r, 5, "step()", "(obs, reward, terminated, truncated, info)");
      read_obs(t[0], "step() -> obs", obs_);
      const Index E = spec_.num_envs;
      const py::array reward = checked(t[1], "step() -> reward", 'f', {E}, "(num_envs,)");
      const auto rw = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(reward);
      for (Index e = 0; e < E; ++e) {
        const float x = rw.data()[e];
        if (!std::isfinite(x)) [[unlikely]]
          remarl::detail::fail(who(), ": step() -> reward[", e, "] = ", x, "; expected finite rewards");
        rewards_.col(e).setConstant(x);
      }
      read_flags(t[2], "step() -> terminated", terminated_);
      read_flags(t[3], "step() -> truncated", truncated_);
      read_info(t[4], "step()", true);
    });
  }

  [[nodiscard]] const remarl::Matrix& observations() const noexcept { return obs_; }
  [[nodiscard]] const remarl::Matrix& state() const noexcept { return state_; }
  [[nodiscard]] const remarl::Matrix& rewards() const noexcept { return rewards_; }
  [[nodiscard]] const remarl::Flags& terminated() const noexcept { return terminated_; }
  [[nodiscard]] const remarl::Flags& truncated() const noexcept { return truncated_; }
  [[nodiscard]] const remarl::Flags& success() const noexcept { return success_; }
  [[nodiscard]] const remarl::Flags& agent_active() const noexcept { return active_; }
  [[nodiscard]] const remarl::Matrix& final_observations() const noexcept { return final_obs_; }
  [[nodiscard]] const remarl::Matrix& final_state() const noexcept { return final_state_; }

 private:
  [[nodiscard]] std::string who() const { return "remarl.train: the Python env '" + spec_.name + "'"; }

  /// Runs `fn` with the GIL held; Python exceptions become remarl::Error (KeyboardInterrupt:
  /// Interrupted). The time taken counts in PyEnvStats.
  static std::int64_t thread_ns() noexcept {
    timespec t{};
    ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
  }

  template <class Fn>
  void call(Fn&& fn) {
    const std::int64_t t0 = thread_ns();
    {
      py::gil_scoped_acquire gil;
      try {
        fn();
      } catch (py::error_already_set& e) {
        if (e.matches(PyExc_KeyboardInterrupt)) {
          e.restore();
          throw Interrupted{};
        }
        remarl::detail::fail(who(), " raised ", e.what(),
                             "; the run stops here and its last checkpoint stays in place (fix the env and "
                             "continue with remarl.resume(run_dir, env=...))");
      }
    }
    auto& st = PyEnvStats::get();
    st.steps.fetch_add(1, std::memory_order_relaxed);
    st.nanoseconds.fetch_add(thread_ns() - t0, std::memory_order_relaxed);
  }

  [[nodiscard]] py::object method(const char* name) const {
    const py::handle env(env_);
    REMARL_CHECK(py::hasattr(env, name), who(), " has no method ", name, "(); expected reset(seed=None) and step(actions)");
    return env.attr(name);
  }

  [[nodiscard]] py::tuple result(const py::object& r, std::size_t n, const char* call, const char* expected) const {
    REMARL_CHECK(py::isinstance<py::tuple>(r) && py::len(r) == n, who(), ": ", call, " returned ",
                 py::isinstance<py::tuple>(r) ? "a tuple of " + std::to_string(py::len(r)) + " items"
                                               : std::string("a ") + std::string(py::str(r.get_type().attr("__name__"))),
                 "; expected the tuple ", expected);
    return py::reinterpret_borrow<py::tuple>(r);
  }

  /// `x` as an array of dtype kind `kind` ('f': float32, 'b': bool) and shape `shape`, or an
  /// error naming `field` with the type, dtype or shape seen and the one expected.
  [[nodiscard]] py::array checked(const py::handle& x, const std::string& field, char kind,
                                  std::initializer_list<Index> shape, const char* dims) const {
    const char* dtype = kind == 'f' ? "float32" : "bool";
    const auto want = [&] {
      std::string w = "(";
      for (std::size_t d = 0; d < shape.size(); ++d) w += (d ? ", " : "") + std::to_string(shape.begin()[d]);
      return w + (shape.size() == 1 ? ",)" : ")");
    };
    REMARL_CHECK(py::isinstance<py::array>(x), who(), ": ", field, " is a ", std::string(py::str(x.get_type().attr("__name__"))),
                 "; expected a numpy ", dtype, " array of shape ", want(), " = ", dims);
    const auto a = py::reinterpret_borrow<py::array>(x);
    bool ok = a.ndim() == static_cast<py::ssize_t>(shape.size());
    for (std::size_t d = 0; ok && d < shape.size(); ++d) ok = a.shape(static_cast<py::ssize_t>(d)) == shape.begin()[d];
    REMARL_CHECK(ok, who(), ": ", field, " has shape ", shape_text(a), "; expected ", want(), " = ", dims);
    REMARL_CHECK(a.dtype().kind() == kind && (kind != 'f' || a.dtype().itemsize() == 4), who(), ": ", field,
                 " has dtype ", std::string(py::str(a.dtype())), "; expected ", dtype,
                 kind == 'f' ? " (e.g. x.astype(np.float32))" : "");
    return a;
  }

  /// Copies a checked float32 array into `out` (same element order; a view of a C-contiguous
  /// array is read in place) and checks it is finite (Eigen's vectorised allFinite; the slow
  /// search for the entry only on failure).
  void copy_finite(const py::array& a, const std::string& field, float* out, Index n, Index row) const {
    const auto f = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
    std::memcpy(out, f.data(), static_cast<std::size_t>(n) * sizeof(float));
    if (Eigen::Map<const Eigen::ArrayXf>(out, n).allFinite()) [[likely]]
      return;
    for (Index j = 0; j < n; ++j)
      if (!std::isfinite(out[j]))
        remarl::detail::fail(who(), ": ", field, " holds ", out[j], " at flat index ", j, " (copy ", j / row,
                             "); expected finite values");
  }

  void read_obs(const py::handle& x, const std::string& field, remarl::Matrix& out) const {
    const Index E = spec_.num_envs, N = spec_.num_agents, O = spec_.obs_dim;
    copy_finite(checked(x, field, 'f', {E, N, O}, "(num_envs, num_agents, obs_dim)"), field, out.data(), out.size(),
                N * O);
  }

  void read_flags(const py::handle& x, const std::string& field, remarl::Flags& out) const {
    const auto a = checked(x, field, 'b', {spec_.num_envs}, "(num_envs,)");
    const auto b = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(a);
    for (Index e = 0; e < spec_.num_envs; ++e) out[e] = b.data()[e] ? 1 : 0;
  }

  /// info: "state" (required), "avail_actions" (discrete; absent: every action available),
  /// "agent_active" (absent: every agent), after a step "final_obs" (required when a copy
  /// ended), "final_state" (absent: info["state"]) and "won" (absent: no copy won).
  void read_info(const py::handle& x, const char* call, bool after_step) {
    const std::string f = std::string(call) + " -> info";
    REMARL_CHECK(py::isinstance<py::dict>(x), who(), ": ", f, " is a ", std::string(py::str(x.get_type().attr("__name__"))),
                 "; expected a dict holding at least \"state\"");
    const auto info = py::reinterpret_borrow<py::dict>(x);
    const Index E = spec_.num_envs, N = spec_.num_agents;
    const auto get = [&](const char* key) -> py::handle {
      PyObject* v = PyDict_GetItemString(info.ptr(), key);  // borrowed
      return v;
    };
    const py::handle st = get("state");
    REMARL_CHECK(st, who(), ": ", f, " has no \"state\"; expected a float32 array of shape (", E, ", ",
                 spec_.state_dim, ") = (num_envs, state_dim)");
    copy_finite(checked(st, f + "[\"state\"]", 'f', {E, spec_.state_dim}, "(num_envs, state_dim)"), f + "[\"state\"]",
                state_.data(), state_.size(), spec_.state_dim);
    if (const py::handle aa = get("agent_active")) {
      const auto a = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(
          checked(aa, f + "[\"agent_active\"]", 'b', {E, N}, "(num_envs, num_agents)"));
      for (Index c = 0; c < E * N; ++c) active_[c] = a.data()[c] ? 1 : 0;
    }
    if constexpr (kDiscrete) {
      if (const py::handle av = get("avail_actions")) {
        const std::string g = f + "[\"avail_actions\"]";
        const auto a = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(
            checked(av, g, 'b', {E, N, spec_.n_actions}, "(num_envs, num_agents, n_actions)"));
        std::memcpy(masks_.data(), a.data(), static_cast<std::size_t>(masks_.size()));
        for (Index c = 0; c < E * N; ++c)
          REMARL_CHECK(masks_.col(c).any(), who(), ": ", g, "[", c / N, ", ", c % N,
                       "] has no available action; expected at least one (e.g. a no-op for a dead agent)");
      }
    }
    if (!after_step) return;
    bool any_done = false;
    for (Index e = 0; e < E; ++e) any_done = any_done || terminated_[e] || truncated_[e];
    if (const py::handle w = get("won")) {
      const auto a = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(
          checked(w, f + "[\"won\"]", 'b', {E}, "(num_envs,)"));
      for (Index e = 0; e < E; ++e) success_[e] = a.data()[e] ? 1 : 0;
    } else {
      success_.setZero();
    }
    if (!any_done) return;
    const py::handle fo = get("final_obs");
    REMARL_CHECK(fo, who(), ": ", f, " has no \"final_obs\" although a copy ended (terminated or truncated); "
                 "expected the ended copies' last observations, float32 of shape (", E, ", ", N, ", ", spec_.obs_dim, ")");
    read_obs(fo, f + "[\"final_obs\"]", final_obs_);
    if (const py::handle fs = get("final_state"))
      copy_finite(checked(fs, f + "[\"final_state\"]", 'f', {E, spec_.state_dim}, "(num_envs, state_dim)"),
                  f + "[\"final_state\"]", final_state_.data(), final_state_.size(), spec_.state_dim);
    else
      final_state_ = state_;
  }

  /// The actions as a fresh numpy array: int64 (num_envs, num_agents) or float32
  /// (num_envs, num_agents, act_dim).
  [[nodiscard]] py::array to_numpy(const Actions& a) const {
    const Index E = spec_.num_envs, N = spec_.num_agents;
    if constexpr (kDiscrete) {
      py::array_t<std::int64_t> out = new_array<std::int64_t>({E, N});
      std::int64_t* o = out.mutable_data();
      for (Index c = 0; c < E * N; ++c) o[c] = a[c];
      return out;
    } else {
      return copy_array<float>({E, N, spec_.act_dim}, a.data(), a.size());
    }
  }

  PyEnvSpec spec_;
  PyObject* env_ = nullptr;  // borrowed; null: detached
  remarl::Matrix obs_, final_obs_, state_, final_state_, rewards_;
  remarl::Flags terminated_, truncated_, success_, active_;
  remarl::FlagMatrix masks_;
};

static_assert(remarl::DiscreteMultiAgentEnv<PyEnv<true>>);
static_assert(remarl::ContinuousMultiAgentEnv<PyEnv<false>>);

}  // namespace remarl_python

#endif  // REMARL_PYTHON_PY_ENV_HPP
