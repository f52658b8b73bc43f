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
"""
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


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--map", default="3m")
    p.add_argument("--num-envs", type=int, default=64)
    p.add_argument("--steps", type=int, default=3000, help="batched steps per measurement")
    p.add_argument("--rounds", type=int, default=5, help="alternating C++ / Python rounds")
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


if __name__ == "__main__":
    main()
