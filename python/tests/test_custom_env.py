"""remarl.train(config, env=...) on environments written in Python; remarl.from_parallel_env."""
import os
import pathlib
import shutil

import numpy as np
import pytest

import remarl

SCRATCH = pathlib.Path(os.environ.get("REMARL_TEST_SCRATCH", "/tmp/remarl_python_tests")) / "custom_env"


class Match:
    """A cooperative guessing game: every step each copy shows a target t in {0, 1, 2} to both
    agents (one-hot), each agent scores 1/2 for playing t; episodes last 4 steps (truncated).
    Action 3 is never available: the env raises if one is played, so masks must be honoured.
    A uniformly random available action earns 1/3 per step (4/3 per episode), the best policy 4."""

    num_agents, obs_dim, state_dim, n_actions, discrete, length = 2, 3, 3, 4, True, 4

    def __init__(self, num_envs=8, seed=0, fault=None):
        self.num_envs = num_envs
        self.rng = np.random.default_rng(seed)
        self.fault = fault  # None, or (step count, what goes wrong)
        self.steps = 0

    def _obs(self):
        onehot = np.eye(3, dtype=np.float32)[self.target]
        obs = np.repeat(onehot[:, None, :], 2, axis=1)
        avail = np.ones((self.num_envs, 2, 4), bool)
        avail[..., 3] = False
        return obs, {"state": onehot.copy(), "avail_actions": avail}

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.target = self.rng.integers(0, 3, self.num_envs)
        self.t = np.zeros(self.num_envs, np.int64)
        return self._obs()

    def step(self, actions):
        assert actions.shape == (self.num_envs, 2) and actions.dtype == np.int64
        if (actions == 3).any():
            raise RuntimeError("unavailable action played")
        self.steps += 1
        reward = (actions == self.target[:, None]).mean(axis=1).astype(np.float32)
        self.t += 1
        truncated = self.t >= self.length
        terminated = np.zeros(self.num_envs, bool)
        final_obs, final_info = self._obs()
        self.target = self.rng.integers(0, 3, self.num_envs)
        self.t[truncated] = 0
        obs, info = self._obs()
        info["final_obs"], info["final_state"] = final_obs, final_info["state"]
        out = [obs, reward, terminated, truncated, info]
        if self.fault is not None and self.steps >= self.fault[0]:
            self.fault[1](out)
        return tuple(out)


class Reach:
    """Continuous and cooperative: each agent's action (act_dim 1) should equal its target
    in [-0.8, 0.8], shown in its observation; reward -mean |a - target|; 3-step episodes."""

    num_agents, obs_dim, state_dim, act_dim, discrete = 2, 2, 2, 1, False

    def __init__(self, num_envs=4, seed=0):
        self.num_envs = num_envs
        self.rng = np.random.default_rng(seed)

    def _obs(self):
        obs = np.stack([self.goal, np.tile([1.0, -1.0], (self.num_envs, 1))], axis=2).astype(np.float32)
        return obs, {"state": self.goal.astype(np.float32)}

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.goal = self.rng.uniform(-0.8, 0.8, (self.num_envs, 2))
        self.t = np.zeros(self.num_envs, np.int64)
        return self._obs()

    def step(self, actions):
        assert actions.shape == (self.num_envs, 2, 1) and actions.dtype == np.float32
        reward = -np.abs(actions[..., 0] - self.goal).mean(axis=1).astype(np.float32)
        self.t += 1
        done = self.t >= 3
        final_obs, final_info = self._obs()
        self.goal[done] = self.rng.uniform(-0.8, 0.8, (int(done.sum()), 2))
        self.t[done] = 0
        obs, info = self._obs()
        info["final_obs"], info["final_state"] = final_obs, final_info["state"]
        return obs, reward, np.zeros(self.num_envs, bool), done, info


PPO = {"algo": "mappo", "steps": 6144, "rollout_length": 16, "hidden": 32, "lr": 0.01, "critic_lr": 0.01,
       "epochs": 4, "minibatches": 2, "ent_coef": 0.0, "eval_every": 2048, "eval_episodes": 32,
       "checkpoint_every": 4, "threads": 1, "progress": "none", "seeds": [0]}
OFF = {"steps": 600, "collect_steps": 100, "start_steps": 100, "learning_starts": 100, "batch_size": 32,
       "actor_hidden": "32", "critic_hidden": "32", "eval_every": 300, "eval_episodes": 4, "checkpoint_every": 2,
       "threads": 1, "progress": "none", "seeds": [0]}


@pytest.fixture(scope="module")
def scratch():
    shutil.rmtree(SCRATCH, ignore_errors=True)
    SCRATCH.mkdir(parents=True)
    return SCRATCH


