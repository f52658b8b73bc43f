#!/usr/bin/env python3
# Test of `tools/plot.py runs` on synthetic run directories, against hand-computed means and
# standard errors. Usage: plot_runs_test.py path/to/tools/plot.py SCRATCH_DIR
# SPDX-License-Identifier: MIT
import csv
import json
import math
import os
import shutil
import subprocess
import sys

plot, scratch = sys.argv[1], sys.argv[2]
shutil.rmtree(scratch, ignore_errors=True)
HEAD = ("env_steps,wall_seconds,gradient_evaluations,eval_win_rate,eval_draw_rate,eval_return,train_return,"
        "actor_loss,critic_loss,entropy,approx_kl")


def make_run(algo, k, seed, walls, wins):
    d = os.path.join(scratch, "runs", "smax-3m", algo, "seed-%d" % seed)
    os.makedirs(d)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump({"algo": algo, "k": k, "env": "smax:3m", "seed": seed}, f)
    with open(os.path.join(d, "metrics.csv"), "w") as f:
        f.write(HEAD + "\n")
        for i, (w, y) in enumerate(zip(walls, wins)):
            f.write("%d,%.3f,%d,%g,0,%g,,,,,\n" % (100 * i, w, 10 * i, y, 2 * y))


make_run("mappo", 1, 0, [0, 1, 2], [0.0, 0.2, 0.4])
make_run("mappo", 1, 1, [0, 2, 4], [0.0, 0.4, 0.8])
make_run("mappo", 1, 2, [0, 1, 3], [0.3, 0.3, 0.3])
make_run("remappo", 2, 0, [0, 1, 2], [0.1, 0.5, 0.9])


def run(*args):
    return subprocess.run([sys.executable, plot, "runs", *args], capture_output=True, text=True)


def table(prefix):
    with open(prefix + ".csv") as f:
        return list(csv.DictReader(f))


failures = []


def check(cond, what):
    if not cond:
        failures.append(what)


out = os.path.join(scratch, "plots", "win")
r = run(os.path.join(scratch, "runs"), "--out", out)
check(r.returncode == 0, "runs exits 0: " + r.stderr)
for ext in ("png", "svg"):
    check(os.path.getsize(out + "." + ext) > 1000, ext + " written")
with open(out + ".png", "rb") as f:
    check(f.read(8) == b"\x89PNG\r\n\x1a\n", "PNG signature")
with open(out + ".svg") as f:
    check("<svg" in f.read(), "SVG document")
rows = table(out)
m = {(r["algorithm"], float(r["env_steps"])): r for r in rows}
# MAPPO at 100 steps: seeds 0.2, 0.4, 0.3 -> mean 0.3, sample std 0.1, s.e. 0.1 / sqrt(3).
a = m[("MAPPO", 100.0)]
check(abs(float(a["eval_win_rate_mean"]) - 0.3) < 1e-12, "mean at 100")
check(abs(float(a["eval_win_rate_sem"]) - 0.1 / math.sqrt(3)) < 1e-12, "s.e. at 100")
check(a["seeds"] == "3", "3 seeds")
# At 200: 0.4, 0.8, 0.3 -> mean 0.5, std sqrt((0.01 + 0.09 + 0.04) / 2), s.e. std / sqrt(3).
b = m[("MAPPO", 200.0)]
check(abs(float(b["eval_win_rate_mean"]) - 0.5) < 1e-12, "mean at 200")
check(abs(float(b["eval_win_rate_sem"]) - math.sqrt(0.07) / math.sqrt(3)) < 1e-12, "s.e. at 200")
# One seed: its own values, zero s.e.; labelled with K.
c = m[("ReMAPPO (K=2)", 200.0)]
check(float(c["eval_win_rate_mean"]) == 0.9 and float(c["eval_win_rate_sem"]) == 0.0, "single seed")

# Wall time: seeds logged at different times -> interpolated on [0, 2] (the range all cover).
out2 = os.path.join(scratch, "plots", "wall")
r = run(os.path.join(scratch, "runs", "smax-3m", "mappo"), "--x", "wall_seconds", "--out", out2)
check(r.returncode == 0, "wall time exits 0: " + r.stderr)
w = {float(r["wall_seconds"]): r for r in table(out2)}
check(max(w) == 2.0 and min(w) == 0.0, "wall grid spans the common range")
# At t = 1: seed 0 -> 0.2, seed 1 -> 0.2 (halfway to 0.4 at t = 2), seed 2 -> 0.3.
check(abs(float(w[1.0]["eval_win_rate_mean"]) - 0.7 / 3) < 1e-12, "interpolated mean at t = 1")

# Gradient evaluations and another column.
out3 = os.path.join(scratch, "plots", "ret")
r = run(os.path.join(scratch, "runs"), "--x", "gradient_evaluations", "--y", "eval_return", "--out", out3)
check(r.returncode == 0, "gradient evaluations exits 0")
g = {(r["algorithm"], float(r["gradient_evaluations"])): r for r in table(out3)}
check(abs(float(g[("MAPPO", 10.0)]["eval_return_mean"]) - 0.6) < 1e-12, "return mean at 10 gradient evaluations")

# Errors name the problem.
r = run(os.path.join(scratch, "runs"), "--y", "nope", "--out", out3)
check(r.returncode != 0 and "no column 'nope'" in r.stderr, "unknown column is an error")
r = run(os.path.join(scratch, "plots"), "--out", out3)
check(r.returncode != 0 and "no run directory" in r.stderr, "no run directory is an error")

if failures:
    print("plot_runs_test: FAILED:\n  " + "\n  ".join(failures))
    sys.exit(1)
print("plot_runs_test: all checks passed")
