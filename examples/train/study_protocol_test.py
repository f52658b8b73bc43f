#!/usr/bin/env python3
# Test of tools/protocol.py and of tools/study.py aggregate / export: the interquartile mean,
# optimality gap, performance profile and probability of improvement against hand computations on
# small tables, the stratified bootstrap against its exact distribution on tables small enough to
# enumerate, `aggregate` end to end on synthetic runs, and `export --format marl-eval` against the
# structure marl-eval's README documents.
# Usage: study_protocol_test.py path/to/tools/study.py SCRATCH_DIR
# SPDX-License-Identifier: MIT
import csv
import importlib.util
import json
import os
import shutil
import subprocess
import sys

tool, scratch = sys.argv[1], sys.argv[2]
shutil.rmtree(scratch, ignore_errors=True)
sys.path.insert(0, os.path.dirname(os.path.abspath(tool)))
spec = importlib.util.spec_from_file_location("protocol", os.path.join(os.path.dirname(tool), "protocol.py"))
P = importlib.util.module_from_spec(spec)
spec.loader.exec_module(P)

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)


def close(a, b, tol=1e-12):
    return abs(a - b) <= tol


# IQM: 2 tasks x 4 runs pooled = 8 scores; floor(8 / 4) = 2 cut from each end.
# Sorted: 0.0 0.1 | 0.2 0.4 0.5 0.6 | 0.9 1.0 -> (0.2 + 0.4 + 0.5 + 0.6) / 4 = 0.425.
t = [[0.9, 0.2, 0.0, 0.5], [0.4, 1.0, 0.1, 0.6]]
check(close(P.iqm(t), 0.425), "IQM of 8: %r" % P.iqm(t))
# 6 scores: floor(1.5) = 1 cut from each end: sorted 1 | 2 3 4 5 | 30 -> 3.5.
check(close(P.iqm([[30, 1, 4], [2, 5, 3]]), 3.5), "IQM of 6 (one cut from each end)")
# 3 scores: floor(0.75) = 0 cut: the plain mean.
check(close(P.iqm([[0.3, 0.0, 0.9]]), 0.4), "IQM of 3 = mean")
# Unequal runs per task pool the same way: 5 scores, floor(1.25) = 1 cut: 0 | 0.2 0.5 0.7 | 1 -> 0.4667.
check(close(P.iqm([[0.7, 0.0], [1.0, 0.2, 0.5]]), 1.4 / 3), "IQM with unequal runs per task")

# Optimality gap at gamma = 1: scores clipped at 1, 1 - mean: 1 - (0.9 + 0.2 + 0 + 0.5 + 0.4 + 1 + 0.1 + 0.6) / 8.
check(close(P.optimality_gap(t), 1 - 3.7 / 8), "optimality gap")
check(close(P.optimality_gap([[1.0, 1.0]]), 0.0) and close(P.optimality_gap([[0.5]], gamma=0.5), 0.0),
      "gap 0 at the threshold")
check(close(P.optimality_gap([[1.5, 0.5]]), 0.25), "scores above gamma count as gamma: 1 - (1 + 0.5) / 2")

# Performance profile: the fraction of the 8 scores strictly above tau.
prof = P.score_profile(t, [0.0, 0.2, 0.55, 1.0])
check(list(prof) == [7 / 8, 5 / 8, 3 / 8, 0.0], "score profile: %r" % list(prof))

# Probability of improvement. Task 1: x = 1, 2, 3 against y = 2, 2: pairs (1, 2) 0 0, (2, 2) 1/2 1/2,
# (3, 2) 1 1 -> 3 / 6. Task 2: x = 5, 6, 7 against y = 1, 6: 1 + 0, 1 + 1/2, 1 + 1 -> 4.5 / 6.
x, y = [[1, 2, 3], [5, 6, 7]], [[2, 2], [1, 6]]
check(close(P.probability_of_improvement(x, y), (0.5 + 0.75) / 2), "P(X > Y) averaged over tasks")
check(close(P.probability_of_improvement([[0.3, 0.1]], [[0.3, 0.1]]), 0.5), "identical runs: 1/2")
check(close(P.probability_of_improvement([[1.0]], [[0.0]]) + P.probability_of_improvement([[0.0]], [[1.0]]), 1.0),
      "P(X > Y) + P(Y > X) = 1 without ties")

