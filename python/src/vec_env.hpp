// python/src/vec_env.hpp — one batched remarl environment seen from Python as numpy arrays.
// SPDX-License-Identifier: MIT
#ifndef REMARL_PYTHON_VEC_ENV_HPP
#define REMARL_PYTHON_VEC_ENV_HPP

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <utility>

#include "remarl/concepts/multi_agent_env.hpp"
#include "remarl/core/error.hpp"
#include "remarl/core/parallel.hpp"
#include "remarl/core/rng.hpp"
#include "remarl/core/types.hpp"

namespace remarl_python {

namespace py = pybind11;
using remarl::Index;

/// What every bound environment offers Python (docs/python.md#environments): the gymnasium
/// vector-env surface. Arrays returned are fresh numpy arrays (one copy of the env's buffers per
/// call), never views: they stay valid and unchanged after later steps.
class VecEnvBase {
 public:
  virtual ~VecEnvBase() = default;
  [[nodiscard]] virtual py::tuple reset(const py::object& seed) = 0;
  [[nodiscard]] virtual py::tuple step(const py::object& actions) = 0;
  [[nodiscard]] virtual py::array_t<float> state() const = 0;
  Index num_envs = 0, num_agents = 0, obs_dim = 0, state_dim = 0, n_actions = 0, act_dim = 0;
  bool discrete = true;
  std::string name;
};

/// `seed` from Python: None or an integer in [0, 2^64). Errors name the argument.
inline std::uint64_t seed_value(const py::object& seed, const char* who) {
  if (!py::isinstance<py::int_>(seed) || py::isinstance<py::bool_>(seed))
    remarl::detail::fail(who, ": seed = ", std::string(py::repr(seed)), " is invalid; expected None or an integer in [0, 2**64)");
  const py::int_ i = seed;
  if (i < py::int_(0) || i >= py::int_(py::module_::import("builtins").attr("pow")(2, 64)))
    remarl::detail::fail(who, ": seed = ", std::string(py::repr(seed)), " is out of range; expected an integer in [0, 2**64)");
  return i.cast<std::uint64_t>();
}

/// numpy.asarray(obj), or null (the Python error cleared) when numpy cannot convert it.
inline PyObject* as_array_or_null(const py::object& obj) {
  PyObject* r = py::detail::npy_api::get().PyArray_FromAny_(obj.ptr(), nullptr, 0, 0, 0, nullptr);
  if (r == nullptr) PyErr_Clear();
  return r;
}

/// "(64, 3)" for the shape of `a`.
inline std::string shape_text(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) s += (d ? ", " : "") + std::to_string(a.shape(d));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

/// A new C-contiguous numpy array of `shape` (uninitialised), made by numpy's C API directly:
/// a quarter of py::array_t's constructor cost, which matters at ten arrays per step.
template <class T>
py::array_t<T> new_array(std::initializer_list<py::ssize_t> shape) {
  auto& api = py::detail::npy_api::get();
  static PyObject* const descr = py::dtype::of<T>().release().ptr();  // one reference kept for the process
  Py_INCREF(descr);  // PyArray_NewFromDescr steals one
  PyObject* a = api.PyArray_NewFromDescr_(api.PyArray_Type_, descr, static_cast<int>(shape.size()),
                                          const_cast<py::ssize_t*>(shape.begin()), nullptr, nullptr, 0, nullptr);
  if (a == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::array_t<T>>(a);
}

/// A numpy array of `shape` holding a copy of `n` values at `src`.
template <class T, class Src>
py::array_t<T> copy_array(std::initializer_list<py::ssize_t> shape, const Src* src, Index n) {
  py::array_t<T> out = new_array<T>(shape);
  static_assert(sizeof(T) == sizeof(Src));
  std::memcpy(out.mutable_data(), src, static_cast<std::size_t>(n) * sizeof(T));
  return out;
}

/// The info dict's keys, made once (interned Python strings; kept for the process).
struct InfoKeys {
  PyObject *state, *avail_actions, *agent_active, *final_obs, *final_state, *won;
  static const InfoKeys& get() {
    static const InfoKeys k{PyUnicode_InternFromString("state"),     PyUnicode_InternFromString("avail_actions"),
                            PyUnicode_InternFromString("agent_active"), PyUnicode_InternFromString("final_obs"),
                            PyUnicode_InternFromString("final_state"), PyUnicode_InternFromString("won")};
    return k;
  }
};

/// info[key] = value (steals nothing).
inline void set_item(py::dict& d, PyObject* key, const py::handle& value) {
  if (PyDict_SetItem(d.ptr(), key, value.ptr()) != 0) throw py::error_already_set();
}

/// Env of any family satisfying remarl's MultiAgentEnv concept (SMAX, MuJoCo, Meet-up): reads
/// numpy actions (checked), steps the batch with the GIL released, returns numpy copies.
/// `kWon`: the family's success flag is a win (SMAX) and goes to info["won"].
template <class Env, bool kWon>
class VecEnv final : public VecEnvBase {
  static constexpr bool kDiscrete = remarl::DiscreteMultiAgentEnv<Env>;

 public:
  VecEnv(std::unique_ptr<Env> env, std::unique_ptr<remarl::ThreadPool> pool, std::string spec, std::uint64_t seed)
      : pool_(std::move(pool)), env_(std::move(env)), seed_(seed) {
    num_envs = env_->num_envs();
    num_agents = env_->num_agents();
    obs_dim = env_->obs_dim();
    state_dim = env_->state_dim();
    discrete = kDiscrete;
    if constexpr (kDiscrete) {
      n_actions = env_->n_actions();
      actions_.resize(num_envs * num_agents);
    } else {
      act_dim = env_->action_dim();
      actions_.resize(act_dim, num_envs * num_agents);
    }
    name = std::move(spec);
  }

  py::tuple reset(const py::object& seed) override {
    const Guard guard(*this);
    // None: the next seed of the stream started by make()'s seed (reproducible, never repeating).
    const std::uint64_t s = seed.is_none() ? remarl::Rng::stream(seed_, ++resets_)() : seed_value(seed, "remarl.VecEnv.reset");
    {
      py::gil_scoped_release release;
      env_->reset(s);
    }
    py::dict info;
    common_info(info);
    return py::make_tuple(observations(env_->observations()), info);
  }

  py::tuple step(const py::object& actions) override {
    const Guard guard(*this);
    read_actions(actions);
    {
      py::gil_scoped_release release;
      env_->step(actions_);
    }
    const Index E = num_envs, N = num_agents;
    // The shared team reward (row 0: every agent of a copy receives the same).
    const InfoKeys& keys = InfoKeys::get();
    py::array_t<float> reward = new_array<float>({E});
    float* r = reward.mutable_data();
    const remarl::Matrix& rw = env_->rewards();
    for (Index e = 0; e < E; ++e) r[e] = rw(0, e);
    auto terminated = copy_array<bool>({E}, env_->terminated().data(), E);
    auto truncated = copy_array<bool>({E}, env_->truncated().data(), E);
    py::dict info;
    common_info(info);
    // final_obs / final_state: a copy that just ended shows its last observation before the
    // automatic reset; the other rows equal obs / info["state"].
    py::array_t<float> final_obs = new_array<float>({E, N, obs_dim});
    py::array_t<float> final_state = new_array<float>({E, state_dim});
    const remarl::Flags& term = env_->terminated();
    const remarl::Flags& trunc = env_->truncated();
    const std::size_t ob = static_cast<std::size_t>(N * obs_dim), sb = static_cast<std::size_t>(state_dim);
    for (Index e = 0; e < E; ++e) {
      const bool done = term[e] || trunc[e];
      const remarl::Matrix& o = done ? env_->final_observations() : env_->observations();
      const remarl::Matrix& s = done ? env_->final_state() : env_->state();
      std::memcpy(final_obs.mutable_data() + e * ob, o.data() + e * ob, ob * sizeof(float));
      std::memcpy(final_state.mutable_data() + e * sb, s.data() + e * sb, sb * sizeof(float));
    }
    set_item(info, keys.final_obs, final_obs);
    set_item(info, keys.final_state, final_state);
    if constexpr (kWon) {
      py::array_t<bool> won = new_array<bool>({E});
      bool* w = won.mutable_data();
      for (Index e = 0; e < E; ++e) w[e] = (term[e] || trunc[e]) && env_->success()[e];
      set_item(info, keys.won, won);
    }
    return py::make_tuple(observations(env_->observations()), reward, terminated, truncated, info);
  }

  [[nodiscard]] py::array_t<float> state() const override {
    return copy_array<float>({num_envs, state_dim}, env_->state().data(), num_envs * state_dim);
  }

  [[nodiscard]] Env& env() noexcept { return *env_; }

 private:
  /// One call at a time per env (a second Python thread gets an error, not a data race).
  struct Guard {
    explicit Guard(VecEnv& v) : lock(v.busy_, std::try_to_lock) {
      REMARL_CHECK(lock.owns_lock(), "remarl.VecEnv: '", v.name,
                   "' is already being stepped or reset by another thread; use one env per thread");
    }
    std::unique_lock<std::mutex> lock;
  };

  [[nodiscard]] py::array_t<float> observations(const remarl::Matrix& o) const {
    return copy_array<float>({num_envs, num_agents, obs_dim}, o.data(), o.size());
  }

  void common_info(py::dict& info) const {
    const InfoKeys& keys = InfoKeys::get();
    set_item(info, keys.state, copy_array<float>({num_envs, state_dim}, env_->state().data(), num_envs * state_dim));
    if constexpr (kDiscrete)
      set_item(info, keys.avail_actions,
               copy_array<bool>({num_envs, num_agents, n_actions}, env_->action_masks().data(),
                                num_envs * num_agents * n_actions));
    set_item(info, keys.agent_active,
             copy_array<bool>({num_envs, num_agents}, env_->agent_active().data(), num_envs * num_agents));
  }

  /// Checks `actions` (shape, dtype, range, availability or finiteness) and copies it into
  /// actions_. Errors name the entry, its value and what was expected.
  void read_actions(const py::object& obj) {
    constexpr const char* who = "remarl.VecEnv.step";
    // Array-likes (lists) are converted once; numpy arrays are read where they are.
    const py::array a = py::isinstance<py::array>(obj) ? py::reinterpret_borrow<py::array>(obj)
                                                        : py::reinterpret_steal<py::array>(as_array_or_null(obj));
    REMARL_CHECK(a, who, ": actions is a ", std::string(py::str(obj.get_type().attr("__name__"))),
                 " that numpy cannot convert, expected a numpy array of shape ", expected_shape());
    const char kind = a.dtype().kind();
    const Index E = num_envs, N = num_agents;
    if constexpr (kDiscrete) {
      REMARL_CHECK(a.ndim() == 2 && a.shape(0) == E && a.shape(1) == N, who, ": actions has shape ", shape_text(a),
                   ", expected ", expected_shape(), " (num_envs, num_agents)");
      REMARL_CHECK(kind == 'i' || kind == 'u', who, ": actions has dtype ", std::string(py::str(a.dtype())),
                   ", expected an integer dtype (e.g. int64 or int32) for the discrete actions of '", name, "'");
      const auto ints = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
      const std::int64_t* v = ints.data();
      const remarl::FlagMatrix& mask = env_->action_masks();
      for (Index c = 0; c < E * N; ++c) {
        const std::int64_t x = v[c];
        if (x < 0 || x >= n_actions) [[unlikely]]
          remarl::detail::fail(who, ": actions[", c / N, ", ", c % N, "] = ", x, " is out of range; expected 0..",
                               n_actions - 1, " (n_actions = ", n_actions, ")");
        if (!mask(x, c)) [[unlikely]] {
          std::string avail;
          for (Index k = 0; k < n_actions; ++k)
            if (mask(k, c)) avail += (avail.empty() ? "" : ", ") + std::to_string(k);
          remarl::detail::fail(who, ": actions[", c / N, ", ", c % N, "] = ", x,
                               " is not available (info[\"avail_actions\"][", c / N, ", ", c % N, ", ", x,
                               "] is False); available: ", avail);
        }
        actions_[c] = static_cast<int>(x);
      }
    } else {
      REMARL_CHECK(a.ndim() == 3 && a.shape(0) == E && a.shape(1) == N && a.shape(2) == act_dim, who,
                   ": actions has shape ", shape_text(a), ", expected ", expected_shape(),
                   " (num_envs, num_agents, act_dim)");
      REMARL_CHECK(kind == 'f', who, ": actions has dtype ", std::string(py::str(a.dtype())),
                   ", expected float32 (or float64) for the continuous actions of '", name, "'");
      const auto fl = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
      const float* v = fl.data();
      const Index n = E * N * act_dim;
      for (Index j = 0; j < n; ++j)
        if (!std::isfinite(v[j])) [[unlikely]]
          remarl::detail::fail(who, ": actions[", j / (N * act_dim), ", ", j / act_dim % N, ", ", j % act_dim,
                               "] = ", v[j], " is not finite; expected values in [-1, 1] (larger ones are clamped)");
      std::memcpy(actions_.data(), v, static_cast<std::size_t>(n) * sizeof(float));
    }
  }

  [[nodiscard]] std::string expected_shape() const {
    if constexpr (kDiscrete) return "(" + std::to_string(num_envs) + ", " + std::to_string(num_agents) + ")";
    else
      return "(" + std::to_string(num_envs) + ", " + std::to_string(num_agents) + ", " + std::to_string(act_dim) + ")";
  }

  std::unique_ptr<remarl::ThreadPool> pool_;  // before env_: outlives it
  std::unique_ptr<Env> env_;
  typename Env::Actions actions_;
  std::uint64_t seed_ = 0, resets_ = 0;
  std::mutex busy_;
};

/// A thread pool for `threads` > 1 (null: the calling thread steps every copy).
inline std::unique_ptr<remarl::ThreadPool> make_pool(int threads) {
  REMARL_CHECK(threads >= 1 && threads <= 256, "remarl.make: threads = ", threads, " is invalid; expected 1..256");
  return threads > 1 ? std::make_unique<remarl::ThreadPool>(threads) : nullptr;
}

}  // namespace remarl_python

#endif  // REMARL_PYTHON_VEC_ENV_HPP
