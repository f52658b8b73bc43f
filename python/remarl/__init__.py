"""remarl from Python: the bundled batched environments, training runs and trained policies.

See docs/python.md. ``remarl.make("smax:3m", num_envs=64, seed=0)`` returns a batched env with the
gymnasium vector-env surface; ``remarl.parallel_env("smax:3m")`` one copy with PettingZoo's
ParallelEnv API; ``remarl.train(config)`` runs remarl-train in-process, ``remarl.train(config,
env=my_env)`` on an environment written in Python (``remarl.from_parallel_env`` batches PettingZoo-style ones).
"""

import numpy as np

from . import _remarl
from ._remarl import Error, env_names
from .parallel import ParallelVecEnv, from_parallel_env
from .spaces import Box, Discrete
from .training import Run, algorithms, load_policy, read_metrics, resume, train

__version__ = _remarl.__version__
__all__ = ["Error", "VecEnv", "ParallelEnv", "make", "parallel_env", "env_names", "Box", "Discrete", "train",
           "resume", "Run", "read_metrics", "algorithms", "load_policy", "from_parallel_env", "ParallelVecEnv"]


class VecEnv(_remarl.VecEnv):
    """``num_envs`` copies of one remarl environment, stepped together (gymnasium vector-env shape).

    ``obs, info = env.reset(seed=None)``;
    ``obs, reward, terminated, truncated, info = env.step(actions)``. Every array returned is a
    fresh copy (valid after later steps). See docs/python.md#environments for the shapes.
    """

    @property
    def single_observation_space(self):
        return Box(-np.inf, np.inf, (self.obs_dim,), np.float32)

    @property
    def single_action_space(self):
        if self.discrete:
            return Discrete(self.n_actions)
        return Box(-1.0, 1.0, (self.act_dim,), np.float32)

    @property
    def observation_space(self):
        return Box(-np.inf, np.inf, (self.num_envs, self.num_agents, self.obs_dim), np.float32)

    @property
    def action_space(self):
        if self.discrete:
            return Box(0, self.n_actions - 1, (self.num_envs, self.num_agents), np.int64)
        return Box(-1.0, 1.0, (self.num_envs, self.num_agents, self.act_dim), np.float32)

    def close(self):
        pass

    def __repr__(self):
        kind = f"n_actions={self.n_actions}" if self.discrete else f"act_dim={self.act_dim}"
        return (f"remarl.VecEnv({self.name!r}, num_envs={self.num_envs}, num_agents={self.num_agents}, "
                f"obs_dim={self.obs_dim}, state_dim={self.state_dim}, {kind})")


def make(name, num_envs=1, seed=0, threads=1):
    """``num_envs`` copies of environment ``name`` (``"smax:3m"``, ``"mujoco:HalfCheetah-2x3"``,
    ``"meetup"``; ``remarl.env_names()`` lists them), reset from ``seed``, stepped on ``threads``
    threads (results do not depend on it). Raises remarl.Error on an unknown name."""
    return VecEnv(name, num_envs, seed, threads)


