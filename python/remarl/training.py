"""remarl.train / remarl.resume: remarl-train in-process (docs/python.md#training)."""

import copy
import json
import os
import pathlib
import re

import numpy as np

from . import _remarl


class Run:
    """One seed's run directory: ``config.json``, ``metrics.csv``, ``checkpoints/``."""

    def __init__(self, directory):
        self.dir = pathlib.Path(directory)

    @property
    def config(self):
        """The resolved settings the run was trained with (its config.json)."""
        with open(self.dir / "config.json") as f:
            return json.load(f)

    @property
    def metrics(self):
        """metrics.csv as a dict of numpy float64 columns, in the file's column order."""
        return read_metrics(self.dir / "metrics.csv")

    def __repr__(self):
        return f"remarl.Run({str(self.dir)!r})"


def read_metrics(path):
    """A metrics.csv as {column: numpy float64 array} (empty cells and 'nan' are NaN)."""
    with open(path) as f:
        header = f.readline().strip().split(",")
        rows = [line.strip().split(",") for line in f if line.strip()]
    data = np.array([[float(x) if x not in ("", "nan") else np.nan for x in r] for r in rows],
                    dtype=np.float64).reshape(len(rows), len(header))
    return {name: data[:, i].copy() for i, name in enumerate(header)}


def _runs(dirs):
    runs = [Run(d) for d in dirs]
    return runs[0] if len(runs) == 1 else runs


def train(config, out=None, env=None, eval_env=None, **settings):
    """Trains as ``remarl-train --config FILE`` would, in this process.

    ``config``: a dict with the keys of remarl-train's JSON configs (examples/train/*.json) or a
    path to such a file; ``out`` (default: the config's ``out``, else "runs") and any further
    keyword settings override its entries (``steps=1e5, seeds=[0, 1]``). Writes the same run
    directories, checkpoints, metrics.csv and progress line as the CLI. Returns a Run, or a list
    of Runs when several seeds are given. Ctrl-C stops between two updates with KeyboardInterrupt;
    the run's last checkpoint stays, and ``remarl.resume(run.dir)`` continues it.

    ``env``: an environment written in Python instead of the config's ``env``: any object with
    the batched surface of ``remarl.make`` (attributes ``num_envs, num_agents, obs_dim, state_dim,
    discrete, n_actions`` or ``act_dim``; ``reset(seed=...)``, ``step(actions)``), e.g. one made by
    ``remarl.from_parallel_env``. Discrete envs train with mappo, remappo, ippo; continuous ones with
    facmac, refacmac, maddpg, remaddpg. The run is filed as ``python:NAME`` (NAME: ``env.name`` or
    its class name). ``eval_env`` (default ``copy.deepcopy(env)``) is the env greedy evaluations
    run on. See docs/python.md#your-own-environment.
    """
    if isinstance(config, (str, os.PathLike)):
        with open(config) as f:
            try:
                config = json.load(f)
            except json.JSONDecodeError as e:
                raise _remarl.Error(f"remarl.train: config file '{config}' is not valid JSON: {e}") from None
    if not isinstance(config, dict):
        raise _remarl.Error(f"remarl.train: config is a {type(config).__name__}; expected a dict of remarl-train "
                            "settings or the path of a JSON config file")
    config = dict(config)
    if out is not None:
        config["out"] = os.fspath(out)
    config.update(settings)
    name = ""
    if env is not None:
        name, eval_env = _python_env(env, eval_env, config, "remarl.train")
    try:
        text = json.dumps(config)
    except TypeError as e:
        raise _remarl.Error(f"remarl.train: config holds a value JSON cannot represent ({e}); expected numbers, "
                            "strings and lists of seeds") from None
    return _runs(_remarl._train(text, env, eval_env, name))


def resume(directory, previous=False, progress="", threads=0, env=None, eval_env=None):
    """Continues the interrupted run(s) in ``directory`` (``remarl-train --resume DIR``; with
    ``previous=True``, ``--resume-previous``). A run trained on a Python env needs that env again
    (``env``, and ``eval_env`` if one was given to train); its class and sizes are checked against
    the run's python_env.json. Returns a Run or a list of Runs."""
    if env is not None and eval_env is None:
        eval_env = _eval_copy(env, "remarl.resume")
    return _runs(_remarl._resume(os.fspath(directory), previous, progress, threads, env, eval_env))


def _env_name(env):
    name = getattr(env, "name", None)
    if not isinstance(name, str) or not name:
        name = type(env).__name__
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-.") or "env"


def _eval_copy(env, who):
    try:
        return copy.deepcopy(env)
    except Exception as e:  # noqa: BLE001 - any failure to copy: ask for an evaluation env
        raise _remarl.Error(f"{who}: the env cannot be copied for evaluation (copy.deepcopy raised "
                            f"{type(e).__name__}: {e}); pass eval_env=, a second env of the same sizes") from None


def _python_env(env, eval_env, config, who):
    """The name a Python env's run is filed under, and its evaluation env; sets config's env and num_envs."""
    name = _env_name(env)
    n = getattr(env, "num_envs", None)
    if "num_envs" in config and config["num_envs"] != n:
        raise _remarl.Error(f"{who}: config has num_envs = {config['num_envs']!r} but env.num_envs = {n!r}; "
                            "expected them equal (leave num_envs out of the config)")
    if isinstance(n, int):
        config["num_envs"] = n
    config["env"] = "python:" + name
    if eval_env is None:
        eval_env = _eval_copy(env, who)
    return name, eval_env


def algorithms():
    """The algorithm names remarl.train accepts (remarl-train's --algo values)."""
    return _remarl._algorithms()


def load_policy(run_dir, seed=0):
    """The trained policy of a run directory (its latest checkpoint), as ``remarl-train --play``
    loads it. ``policy.act(obs, avail_actions=None, greedy=True)`` takes batched observations
    float32 ``[num_envs, num_agents, obs_dim]`` (and, for discrete tasks, bool avail_actions
    ``[num_envs, num_agents, n_actions]``; None: every action available) and returns int64
    ``[num_envs, num_agents]`` or float32 ``[num_envs, num_agents, act_dim]`` actions.
    ``greedy=False`` samples from the policy instead (the PPO family's discrete actions), drawing
    from the policy's own random stream started from ``seed``."""
    return _remarl.Policy(os.fspath(run_dir), seed)
