"""Batched SMAX steps per second from Python against C++, measured in the same run.

    PYTHONPATH=<build>/python python3 benchmarks/python/env_step.py [--rounds 5 --steps 3000]

Python: remarl.make(map, num_envs=64) stepped with uniformly random valid actions drawn in numpy
from info["avail_actions"] (argmax of masked uniform noise: no per-agent loop), every array of
the gymnasium surface built each step. C++: the same batch stepped by
remarl._remarl._cpp_smax_steps_per_second, with random valid actions drawn in C++
(remarl::uniform_available per agent, the draw of benchmarks/env/smax_step_bench.cpp). Both on
one thread, timed by the thread's CPU time (and wall time, printed too: on a shared machine wall
time counts other processes' work). The two are run alternately, `--rounds` times, and each
round's ratio is printed; the median ratio per CPU second is the figure to quote.

Then (--train-rounds, 0 skips it) a Python env inside a remarl training run: MAPPO (the
examples/train/smax3m_mappo.json recipe, a few updates) on smax:3m with 64 copies, once on the
C++ env ("env": "smax:3m") and once on the same env passed as a Python object
(remarl.train(config, env=remarl.make("smax:3m", 64))): the env's own work is identical, so the
difference is what a Python env costs inside training (one call per batched step, the arrays
built, returned, checked and copied back). Printed per round: both runs' CPU seconds (one
thread: the process's CPU time) and their difference per batched step (the overhead), the CPU
time per batched step spent inside the Python env calls (remarl._remarl._python_env_stats: the
thread's CPU time from taking the GIL to returning, the env's own stepping included) and that
time's share of the Python-env run.
"""
import json
import pathlib
import shutil
import tempfile
import argparse
import statistics
import time

import numpy as np

import remarl
from remarl import _remarl


def python_steps_per_second(name, num_envs, steps, seed):
    """(per CPU second of this thread, per wall second)."""
    env = remarl.make(name, num_envs=num_envs, seed=seed)
    rng = np.random.default_rng(seed + 1)
    obs, info = env.reset(seed=seed)
    noise = np.empty(info["avail_actions"].shape, dtype=np.float32)

    def one(info):
        # Uniform among the available actions: argmax of uniform noise raised by 1 where available.
        rng.random(out=noise, dtype=np.float32)
        np.add(noise, info["avail_actions"], out=noise)
        return env.step(noise.argmax(axis=2))[4]

    for _ in range(100):  # warm-up, as the C++ loop
        info = one(info)
    wall, cpu = time.perf_counter(), time.thread_time()
    for _ in range(steps):
        info = one(info)
    return steps / (time.thread_time() - cpu), steps / (time.perf_counter() - wall)


def train_seconds(config, out, env=None, eval_env=None):
    """(CPU seconds of this process, wall seconds, Python env calls, seconds in them) of one run."""
    calls0, secs0 = _remarl._python_env_stats()
    wall, cpu = time.perf_counter(), time.process_time()
    remarl.train(config, out=out, env=env, eval_env=eval_env)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    calls, secs = _remarl._python_env_stats()
    return cpu, wall, calls - calls0, secs - secs0


def training_overhead(rounds, updates, num_envs):
    recipe = pathlib.Path(__file__).resolve().parents[2] / "examples" / "train" / "smax3m_mappo.json"
    config = json.loads(recipe.read_text())
    steps = updates * num_envs * config["rollout_length"]
    config.update(steps=steps, seeds=[0], threads=1, num_envs=num_envs, eval_every=steps, eval_episodes=8,
                  checkpoint_every=1000, progress="none")
    print(f"\nMAPPO on smax:3m, {num_envs} copies, {updates} updates of {config['rollout_length']} batched steps, "
          "1 thread: C++ env vs the same env as a Python object")
    print("round  C++ env CPU s  Python env CPU s  overhead ms/step  in Python env ms/call  share of run")
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="remarl_env_step_"))
    batched = updates * config["rollout_length"]
    over, inside, share = [], [], []
    try:
        for r in range(rounds):
            cpp, _, _, _ = train_seconds(dict(config, env="smax:3m"), tmp / f"cpp{r}")
            py, _, calls, secs = train_seconds(config, tmp / f"py{r}", env=remarl.make("smax:3m", num_envs),
                                               eval_env=remarl.make("smax:3m", 8))
            over.append(1e3 * (py - cpp) / batched)
            inside.append(1e3 * secs / calls)
            share.append(secs / py)
            print(f"{r:5d}  {cpp:13.2f}  {py:16.2f}  {over[-1]:16.3f}  {inside[-1]:22.3f}  {share[-1]:12.1%}")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"median: overhead {statistics.median(over):.3f} ms per batched step, {statistics.median(inside):.3f} ms "
          f"per call inside the Python env (training and evaluation calls), {statistics.median(share):.1%} of the run's CPU time")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--map", default="3m")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=3000, help="batched steps per measurement")
    p.add_argument("--rounds", type=int, default=5, help="alternating C++ / Python rounds")
    p.add_argument("--train-rounds", type=int, default=3, help="alternating training runs (0: skip)")
    p.add_argument("--train-updates", type=int, default=4, help="PPO updates per training run")
    args = p.parse_args()
    ratios, wall_ratios = [], []
    print(f"smax:{args.map}, num_envs={args.num_envs}, {args.steps} batched steps per measurement, 1 thread")
    print("round  C++ batch steps/s  Python batch steps/s  Python env steps/s  ratio Python/C++ (CPU)  (wall)")
    for r in range(args.rounds):
        cpp, cpp_wall = _remarl._cpp_smax_steps_per_second(args.map, args.num_envs, args.steps, r)
        py, py_wall = python_steps_per_second("smax:" + args.map, args.num_envs, args.steps, r)
        ratios.append(py / cpp)
        wall_ratios.append(py_wall / cpp_wall)
        print(f"{r:5d}  {cpp:17,.0f}  {py:20,.0f}  {py * args.num_envs:18,.0f}  {py / cpp:22.3f}  {py_wall / cpp_wall:6.3f}")
    print(f"median ratio Python/C++ per CPU second: {statistics.median(ratios):.3f} "
          f"(min {min(ratios):.3f}, max {max(ratios):.3f}); per wall second: {statistics.median(wall_ratios):.3f}")
    if args.train_rounds > 0:
        training_overhead(args.train_rounds, args.train_updates, args.num_envs)


if __name__ == "__main__":
    main()
