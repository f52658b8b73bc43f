"""A cooperative task written in numpy, trained by remarl's ReMAPPO and MAPPO (docs/python.md#your-own-environment).

Run from the repository root after building (scripts/main-job.sh or scripts/test.sh):
    PYTHONPATH=build/release/python python3 examples/python/custom_env.py --steps 300000
"""
import argparse

import numpy as np

import remarl


class Rendezvous:
    """Two agents on a line of 8 cells must meet on a random target cell that only agent 0 sees
    (agent 1 sees both positions, so it has to read the target from agent 0's moves). Each step an
    agent moves left, stays or moves right; the team scores 1 per step both stand on the target,
    0.25 per step one does. The line ends in walls: moving right is unavailable on
    the last cell (info["avail_actions"]). Episodes last 12 steps (truncated)."""

    num_agents, obs_dim, state_dim, n_actions, discrete, cells, length = 2, 24, 24, 3, True, 8, 12

    def __init__(self, num_envs=32, seed=0):
        self.num_envs, self.rng = num_envs, np.random.default_rng(seed)

    def _out(self):
        E, C = self.num_envs, self.cells
        own = np.eye(C, dtype=np.float32)[self.pos]                    # (E, 2, C)
        other = own[:, ::-1]
        goal = np.zeros((E, 2, C), np.float32)
        goal[:, 0] = np.eye(C, dtype=np.float32)[self.goal]            # agent 0 only
        obs = np.concatenate([own, other, goal], axis=2)              # (E, 2, 3C)
        avail = np.ones((E, 2, 3), bool)
        avail[..., 2] = self.pos != C - 1                              # the wall
        return obs, {"state": obs[:, 0].copy(), "avail_actions": avail}  # the critic sees the goal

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
parser.add_argument("--steps", type=int, default=2_000_000, help="env steps per algorithm (~30 s each)")
parser.add_argument("--out", default="runs/custom_env")
args = parser.parse_args()

config = {"steps": args.steps, "rollout_length": 32, "hidden": 64, "lr": 3e-3, "critic_lr": 3e-3, "epochs": 4,
          "minibatches": 2, "ent_coef": 0.01, "eval_episodes": 64, "progress": "plain", "seeds": [0]}
# Upper bound: both agents told the target walk straight to it (expected return over starts and targets).
d = np.abs(np.arange(8)[:, None] - np.arange(8)[None, :])          # distance |start - target|
t = np.arange(1, Rendezvous.length + 1)
at = (t[None, None, :] >= d[:, :, None])                           # [start, target, step]: on target
both = at[:, None] & at[None, :]                                   # [start0, start1, target, step]
oracle = np.where(both, 1.0, 0.25 * (at[:, None].astype(float) + at[None, :])).sum(axis=3).mean()
print(f"if both agents saw the target: expected return {oracle:.3f}")
for algo in ("remappo", "mappo"):
    run = remarl.train(dict(config, algo=algo), out=args.out, env=Rendezvous(32), eval_env=Rendezvous(64, seed=1))
    returns = run.metrics["eval_return"]
    print(f"{algo}: greedy return {returns[-1]:.3f} over 64 episodes (first evaluation {returns[0]:.3f}; {run.dir})")