# Stratified bootstrap of the IQM on task A = (0.2, 0.2), task B = (0, 1). Task A resamples to
# (0.2, 0.2) always; task B to (0, 0), (1, 1) with probability 1/4 each and (0, 1) with 1/2. Four
# pooled scores, one cut from each end: IQM 0.1, 0.6 and 0.2. So the 2.5th percentile is 0.1 and
# the 97.5th 0.6. (A bootstrap over all four scores together, not within tasks, draws (0, 0, 0, 0)
# or (0, 0, 0, 0.2) ... with probability above 2.5 % and would put the lower end at 0.)
point, lo, hi = P.stratified_bootstrap(P.iqm, [[[0.2, 0.2], [0.0, 1.0]]], reps=20000)
check(close(point, 0.2) and close(lo, 0.1) and close(hi, 0.6), "stratified IQM interval: %r %r %r" % (point, lo, hi))
check(P.stratified_bootstrap(P.iqm, [[[0.2, 0.2], [0.0, 1.0]]], reps=20000) == (point, lo, hi), "reproducible")
# Probability of improvement, x = (0, 1) against y = (0.5, 0.5), each table resampled on its own:
# x resamples to (0, 0) P = 0, (1, 1) P = 1 (1/4 each), (0, 1) P = 1/2. Interval [0, 1] around 1/2.
point, lo, hi = P.stratified_bootstrap(P.probability_of_improvement, [[[0.0, 1.0]], [[0.5, 0.5]]], reps=20000)
check(close(point, 0.5) and close(lo, 0.0) and close(hi, 1.0), "PoI interval: %r %r %r" % (point, lo, hi))
# Two tasks where x always wins one and ties the other: P = (1 + 1/2) / 2 in every replicate.
point, lo, hi = P.stratified_bootstrap(P.probability_of_improvement, [[[2, 3], [1, 1]], [[0, 1], [1, 1]]], reps=500)
check(close(point, 0.75) and close(lo, 0.75) and close(hi, 0.75), "PoI interval collapses when no resample changes it")
# The gap's interval: scores (0.5, 1) resample to gaps 0.5, 0 (1/4 each) and 0.25.
point, lo, hi = P.stratified_bootstrap(P.optimality_gap, [[[0.5, 1.0]]], reps=20000)
check(close(point, 0.25) and close(lo, 0.0) and close(hi, 0.5), "gap interval")
# The profile's interval at each tau: scores (0, 1): fraction above 0.5 resamples to 0, 1, 1/2.
point, lo, hi = P.stratified_bootstrap(P.score_profile, [[[0.0, 1.0]]], reps=2000, taus=[0.5, 1.0])
check(list(point) == [0.5, 0.0] and list(lo) == [0.0, 0.0] and list(hi) == [1.0, 0.0], "profile interval")

# The same statistics as scipy computes them (rliable calls scipy.stats.trim_mean and mannwhitneyu),
# where python3-scipy is installed.
try:
    import numpy as np
    import scipy.stats
    rng = np.random.default_rng(3)
    for n in (4, 5, 7, 10, 13):
        v = rng.random(n)
        check(close(P.iqm([v]), scipy.stats.trim_mean(v, 0.25), 1e-12), "IQM = scipy's trim_mean, n = %d" % n)
        a, b = rng.integers(0, 4, n), rng.integers(0, 4, n + 2)  # with ties
        u = scipy.stats.mannwhitneyu(a, b, alternative="greater").statistic / (n * (n + 2))
        check(close(P.probability_of_improvement([a], [b]), u, 1e-12), "P(X > Y) = U / (m n), n = %d" % n)
except ImportError:
    print("study_protocol_test: scipy not installed; the cross-check against it skipped")

# ---- aggregate end to end ------------------------------------------------------------------------
HEAD = "env_steps,wall_seconds,gradient_evaluations,eval_win_rate,eval_return,update_flops"


def make_run(root, env, algo, k, seed, vals, flops_per_row, extra=None, label=""):
    """Evaluations at 0, 100, ..., 100 (n - 1) env steps (the budget): win rate / return vals[i],
    update_flops flops_per_row * i; extra: more config entries (label names the run's directory)."""
    fam = env.replace(":", "-")
    d = os.path.join(scratch, root, fam, (algo if k == 1 else "%s-k%d" % (algo, k)) + label, "seed-%d" % seed)
    os.makedirs(d)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump(dict({"algo": algo, "k": k, "env": env, "seed": seed, "steps": 100 * (len(vals) - 1)},
                       **(extra or {})), f)
    with open(os.path.join(d, "metrics.csv"), "w") as f:
        f.write(HEAD + "\n")
        for i, v in enumerate(vals):
            f.write("%d,%g,%d,%s,%s,%d\n" % (100 * i, 0.5 * i, 2 * k * i, v if env.startswith("smax") else "",
                                             v, flops_per_row * i))


