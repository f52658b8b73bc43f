"""remarl.from_parallel_env: copies of a PettingZoo-ParallelEnv-shaped env as one batched env
(docs/python.md#your-own-environment)."""

import numpy as np

from . import _remarl


def _fail(msg):
    raise _remarl.Error("remarl.from_parallel_env: " + msg)


class ParallelVecEnv:
    """``num_envs`` copies made by ``make_env()``, each with PettingZoo's ParallelEnv API
    (``possible_agents``, ``observation_space(agent)``, ``action_space(agent)``,
    ``reset(seed, options) -> (obs, infos)``, ``step(actions) -> (obs, rewards, terminations,
    truncations, infos)``, optionally ``state()``), stepped together with ``remarl.make``'s
    batched surface, so ``remarl.train(config, env=...)`` can train on them.

    - observations: each agent's flattened to float32; an agent absent from a step's dicts (it
      left the episode) shows zeros and ``info["agent_active"]`` False;
    - ``reward``: the mean of the agents' rewards (the team reward of a cooperative game);
    - ``reset(seed)``: copy e is reset with seed ``SeedSequence([seed, e]).generate_state(1)[0]``;
    - a copy ends when no agent is left or every agent is terminated or truncated
      (``terminated`` unless some agent was truncated and not all terminated); it is reset at
      once (seed None: its own random stream goes on) and ``info["final_obs"]``,
      ``info["final_state"]`` hold its last observation and state;
    - ``info["state"]``: ``state()`` if the env has it, else every agent's observation concatenated;
    - discrete actions (``action_space(a).n``): ``info["avail_actions"]`` from
      ``infos[a]["action_mask"]`` where given (else every action); continuous ones (``shape``,
      ``low``, ``high``): remarl's actions in [-1, 1] are mapped linearly onto [low, high];
    - ``info["won"]`` where the infos say ``"won"``.

    One Python call per copy and agent per step: convenient, not fast (remarl.make's bundled
    envs step in C++).
    """

    def __init__(self, make_env, num_envs, seed=None):
        if not callable(make_env):
            _fail(f"make_env is a {type(make_env).__name__}; expected a function returning a ParallelEnv")
        if not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1:
            _fail(f"num_envs = {num_envs!r}; expected an integer >= 1")
        self._make_env = make_env
        self._envs = [make_env() for _ in range(num_envs)]
        e0 = self._envs[0]
        agents = getattr(e0, "possible_agents", None)
        if not agents:
            _fail(f"the env ({type(e0).__name__}) has no possible_agents; expected a PettingZoo ParallelEnv")
        self.possible_agents = list(agents)
        self.num_envs = num_envs
        self.num_agents = len(self.possible_agents)
        shapes = {tuple(e0.observation_space(a).shape) for a in self.possible_agents}
        if len(shapes) != 1:
            _fail(f"the agents' observation spaces have shapes {sorted(shapes)}; expected one shape for every agent")
        self.obs_dim = int(np.prod(shapes.pop()))
        space = e0.action_space(self.possible_agents[0])
        self.discrete = hasattr(space, "n")
        if self.discrete:
            self.n_actions = int(space.n)
        else:
            shape = tuple(space.shape)
            if len(shape) != 1:
                _fail(f"action_space(agent).shape = {shape}; expected a 1-D Box or a Discrete space")
            self.act_dim = shape[0]
            self._low = np.asarray(space.low, dtype=np.float32).reshape(self.act_dim)
            self._high = np.asarray(space.high, dtype=np.float32).reshape(self.act_dim)
            if not (np.all(np.isfinite(self._low)) and np.all(np.isfinite(self._high))):
                _fail("action_space(agent) has infinite low or high; expected a bounded Box")
        self._has_state = callable(getattr(e0, "state", None))
        state_space = getattr(e0, "state_space", None)
        if self._has_state and state_space is not None:
            self.state_dim = int(np.prod(state_space.shape))
        elif self._has_state:
            e0.reset(seed=seed)
            self.state_dim = int(np.asarray(e0.state()).size)
        else:
            self.state_dim = self.num_agents * self.obs_dim
        meta = getattr(e0, "metadata", None)
        self.name = (meta.get("name") if isinstance(meta, dict) else None) or type(e0).__name__
        E, N = num_envs, self.num_agents
        self._obs = np.zeros((E, N, self.obs_dim), np.float32)
        self._state = np.zeros((E, self.state_dim), np.float32)
        self._active = np.ones((E, N), bool)
        if self.discrete:
            self._avail = np.ones((E, N, self.n_actions), bool)

    def __deepcopy__(self, memo):
        # Fresh copies from the same factory (remarl.train's evaluation env).
        return ParallelVecEnv(self._make_env, self.num_envs)

    def reset(self, seed=None):
        for e, env in enumerate(self._envs):
            s = None if seed is None else int(np.random.SeedSequence([int(seed), e]).generate_state(1)[0])
            obs, infos = env.reset(seed=s)
            self._write(e, env, obs, infos)
        return self._obs.copy(), self._info()

    def step(self, actions):
        actions = np.asarray(actions)
        E, N = self.num_envs, self.num_agents
        want = (E, N) if self.discrete else (E, N, self.act_dim)
        if actions.shape != want:
            _fail(f"step: actions has shape {actions.shape}; expected {want}")
        reward = np.zeros(E, np.float32)
        terminated = np.zeros(E, bool)
        truncated = np.zeros(E, bool)
        final_obs = self._obs.copy()
        final_state = self._state.copy()
        won = np.zeros(E, bool)
        for e, env in enumerate(self._envs):
            live = list(getattr(env, "agents", self.possible_agents))
            act = {}
            for i, a in enumerate(self.possible_agents):
                if a in live:
                    if self.discrete:
                        act[a] = int(actions[e, i])
                    else:
                        x = np.clip(actions[e, i].astype(np.float32), -1.0, 1.0)
                        act[a] = self._low + (x + 1.0) * 0.5 * (self._high - self._low)
            obs, rewards, terms, truncs, infos = env.step(act)
            reward[e] = np.mean([float(r) for r in rewards.values()]) if rewards else 0.0
            self._write(e, env, obs, infos)
            left = list(getattr(env, "agents", []))
            done = not left or all(bool(terms.get(a, False)) or bool(truncs.get(a, False)) for a in left)
            won[e] = any(bool(d.get("won", False)) for d in infos.values() if isinstance(d, dict))
            if done:
                trunc = any(bool(v) for v in truncs.values()) and not all(bool(v) for v in terms.values())
                truncated[e], terminated[e] = trunc, not trunc
                final_obs[e], final_state[e] = self._obs[e], self._state[e]
                obs, infos = env.reset(seed=None)
                self._write(e, env, obs, infos)
        info = self._info()
        info["final_obs"] = final_obs
        info["final_state"] = final_state
        info["won"] = won & (terminated | truncated)
        return self._obs.copy(), reward, terminated, truncated, info

    def close(self):
        for env in self._envs:
            if callable(getattr(env, "close", None)):
                env.close()

    def _write(self, e, env, obs, infos):
        for i, a in enumerate(self.possible_agents):
            present = a in obs
            self._active[e, i] = present
            self._obs[e, i] = np.asarray(obs[a], dtype=np.float32).reshape(self.obs_dim) if present else 0.0
            if self.discrete:
                mask = infos.get(a, {}).get("action_mask") if isinstance(infos.get(a), dict) else None
                self._avail[e, i] = True if mask is None or not present else np.asarray(mask).astype(bool)
        if self._has_state:
            self._state[e] = np.asarray(env.state(), dtype=np.float32).reshape(self.state_dim)
        else:
            self._state[e] = self._obs[e].reshape(-1)

    def _info(self):
        info = {"state": self._state.copy(), "agent_active": self._active.copy()}
        if self.discrete:
            info["avail_actions"] = self._avail.copy()
        return info

    def __repr__(self):
        kind = f"n_actions={self.n_actions}" if self.discrete else f"act_dim={self.act_dim}"
        return (f"remarl.ParallelVecEnv({self.name!r}, num_envs={self.num_envs}, num_agents={self.num_agents}, "
                f"obs_dim={self.obs_dim}, state_dim={self.state_dim}, {kind})")


def from_parallel_env(make_env, num_envs, seed=None):
    """``num_envs`` copies of ``make_env()`` (a PettingZoo-ParallelEnv-shaped env) as one batched
    env with remarl.make's surface (see ParallelVecEnv), for ``remarl.train(config, env=...)``."""
    return ParallelVecEnv(make_env, num_envs, seed)
