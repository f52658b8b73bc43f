"""A cooperative task written in numpy, trained by remarl's ReMAPPO and MAPPO (docs/python.md#your-own-environment).

Run from the repository root after building (scripts/main-job.sh or scripts/test.sh):
    PYTHONPATH=build/release/python python3 examples/python/custom_env.py --steps 300000
"""
import argparse

import numpy as np

import remarl


class Rendezvous:
    """Two agents on a line of 8 cells must meet on the cell the team is shown (a random target).
    Each step an agent moves left, stays or moves right; the team scores 1 per step both stand on
    the target, 0.25 per step one does. The line ends in walls: moving right is unavailable on
    the last cell (info["avail_actions"]). Episodes last 12 steps (truncated)."""

    num_agents, obs_dim, state_dim, n_actions, discrete, cells, length = 2, 24, 24, 3, True, 8, 12

    def __init__(self, num_envs=32, seed=0):
        self.num_envs, self.rng = num_envs, np.random.default_rng(seed)

    def _out(self):
        E, C = self.num_envs, self.cells
        own = np.eye(C, dtype=np.float32)[self.pos]                    # (E, 2, C)
        other = own[:, ::-1]
        goal = np.repeat(np.eye(C, dtype=np.float32)[self.goal][:, None], 2, axis=1)
        obs = np.concatenate([own, other, goal], axis=2)              # (E, 2, 3C)
        avail = np.ones((E, 2, 3), bool)
        avail[..., 2] = self.pos != C - 1                              # the wall
        return obs, {"state": obs[:, 0].copy(), "avail_actions": avail}

    def _start(self, idx):
        self.pos[idx] = self.rng.integers(0, self.cells, (len(idx), 2))
        self.goal[idx] = self.rng.integers(0, self.cells, len(idx))
        self.t[idx] = 0

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        E = self.num_envs
        self.pos, self.goal, self.t = np.zeros((E, 2), np.int64), np.zeros(E, np.int64), np.zeros(E, np.int64)
        self._start(np.arange(E))
        return self._out()

    def step(self, actions):
        self.pos = np.clip(self.pos + actions - 1, 0, self.cells - 1)
        on = self.pos == self.goal[:, None]
        reward = np.where(on.all(axis=1), 1.0, 0.25 * on.sum(axis=1)).astype(np.float32)
        self.t += 1
        truncated = self.t >= self.length
        final_obs, final_info = self._out()
        self._start(np.flatnonzero(truncated))
        obs, info = self._out()
        info.update(final_obs=final_obs, final_state=final_info["state"])
        return obs, reward, np.zeros(self.num_envs, bool), truncated, info


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--steps", type=int, default=300_000, help="env steps per algorithm (about a minute each)")
parser.add_argument("--out", default="runs/custom_env")
args = parser.parse_args()

config = {"steps": args.steps, "rollout_length": 32, "hidden": 64, "lr": 3e-3, "critic_lr": 3e-3, "epochs": 4,
          "minibatches": 2, "ent_coef": 0.01, "eval_episodes": 64, "progress": "plain", "seeds": [0]}
for algo in ("remappo", "mappo"):
    run = remarl.train(dict(config, algo=algo), out=args.out, env=Rendezvous(32), eval_env=Rendezvous(64, seed=1))
    returns = run.metrics["eval_return"]
    print(f"{algo}: greedy return {returns[-1]:.3f} (first evaluation {returns[0]:.3f}, best possible 12; "
          f"run directory {run.dir})")