# Two SMAX tasks, 2 seeds each; ReMAPPO's update costs twice MAPPO's FLOPs. Rows at 0..400 env steps.
# Finals (mean of the last 3 evaluations): task 2s3z MAPPO 0.4, 0.5; ReMAPPO 0.6, 0.3.
make_run("a", "smax:2s3z", "mappo", 1, 0, [0, 0.4, 0.4, 0.4, 0.4], 10)
make_run("a", "smax:2s3z", "mappo", 1, 1, [0, 0.5, 0.5, 0.5, 0.5], 10)
make_run("a", "smax:2s3z", "remappo", 2, 0, [0, 0.1, 0.2, 0.6, 1.0], 20)  # (0.2 + 0.6 + 1) / 3 = 0.6
make_run("a", "smax:2s3z", "remappo", 2, 1, [0, 0.1, 0.2, 0.3, 0.4], 20)  # 0.3
# Task 3m: MAPPO 0.9, 0.8; ReMAPPO 0.9, 1.0.
make_run("a", "smax:3m", "mappo", 1, 0, [0, 0.9, 0.9, 0.9, 0.9], 10)
make_run("a", "smax:3m", "mappo", 1, 1, [0, 0.8, 0.8, 0.8, 0.8], 10)
make_run("a", "smax:3m", "remappo", 2, 0, [0, 0.9, 0.9, 0.9, 0.9], 20)
make_run("a", "smax:3m", "remappo", 2, 1, [0, 1.0, 1.0, 1.0, 1.0], 20)
# The same map under a second setting (NAME=DIR): a third task.
make_run("b", "smax:3m", "mappo", 1, 0, [0, 0.2, 0.2, 0.2, 0.2], 10)
make_run("b", "smax:3m", "mappo", 1, 1, [0, 0.2, 0.2, 0.2, 0.2], 10)
make_run("b", "smax:3m", "remappo", 2, 0, [0, 0.7, 0.7, 0.7, 0.7], 20)
make_run("b", "smax:3m", "remappo", 2, 1, [0, 0.7, 0.7, 0.7, 0.7], 20)
# A MuJoCo task (returns): FACMAC finals 10, 30 (budget 400), ReFACMAC 20, 40 with twice the FLOPs.
make_run("a", "mujoco:Hopper-3x1", "facmac", 1, 0, [0, 10, 10, 10, 10], 10)
make_run("a", "mujoco:Hopper-3x1", "facmac", 1, 1, [0, 30, 30, 30, 30], 10)
make_run("a", "mujoco:Hopper-3x1", "refacmac", 2, 0, [0, 0, 20, 20, 20], 20)
make_run("a", "mujoco:Hopper-3x1", "refacmac", 2, 1, [0, 0, 40, 40, 40], 20)


def study(*args):
    return subprocess.run([sys.executable, tool, *args], capture_output=True, text=True)


out = os.path.join(scratch, "out", "agg")
r = study("aggregate", "A=" + os.path.join(scratch, "a"), "B=" + os.path.join(scratch, "b"), "--out", out,
          "--reps", "4000")
check(r.returncode == 0, "aggregate exits 0: " + r.stderr)
with open(out + ".csv") as f:
    rows = {(x["recursive"], x["reading"]): x for x in csv.DictReader(f)}
s = rows.get(("ReMAPPO (K=2)", "equal env steps"), {})
# Equal env steps: ReMAPPO's 6 scores 0.6 0.3 0.9 1.0 0.7 0.7, one cut from each end: (0.6 + 0.7 + 0.7 + 0.9) / 4.
check(s.get("tasks") == "3" and close(float(s.get("iqm_recursive", "nan")), 2.9 / 4), "IQM at equal steps: %r" % s)
# MAPPO's 0.4 0.5 0.9 0.8 0.2 0.2 -> (0.2 + 0.4 + 0.5 + 0.8) / 4.
check(close(float(s.get("iqm_plain", "nan")), 1.9 / 4), "plain IQM at equal steps")
# PoI: 2s3z (0.6, 0.3) vs (0.4, 0.5): 1 + 1 + 0 + 0 = 2 / 4; 3m A (0.9, 1) vs (0.9, 0.8): 1/2 + 1 + 1 + 1 = 3.5 / 4;
# 3m B: 4 / 4. Mean 0.5 + 0.875 + 1 over 3.
check(close(float(s.get("poi", "nan")), (0.5 + 0.875 + 1.0) / 3), "PoI at equal steps")
check(float(s["poi_lo"]) <= float(s["poi"]) <= float(s["poi_hi"]) and float(s["iqm_recursive_lo"]) <= 0.725
      <= float(s["iqm_recursive_hi"]), "intervals around the points")
