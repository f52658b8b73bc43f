"""Random valid actions on 64 batched copies of smax:3m, from Python (docs/python.md).

Run from the repository root after building (scripts/main-job.sh or scripts/test.sh):
    PYTHONPATH=build/release/python python3 examples/python/smax_random.py --steps 1000
"""
import argparse
import time

import numpy as np

import remarl

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--env", default="smax:3m")
parser.add_argument("--num-envs", type=int, default=64)
parser.add_argument("--steps", type=int, default=1000)
parser.add_argument("--seed", type=int, default=0)
args = parser.parse_args()

env = remarl.make(args.env, num_envs=args.num_envs, seed=args.seed)
print(env)
rng = np.random.default_rng(args.seed)
obs, info = env.reset(seed=args.seed)
episodes = wins = 0
returns = np.zeros(env.num_envs)
finished = []
start = time.perf_counter()
for _ in range(args.steps):
    # One uniformly random available action per agent: argmax of masked uniform noise.
    actions = np.argmax(rng.random(info["avail_actions"].shape) * info["avail_actions"], axis=2)
    obs, reward, terminated, truncated, info = env.step(actions)
    returns += reward
    done = terminated | truncated
    episodes += int(done.sum())
    wins += int(info["won"].sum())
    finished.extend(returns[done])
    returns[done] = 0.0
seconds = time.perf_counter() - start
print(f"{args.steps} batched steps ({args.steps * env.num_envs} env steps) in {seconds:.2f} s: "
      f"{args.steps * env.num_envs / seconds:,.0f} env steps/s")
if episodes:
    print(f"{episodes} episodes, random-policy win rate {wins / episodes:.3f}, mean return {np.mean(finished):.3f}")
