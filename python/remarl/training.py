"""remarl.train / remarl.resume: remarl-train in-process (docs/python.md#training)."""

import json
import os
import pathlib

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


def train(config, out=None, **settings):
    """Trains as ``remarl-train --config FILE`` would, in this process.

    ``config``: a dict with the keys of remarl-train's JSON configs (examples/train/*.json) or a
    path to such a file; ``out`` (default: the config's ``out``, else "runs") and any further
    keyword settings override its entries (``steps=1e5, seeds=[0, 1]``). Writes the same run
    directories, checkpoints, metrics.csv and progress line as the CLI. Returns a Run, or a list
    of Runs when several seeds are given. Ctrl-C stops between two updates with KeyboardInterrupt;
    the run's last checkpoint stays, and ``remarl.resume(run.dir)`` continues it.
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
    try:
        text = json.dumps(config)
    except TypeError as e:
        raise _remarl.Error(f"remarl.train: config holds a value JSON cannot represent ({e}); expected numbers, "
                            "strings and lists of seeds") from None
    return _runs(_remarl._train(text))


def resume(directory, previous=False, progress="", threads=0):
    """Continues the interrupted run(s) in ``directory`` (``remarl-train --resume DIR``; with
    ``previous=True``, ``--resume-previous``). Returns a Run or a list of Runs."""
    return _runs(_remarl._resume(os.fspath(directory), previous, progress, threads))


def algorithms():
    """The algorithm names remarl.train accepts (remarl-train's --algo values)."""
    return _remarl._algorithms()


def load_policy(run_dir):
    """The trained policy of a run directory (its latest checkpoint), as ``remarl-train --play``
    loads it. ``policy.act(obs, avail_actions=None, greedy=True)`` takes batched observations
    float32 ``[num_envs, num_agents, obs_dim]`` (and, for discrete tasks, bool avail_actions
    ``[num_envs, num_agents, n_actions]``; None: every action available) and returns int64
    ``[num_envs, num_agents]`` or float32 ``[num_envs, num_agents, act_dim]`` actions."""
    return _remarl.Policy(os.fspath(run_dir))