# The optimality gap of ReMAPPO: 1 - mean(0.6, 0.3, 0.9, 1.0, 0.7, 0.7) = 1 - 4.2 / 6.
check(close(float(s.get("gap_recursive", "nan")), 0.3), "optimality gap at equal steps")
# Equal update FLOPs: MAPPO's 40 FLOPs at 400 steps; ReMAPPO reaches 40 at 200 steps, so it is read over its
# evaluations at 0, 100, 200: 2s3z (0 + 0.1 + 0.2) / 3 = 0.1 twice, 3m A 0.6, 2/3, 3m B 0.7 * 2 / 3.
f = rows.get(("ReMAPPO (K=2)", "equal update FLOPs"), {})
rec = sorted([0.1, 0.1, 0.6, 2 / 3, 1.4 / 3, 1.4 / 3])
check(close(float(f.get("iqm_recursive", "nan")), sum(rec[1:5]) / 4), "IQM at equal FLOPs: %r" % f)
check(close(float(f.get("iqm_plain", "nan")), 1.9 / 4), "the plain learner read at its own budget")
# Returns are min-max normalised per task over both learners at both readings: FACMAC 10 and 30, ReFACMAC
# 20, 40 at equal steps and (0 + 0 + 20) / 3, (0 + 0 + 40) / 3 at equal FLOPs: min 20 / 3, max 40.
m = rows.get(("ReFACMAC (K=2)", "equal env steps"), {})
lo_, span = 20 / 3, 40 - 20 / 3
check(m.get("score") == "return, min-max per task" and m.get("gap_recursive", "") == "", "returns: no gap: %r" % m)
check(close(float(m.get("iqm_plain", "nan")), ((10 - lo_) / span + (30 - lo_) / span) / 2), "normalised return IQM")
check(close(float(m.get("poi", "nan")), 0.75), "PoI on returns: 20 > 10, 40 > 10, 40 > 30, 20 < 30")
m = rows.get(("ReFACMAC (K=2)", "equal update FLOPs"), {})
check(close(float(m.get("iqm_recursive", "nan")), ((20 / 3 - lo_) / span + (40 / 3 - lo_) / span) / 2),
      "normalised return at equal FLOPs")
with open(out + "_tasks.csv") as f:
    tasks = list(csv.DictReader(f))
check(len(tasks) == 8 and {t["task"] for t in tasks} >= {"A smax:3m", "B smax:3m"}, "one task per setting and map")
with open(out + "_profiles.csv") as f:
    prof = [x for x in csv.DictReader(f) if x["recursive"] == "ReMAPPO (K=2)" and x["reading"] == "equal env steps"
            and x["learner"] == "recursive" and x["tau"] == "0.5"]
check(len(prof) == 1 and close(float(prof[0]["fraction_above"]), 5 / 6), "profile: 5 of 6 scores above 0.5")
check(os.path.getsize(out + ".png") > 1000, "figure written")
check("| ReMAPPO (K=2) vs MAPPO | equal env steps | 3 (6, 6) |" in r.stdout, "Markdown table: " + r.stdout)
# One run directory under one setting twice is an error.
r = study("aggregate", os.path.join(scratch, "a"), os.path.join(scratch, "a"), "--out", out + "x", "--no-plots")
check(r.returncode != 0 and "both" in r.stderr, "the same runs twice: " + r.stderr)

# A recursive run pairs with the plain runs of its own other settings: recurrent ReFACMAC with recurrent
# FACMAC, not with the feed-forward FACMAC of the same task; ReMADDPG against the others' policy actions
# with MADDPG against them; the level step and its step size are the recursion's own and do not split.
rnn = {"recurrent": "true", "gru_hidden": 64}
make_run("c", "smax:3s5z_vs_3s6z", "facmac", 1, 0, [0, 0.2, 0.2, 0.2, 0.2], 10, rnn, "-rnn")
make_run("c", "smax:3s5z_vs_3s6z", "facmac", 1, 0, [0, 0.9, 0.9, 0.9, 0.9], 10)  # feed-forward: not the pair
make_run("c", "smax:3s5z_vs_3s6z", "refacmac", 2, 0, [0, 0.4, 0.4, 0.4, 0.4], 20,
         dict(rnn, level_step="gradient", level_lr=0.03), "-rnn")