class ParallelEnv:
    """One copy of a remarl environment with PettingZoo's ParallelEnv API (PettingZoo 1.24).

    Observations, rewards and flags are dicts keyed by agent name (``agent_0`` ...). Every
    agent stays in ``agents`` until the episode ends (SMAX's dead agents report
    ``infos[a]["active"] = False`` and only the no-op in ``infos[a]["action_mask"]``); when it
    ends ``agents`` becomes empty and ``reset`` starts the next episode.
    """

    metadata = {"render_modes": [], "is_parallelizable": True}
    render_mode = None

    def __init__(self, name, seed=0, threads=1):
        self._env = make(name, 1, seed, threads)
        self.metadata = dict(ParallelEnv.metadata, name=name)
        self.possible_agents = [f"agent_{i}" for i in range(self._env.num_agents)]
        self.agents = []
        self._obs_space = self._env.single_observation_space
        self._act_space = self._env.single_action_space
        self.state_space = Box(-np.inf, np.inf, (self._env.state_dim,), np.float32)
        self._state = None
        self._needs_reset = True

    @property
    def num_agents(self):
        return len(self.agents)

    @property
    def max_num_agents(self):
        return len(self.possible_agents)

    @property
    def unwrapped(self):
        return self

    def observation_space(self, agent):
        self._check_agent(agent)
        return self._obs_space

    def action_space(self, agent):
        self._check_agent(agent)
        return self._act_space

    def state(self):
        return self._state.copy()

    def reset(self, seed=None, options=None):
        obs, info = self._env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._needs_reset = False
        self._state = info["state"][0]
        return self._dicts(obs[0], info)

    def step(self, actions):
        if self._needs_reset:
            raise Error("remarl.ParallelEnv.step: the episode has ended (or reset was never called); call reset() first")
        missing = [a for a in self.possible_agents if a not in actions]
        if missing or len(actions) != len(self.possible_agents):
            extra = [a for a in actions if a not in self.possible_agents]
            raise Error(f"remarl.ParallelEnv.step: actions has keys {sorted(actions)}; expected one action for each of "
                        f"{self.possible_agents} (missing {missing}, unknown {extra})")
        if self._env.discrete:
            batch = np.empty((1, len(self.possible_agents)), dtype=np.int64)
            for i, a in enumerate(self.possible_agents):
                x = np.asarray(actions[a])
                if x.shape != () or x.dtype.kind not in "iu":
                    raise Error(f"remarl.ParallelEnv.step: actions[{a!r}] = {actions[a]!r} (shape {x.shape}, dtype "
                                f"{x.dtype}); expected one integer action")
                batch[0, i] = x
        else:
            batch = np.empty((1, len(self.possible_agents), self._env.act_dim), dtype=np.float32)
            for i, a in enumerate(self.possible_agents):
                x = np.asarray(actions[a])
                if x.shape != (self._env.act_dim,) or x.dtype.kind != "f":
                    raise Error(f"remarl.ParallelEnv.step: actions[{a!r}] has shape {x.shape} and dtype {x.dtype}; "
                                f"expected a float array of shape ({self._env.act_dim},)")
                batch[0, i] = x
        obs, reward, term, trunc, info = self._env.step(batch)
        done = bool(term[0] or trunc[0])
        # The episode's last step reports its final observation (the copy itself restarted).
        shown = info["final_obs"][0] if done else obs[0]
        self._state = info["final_state"][0] if done else info["state"][0]
        o, infos = self._dicts(shown, info)
        rewards = {a: float(reward[0]) for a in self.possible_agents}
        terminations = {a: bool(term[0]) for a in self.possible_agents}
        truncations = {a: bool(trunc[0]) for a in self.possible_agents}
        if "won" in info:
            for a in self.possible_agents:
                infos[a]["won"] = bool(info["won"][0])
        if done:
            self.agents = []
            self._needs_reset = True
        return o, rewards, terminations, truncations, infos

    def render(self):
        return None

    def close(self):
        pass

    def _dicts(self, obs, info):
        observations = {a: obs[i] for i, a in enumerate(self.possible_agents)}
        infos = {}
        for i, a in enumerate(self.possible_agents):
            d = {"active": bool(info["agent_active"][0, i])}
            if "avail_actions" in info:
                d["action_mask"] = info["avail_actions"][0, i].astype(np.int8)
            infos[a] = d
        return observations, infos

    def _check_agent(self, agent):
        if agent not in self.possible_agents:
            raise Error(f"remarl.ParallelEnv: unknown agent {agent!r}; expected one of {self.possible_agents}")


def parallel_env(name, seed=0, threads=1):
    """One copy of ``name`` as a PettingZoo-style ParallelEnv (see ParallelEnv)."""
    return ParallelEnv(name, seed, threads)