def random_return(env, episodes, seed):
    """Mean episode return of uniformly random available actions, measured on `env`."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    total = np.zeros(env.num_envs)
    returns = []
    while len(returns) < episodes:
        logits = np.where(info["avail_actions"], rng.random(info["avail_actions"].shape), -1.0)
        obs, reward, term, trunc, info = env.step(logits.argmax(axis=2).astype(np.int64))
        total += reward
        for e in np.flatnonzero(term | trunc):
            returns.append(total[e])
            total[e] = 0.0
    return float(np.mean(returns))


@pytest.mark.parametrize("algo,k", [("mappo", 1), ("remappo", 2), ("ippo", 1)])
def test_python_env_trains_above_random(scratch, algo, k):
    baseline = random_return(Match(8, seed=5), 400, seed=5)
    assert abs(baseline - 4 / 3) < 0.15  # the closed form, 4 steps x 1/3
    run = remarl.train(dict(PPO, algo=algo, k=k), out=scratch / algo, env=Match(8), eval_env=Match(8, seed=1))
    assert run.dir == scratch / algo / "python-Match" / algo / "seed-0"
    m = run.metrics
    assert m["env_steps"][-1] >= PPO["steps"]
    final = m["eval_return"][-1]
    assert final > baseline + 1.5, (final, baseline)  # random ~1.33, optimum 4
    assert run.config["env"] == "python:Match" and (run.dir / "python_env.json").is_file()
    # load_policy rebuilds the learner from the recorded sizes; its greedy actions score as trained.
    policy = remarl.load_policy(run.dir)
    assert (policy.env, policy.num_agents, policy.obs_dim, policy.n_actions) == ("python:Match", 2, 3, 4)
    env = Match(8, seed=9)
    obs, info = env.reset(seed=9)
    a = policy.act(obs, info["avail_actions"])
    assert a.shape == (8, 2) and (a != 3).all()


def test_resume_with_the_same_env(scratch):
    run = remarl.train(dict(PPO, steps=2048), out=scratch / "resume", env=Match(8))
    rows = len(run.metrics["env_steps"])
    cfg = run.config
    # Continue a finished run: complete already; a longer run needs the same env.
    with pytest.raises(remarl.Error) as e:
        remarl.resume(run.dir)
    assert "trained on the Python env 'Match'" in str(e.value) and "env=" in str(e.value)

    class Other(Match):
        pass

    with pytest.raises(remarl.Error) as e:
        remarl.resume(run.dir, env=Other(8))
    assert "Other" in str(e.value) and "expected the same env" in str(e.value)
    with pytest.raises(remarl.Error) as e:
        remarl.resume(run.dir, env=Match(4))
    assert "num_envs = 4" in str(e.value)
    assert remarl.resume(run.dir, env=Match(8)).dir == run.dir
    assert len(run.metrics["env_steps"]) == rows and run.config == cfg


def test_step_exception_keeps_last_checkpoint_and_resumes(scratch):
    def boom(out):
        raise ValueError("sensor unplugged")

    settings = dict(PPO, steps=4096, checkpoint_every=2)
    with pytest.raises(remarl.Error) as e:
        remarl.train(settings, out=scratch / "boom", env=Match(8, fault=(300, boom)), eval_env=Match(8))
    msg = str(e.value)
    assert "the Python env 'Match' raised" in msg and "ValueError" in msg and "sensor unplugged" in msg
    d = scratch / "boom" / "python-Match" / "mappo" / "seed-0"
    ckpt = d / "checkpoints" / "latest.ckpt"
    assert ckpt.is_file()
    before = ckpt.read_bytes()
    # 300 steps of 16 per update: the failure came in update 19; the checkpoint of update 18 stays.
    run = remarl.resume(d, env=Match(8), eval_env=Match(8))
    assert run.metrics["env_steps"][-1] >= 4096 and ckpt.read_bytes() != before
    # The env is reset from the run's seeds at every checkpoint boundary, so the resumed run has
    # the rows of the same run never interrupted (wall time aside).
    ref = remarl.train(settings, out=scratch / "boom_ref", env=Match(8), eval_env=Match(8)).metrics
    m = run.metrics
    assert list(m) == list(ref)
    for col in m:
        if col != "wall_seconds":
            np.testing.assert_array_equal(m[col], ref[col], err_msg=col)


BAD = [
    ("step() -> reward has shape (4, 1)", lambda o: o.__setitem__(1, o[1][:, None])),
    ("step() -> reward has dtype float64", lambda o: o.__setitem__(1, o[1].astype(np.float64))),
    ("step() -> reward[2] = nan", lambda o: o[1].__setitem__(2, np.nan)),
    ("step() -> obs has shape (4, 2, 2)", lambda o: o.__setitem__(0, o[0][:, :, :2])),
    ("step() -> obs is a list", lambda o: o.__setitem__(0, o[0].tolist())),
    ("step() -> terminated has dtype int64", lambda o: o.__setitem__(2, o[2].astype(np.int64))),
    ("step() -> truncated has shape (3,)", lambda o: o.__setitem__(3, o[3][:3])),
    ("step() -> info is a list", lambda o: o.__setitem__(4, [])),
    ("step() -> info has no \"state\"", lambda o: o[4].pop("state")),
    ("step() -> info[\"state\"] has shape (4, 2)", lambda o: o[4].__setitem__("state", o[4]["state"][:, :2])),
    ("step() -> info[\"avail_actions\"] has dtype float32",
     lambda o: o[4].__setitem__("avail_actions", o[4]["avail_actions"].astype(np.float32))),
    ("step() -> info[\"avail_actions\"][1, 0] has no available action",
     lambda o: o[4]["avail_actions"].__setitem__((1, 0), False)),
    ("step() -> info[\"final_obs\"] has shape (2, 2, 3)", lambda o: o[4].__setitem__("final_obs", o[4]["final_obs"][:2])),
    ("step() returned a tuple of 4 items", lambda o: o.pop()),
]


@pytest.mark.parametrize("words,fn", BAD, ids=[w for w, _ in BAD])
def test_malformed_env_names_the_field(scratch, words, fn):
    name = "bad-" + str(abs(hash(words)))
    env = Match(4, fault=(4 if "final_obs" in words else 1, fn))  # final_obs only counts once a copy ended
    with pytest.raises(remarl.Error) as e:
        remarl.train(dict(PPO, steps=512), out=scratch / name, env=env, eval_env=Match(4))
    assert words in str(e.value), str(e.value)
    assert "Match" in str(e.value)


def test_malformed_env_attributes(scratch):
    env = Match(4)
    env.obs_dim = 0
    with pytest.raises(remarl.Error, match="env.obs_dim = 0; expected an integer >= 1"):
        remarl.train(dict(PPO, steps=512), out=scratch / "attr", env=env, eval_env=Match(4))

    class NoDiscrete:
        num_envs, num_agents, obs_dim, state_dim, n_actions = 4, 2, 3, 3, 4

    with pytest.raises(remarl.Error, match="env.discrete is missing"):
        remarl.train(dict(PPO, steps=512), out=scratch / "attr2", env=NoDiscrete(), eval_env=Match(4))
    with pytest.raises(remarl.Error, match="needs continuous actions"):
        remarl.train(dict(OFF, algo="facmac"), out=scratch / "kind", env=Match(4), eval_env=Match(4))
    with pytest.raises(remarl.Error, match="num_envs = 3 but env.num_envs = 4"):
        remarl.train(dict(PPO, num_envs=3), out=scratch / "n", env=Match(4), eval_env=Match(4))
    with pytest.raises(remarl.Error, match="eval_env has num_agents = 2, obs_dim = 2"):
        remarl.train(dict(PPO, steps=512), out=scratch / "ev", env=Match(4), eval_env=Reach(4))


@pytest.mark.parametrize("algo,k", [("facmac", 1), ("maddpg", 1), ("refacmac", 2), ("remaddpg", 2)])
def test_continuous_python_env_trains(scratch, algo, k):
    run = remarl.train(dict(OFF, algo=algo, k=k), out=scratch / algo, env=Reach(4), eval_env=Reach(2, seed=1))
    m = run.metrics
    assert m["env_steps"][-1] >= OFF["steps"] and np.isfinite(m["eval_return"]).all()
    assert np.isfinite(m["critic_loss"][-1])
    policy = remarl.load_policy(run.dir)
    obs, _ = Reach(3).reset(seed=2)
    a = policy.act(obs)
    assert a.shape == (3, 2, 1) and a.dtype == np.float32 and (np.abs(a) <= 1).all()
    with pytest.raises(remarl.Error, match="greedy = False"):
        policy.act(obs, greedy=False)


class MatchParallel:
    """Match as one PettingZoo-style ParallelEnv copy (dicts keyed by agent name)."""

    metadata = {"name": "match_parallel"}

    def __init__(self):
        self.possible_agents = ["a", "b"]
        self.agents = []
        self.rng = np.random.default_rng(0)

    def observation_space(self, agent):
        return remarl.Box(0.0, 1.0, (3,), np.float32)

    def action_space(self, agent):
        return remarl.Discrete(4)

    def state(self):
        return np.eye(3, dtype=np.float32)[self.target]

    def _out(self):
        mask = np.array([1, 1, 1, 0], np.int8)
        return ({a: self.state() for a in self.agents}, {a: {"action_mask": mask} for a in self.agents})

    def reset(self, seed=None, options=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.agents = list(self.possible_agents)
        self.target, self.t = int(self.rng.integers(0, 3)), 0
        return self._out()

    def step(self, actions):
        assert set(actions) == set(self.agents) and all(0 <= actions[a] < 3 for a in actions)
        r = float(np.mean([actions[a] == self.target for a in self.agents]))
        self.t += 1
        self.target = int(self.rng.integers(0, 3))
        trunc = {a: self.t >= 4 for a in self.agents}
        obs, infos = self._out()
        if self.t >= 4:
            self.agents = []
        return obs, {a: r for a in trunc}, {a: False for a in trunc}, trunc, infos


def test_from_parallel_env_round_trip():
    # remarl's own ParallelEnv, batched again: the same observations and rewards as the copies alone.
    batched = remarl.from_parallel_env(lambda: remarl.parallel_env("smax:3m"), 3)
    singles = [remarl.parallel_env("smax:3m") for _ in range(3)]
    assert (batched.num_envs, batched.num_agents, batched.n_actions, batched.discrete) == (3, 3, 8, True)
    obs, info = batched.reset(seed=4)
    seeds = [int(np.random.SeedSequence([4, e]).generate_state(1)[0]) for e in range(3)]
    ref = [s.reset(seed=sd) for s, sd in zip(singles, seeds)]
    for e in range(3):
        np.testing.assert_array_equal(obs[e], np.stack([ref[e][0][a] for a in singles[e].possible_agents]))
        np.testing.assert_array_equal(info["state"][e], singles[e].state())
    assert obs.dtype == np.float32 and info["avail_actions"].dtype == bool and info["state"].shape == (3, batched.state_dim)
    rng = np.random.default_rng(0)
    for _ in range(80):
        avail = info["avail_actions"]
        act = np.where(avail, rng.random(avail.shape), -1).argmax(axis=2).astype(np.int64)
        obs, reward, term, trunc, info = batched.step(act)
        for e, s in enumerate(singles):
            o, r, te, tr, inf = s.step({a: int(act[e, i]) for i, a in enumerate(s.possible_agents)})
            assert reward[e] == np.float32(r["agent_0"])
            assert term[e] == te["agent_0"] and trunc[e] == tr["agent_0"]
            if te["agent_0"] or tr["agent_0"]:
                np.testing.assert_array_equal(info["final_obs"][e], np.stack([o[a] for a in s.possible_agents]))
                o, inf = s.reset()  # seed None, as the batched copy did
            np.testing.assert_array_equal(obs[e], np.stack([o[a] for a in s.possible_agents]))


def test_from_parallel_env_trains(scratch):
    env = remarl.from_parallel_env(MatchParallel, 8)
    assert (env.num_agents, env.obs_dim, env.state_dim, env.n_actions, env.name) == (2, 3, 3, 4, "match_parallel")
    run = remarl.train(dict(PPO, steps=2048), out=scratch / "parallel", env=env)
    assert run.dir.parent.parent.name == "python-match_parallel"
    assert np.isfinite(run.metrics["eval_return"]).all()
    with pytest.raises(remarl.Error, match="num_envs = 0"):
        remarl.from_parallel_env(MatchParallel, 0)


CHILD = """
import sys, test_custom_env as t, remarl
remarl.train(dict(t.PPO, steps=30720, checkpoint_every=2), out=sys.argv[1], env=t.Match(8), eval_env=t.Match(8))
"""


def test_ctrl_c_on_a_python_env_then_resume(scratch):
    import signal
    import subprocess
    import sys
    import time
    out = scratch / "ctrl_c"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(pathlib.Path(__file__).parent),
                                                      os.environ.get("PYTHONPATH", "")]))
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(out)], stderr=subprocess.PIPE, text=True, env=env)
    d = out / "python-Match" / "mappo" / "seed-0"
    deadline = time.time() + 60
    while time.time() < deadline and not (d / "checkpoints" / "previous.ckpt").exists():
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=60)
    assert child.returncode != 0 and "KeyboardInterrupt" in err, err
    assert (d / "checkpoints" / "latest.ckpt").is_file()
    rows = len(remarl.Run(d).metrics["env_steps"])
    assert rows < 16, "the run finished before the interrupt"
    # The checkpoint left (at the stop, or the last scheduled one when the signal came inside
    # step) continues with the same env to the end: 15 evaluations and the one at 0 steps.
    run = remarl.resume(d, env=Match(8), eval_env=Match(8))
    assert run.dir == d and len(run.metrics["env_steps"]) == 16 and run.metrics["env_steps"][-1] == 30720