pol = {"maddpg_others": "policy"}
make_run("c", "mujoco:HalfCheetah-2x3", "maddpg", 1, 0, [0, 10, 10, 10, 10], 10, pol, "-policy")
make_run("c", "mujoco:HalfCheetah-2x3", "maddpg", 1, 1, [0, 30, 30, 30, 30], 10, pol, "-policy")
make_run("c", "mujoco:HalfCheetah-2x3", "remaddpg", 2, 0, [0, 20, 20, 20, 20], 20, pol, "-policy")
make_run("c", "mujoco:HalfCheetah-2x3", "remaddpg", 2, 1, [0, 40, 40, 40, 40], 20, pol, "-policy")
make_run("c", "mujoco:HalfCheetah-2x3", "maddpg", 1, 0, [0, 99, 99, 99, 99], 10)  # buffer actions: not the pair
out_c = os.path.join(scratch, "out", "aggc")
r = study("aggregate", "C=" + os.path.join(scratch, "c"), "--out", out_c, "--reps", "2000", "--no-plots")
check(r.returncode == 0, "aggregate of the variants exits 0: " + r.stderr)
with open(out_c + ".csv") as f:
    rows = {(x["recursive"], x["plain"], x["reading"]): x for x in csv.DictReader(f)}
s = rows.get(("ReFACMAC (K=2, GRU 64, gradient level step, eta_look 0.03)", "FACMAC (GRU 64)", "equal env steps"), {})
check(s.get("tasks") == "1" and close(float(s.get("iqm_plain", "nan")), 0.2) and close(float(s.get("poi", "nan")), 1.0),
      "recurrent ReFACMAC against recurrent FACMAC (0.4 > 0.2): %r" % sorted(rows))
s = rows.get(("ReMADDPG (K=2, others' policy actions)", "MADDPG (others' policy actions)", "equal env steps"), {})
check(s.get("runs_plain") == "2" and close(float(s.get("poi", "nan")), 0.75),
      "ReMADDPG against MADDPG, both with the others' policy actions (20 > 10, 40 > 10, 40 > 30): %r" % s)
check(len(rows) == 4, "no pair with the feed-forward FACMAC or MADDPG's buffer actions: %r" % sorted(rows))

# ---- export --format marl-eval -------------------------------------------------------------------
js = os.path.join(scratch, "out", "marl.json")
r = study("export", os.path.join(scratch, "a"), "B=" + os.path.join(scratch, "b"), "--format", "marl-eval",
          "--out", js)
check(r.returncode == 0, "export exits 0: " + r.stderr)
with open(js) as f:
    data = json.load(f)
# marl-eval's README: {environment: {task: {algorithm: {run: {step_i: {step_count: int, metric: [...]},
# absolute_metrics: {metric: [...]}}}}}}; a run may be named by its seed.
check(sorted(data) == ["mujoco", "smax"], "environments: %r" % sorted(data))
check(sorted(data["smax"]) == ["2s3z", "3m", "3m_B"], "tasks, the NAME= setting's suffixed: %r" % sorted(data["smax"]))
check(sorted(data["smax"]["3m"]) == ["MAPPO", "ReMAPPO (K=2)"], "algorithms")
check(all("," not in a for e in data.values() for t in e.values() for a in t), "no comma in an algorithm name")
ok = True
for env, tasks_ in data.items():
    for task, algos in tasks_.items():
        for algo, runs_ in algos.items():
            ok &= sorted(runs_) == ["seed_0", "seed_1"]
            for run, steps in runs_.items():
                names = [s for s in steps if s != "absolute_metrics"]
                ok &= names == ["step_%d" % i for i in range(5)] or sorted(names) == sorted(
                    "step_%d" % i for i in range(5))
                want = {"return", "win_rate"} if env == "smax" else {"return"}
                for sname in names:
                    st = steps[sname]
                    ok &= isinstance(st.get("step_count"), int) and set(st) - {"step_count", "elapsed_time"} == want
                    ok &= all(isinstance(st.get(m), list) and len(st[m]) == 1 for m in want)
                ok &= set(steps.get("absolute_metrics", {})) == want
                ok &= [steps.get("step_%d" % i, {}).get("step_count") for i in range(5)] == [0, 100, 200, 300, 400]
check(ok, "every run: seed_N -> step_0..step_4 (step_count 0..400, one-element metric lists) + absolute_metrics")
run = data["smax"]["2s3z"]["ReMAPPO (K=2)"]["seed_0"]
check(run["step_3"]["win_rate"] == [0.6] and close(run.get("absolute_metrics", {}).get("win_rate", [0])[0], 0.6),
      "values")
check(data["mujoco"]["Hopper-3x1"]["FACMAC"]["seed_1"]["step_2"]["return"] == [30.0], "returns")

if failures:
    print("study_protocol_test: %d failure(s):" % len(failures))
    for f in failures:
        print("  " + f)
    sys.exit(1)
print("study_protocol_test: all checks passed")
