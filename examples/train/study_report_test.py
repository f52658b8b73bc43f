#!/usr/bin/env python3
# Test of tools/study.py: the t quantiles against printed tables, Welch's interval and the seed
# bootstrap against hand derivations, and `report` end to end on synthetic run directories.
# Usage: study_report_test.py path/to/tools/study.py SCRATCH_DIR
# SPDX-License-Identifier: MIT
import csv
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys

tool, scratch = sys.argv[1], sys.argv[2]
shutil.rmtree(scratch, ignore_errors=True)
spec = importlib.util.spec_from_file_location("study", tool)
study = importlib.util.module_from_spec(spec)
spec.loader.exec_module(study)

failures = []


def check(cond, what):
    if not cond:
        failures.append(what)


def close(a, b, tol):
    return abs(a - b) <= tol


# Student t quantiles: df = 1 is the Cauchy distribution, t = tan(pi (p - 1/2)); the others are
# the two-sided 95 % values printed in every t table.
check(close(study.t_quantile(0.975, 1), math.tan(math.pi * 0.475), 1e-6), "t(0.975, 1) = tan(0.475 pi)")
check(close(study.t_quantile(0.975, 2), 4.302653, 1e-5), "t(0.975, 2)")
check(close(study.t_quantile(0.975, 4), 2.776445, 1e-5), "t(0.975, 4)")
check(close(study.t_quantile(0.975, 30), 2.042272, 1e-5), "t(0.975, 30)")
check(close(study.t_quantile(0.5, 7.3), 0.0, 1e-6), "median 0 (the cdf is flat to 1e-16 within 1e-8 of 0)")
check(close(study.t_cdf(-2.776445, 4), 0.025, 1e-6), "t cdf, lower tail")

# Welch: two groups of 3 with sample variance 0.01 each. Welch-Satterthwaite:
# df = (0.01/3 + 0.01/3)^2 / (2 (0.01/3)^2 / 2) = 4, so the half-width is t(0.975, 4) sqrt(0.02/3).
a, b = [0.8, 0.9, 1.0], [0.5, 0.6, 0.7]
d, lo, hi, df = study.welch_interval(a, b)
half = 2.776445 * math.sqrt(0.02 / 3)
check(close(d, 0.3, 1e-12) and close(df, 4.0, 1e-9), "Welch difference and df")
check(close(lo, 0.3 - half, 1e-5) and close(hi, 0.3 + half, 1e-5), "Welch interval")
check(study.verdict(lo, hi) == "better", "interval above 0 -> better")
# Unequal variances and sizes: a = [0.1, 0.5] (var 0.08), b = [0.3, 0.3, 0.6] (var 0.03):
# se^2 = 0.04 + 0.01 = 0.05, df = 0.0025 / (0.04^2 / 1 + 0.01^2 / 2) = 0.0025 / 0.00165.
d, lo, hi, df = study.welch_interval([0.1, 0.5], [0.3, 0.3, 0.6])
check(close(df, 0.0025 / 0.00165, 1e-9), "Welch df, unequal variances")
check(close(d, -0.1, 1e-12), "difference of means")
q = study.t_quantile(0.975, df)
check(close(hi - lo, 2 * q * math.sqrt(0.05), 1e-9), "Welch width")
check(study.verdict(lo, hi) == "inconclusive", "interval covering 0 -> inconclusive")
check(study.verdict(-0.3, -0.1) == "worse", "interval below 0 -> worse")

# Seed bootstrap with 2 seeds a side: a resampled mean of (x1, x2) is x1 or x2 with probability
# 1/4 each and their mean with 1/2, so the smallest difference min(a) - max(b) has probability
# 1/16 = 6.25 % > 2.5 % and is the 2.5th percentile; the largest, max(a) - min(b), the 97.5th.
d, lo, hi = study.bootstrap_interval([0.6, 0.9], [0.5, 0.7])
check(close(lo, 0.6 - 0.7, 1e-12) and close(hi, 0.9 - 0.5, 1e-12), "bootstrap percentiles: %r %r" % (lo, hi))
check(close(d, 0.15, 1e-12), "bootstrap point estimate")
check(study.bootstrap_interval([0.6, 0.9], [0.5, 0.7]) == (d, lo, hi), "bootstrap reproducible")

# report end to end. Columns as remarl-train writes them (update_flops among them).
HEAD = ("env_steps,wall_seconds,gradient_evaluations,eval_win_rate,eval_draw_rate,eval_return,train_return,"
        "actor_loss,critic_loss,entropy,approx_kl,update_flops")


def make_run(algo, k, seed, wins, steps=400, walls=None):
    d = os.path.join(scratch, "runs", "smax-2s3z", algo, "seed-%d" % seed)
    os.makedirs(d)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump({"algo": algo, "k": k, "env": "smax:2s3z", "seed": seed, "steps": steps}, f)
    with open(os.path.join(d, "metrics.csv"), "w") as f:
        f.write(HEAD + "\n")
        for i, y in enumerate(wins):
            w = walls[i] if walls else i
            f.write("%d,%g,%d,%g,0,%g,,,,,,%d\n" % (100 * i, w, 10 * k * i, y, 2 * y, 1000 * k * i))


# Rows at 0, 100, 200, 300, 400 env steps (400 = finished).
make_run("mappo", 1, 0, [0.0, 0.2, 0.5, 0.6, 0.7])
make_run("mappo", 1, 1, [0.0, 0.3, 0.4, 0.5, 0.5])
make_run("mappo", 1, 2, [0.0, 0.1, 0.3, 0.4, 0.6])
make_run("remappo", 2, 0, [0.0, 0.4, 0.8, 0.9, 1.0])
make_run("remappo", 2, 1, [0.0, 0.5, 0.7, 0.9, 0.9])
make_run("remappo", 2, 2, [0.0, 0.3, 0.6])  # in progress: reached 200 env steps


def report(*args):
    return subprocess.run([sys.executable, tool, "report", os.path.join(scratch, "runs"), *args],
                          capture_output=True, text=True)


def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))


out = os.path.join(scratch, "out", "s")
r = report("--out", out, "--final-window", "2")
check(r.returncode == 0, "report exits 0: " + r.stderr)
check(os.path.getsize(out + "_smax-2s3z.png") > 1000, "figure written")
fin = {x["algorithm"]: x for x in rows(out + "_final.csv")}
# MAPPO finals (last 2 evaluations): 0.65, 0.5, 0.5. ReMAPPO: 0.95, 0.9 (seed 2 unfinished).
m = fin["MAPPO"]
check(m["seeds_final"] == "3" and close(float(m["final_mean"]), 0.55, 1e-12), "MAPPO final mean")
check(close(float(m["final_sem"]), math.sqrt(0.015 / 2) / math.sqrt(3), 1e-12), "MAPPO final s.e.")
# Cost per update: 100 env steps per row = 100 / (64 * 128) updates (the defaults), 10·K
# gradient evaluations and 1000·K FLOPs per row.
check(close(float(m["gradient_evaluations_per_update"]), 10 * 64 * 128 / 100, 1e-9), "grads per update, K = 1")
re_ = fin["ReMAPPO (K=2)"]
check(close(float(re_["update_flops_per_update"]), 2000 * 64 * 128 / 100, 1e-6), "FLOPs per update, K = 2")
check(re_["runs"] == "3" and re_["seeds_final"] == "2", "unfinished run left out of the final")
d, lo, hi, _ = study.welch_interval([0.95, 0.9], [0.65, 0.5, 0.5])
check(close(float(re_["diff"]), 0.375, 1e-12), "difference 0.925 - 0.55")
check(close(float(re_["lo"]), lo, 1e-12) and close(float(re_["hi"]), hi, 1e-12), "interval in the CSV")
check(re_["verdict"] == study.verdict(lo, hi) == "better", "verdict in the CSV")
check(study.verdict(0.1, 0.2, score=False) == "higher" and study.verdict(-0.2, -0.1, score=False) == "lower"
      and study.verdict(-0.1, 0.1, score=False) == "inconclusive", "verdicts of a diagnostic column")
check(study.is_score("eval_win_rate") and study.is_score("eval_return") and study.is_score("train_return")
      and not study.is_score("clip_frac_2") and not study.is_score("eval_draw_rate"), "score columns")
check("| smax:2s3z | ReMAPPO (K=2) | 2/3 |" in r.stdout, "Markdown table: " + r.stdout)
# A diagnostic column is compared as higher / lower, never better / worse: ReMAPPO's update FLOPs
# (2000·i at row i against 1000·i: finals over the last 2 rows 7000 against 3500) are higher.
r = report("--out", out + "_flops", "--final-window", "2", "--y", "update_flops", "--no-plots")
check(r.returncode == 0, "report --y update_flops exits 0: " + r.stderr)
fl = {x["algorithm"]: x for x in rows(out + "_flops_final.csv")}
check(close(float(fl["ReMAPPO (K=2)"]["diff"]), 3500.0, 1e-9) and fl["ReMAPPO (K=2)"]["verdict"] == "higher",
      "diagnostic verdict: %r" % fl["ReMAPPO (K=2)"])
# --at 200: every run has reached 200; last 2 evaluations up to 200 steps.
r = report("--out", out + "_at", "--final-window", "2", "--at", "200")
fin = {x["algorithm"]: x for x in rows(out + "_at_final.csv")}
check(close(float(fin["ReMAPPO (K=2)"]["final_mean"]), (0.6 + 0.6 + 0.45) / 3, 1e-12), "--at includes running runs")
check(close(float(fin["MAPPO"]["final_mean"]), (0.35 + 0.35 + 0.2) / 3, 1e-12), "--at MAPPO")
# --at on the gradient axis (10·K per row): 20 gradient evaluations are row 2 for MAPPO, row 1 for
# ReMAPPO (K = 2), with a window of 1: MAPPO 0.5, 0.4, 0.3; ReMAPPO 0.4, 0.5, 0.3.
r = report("--out", out + "_g", "--final-window", "1", "--at", "20", "--at-axis", "gradient_evaluations", "--no-plots")
fin = {x["algorithm"]: x for x in rows(out + "_g_final.csv")}
check(close(float(fin["MAPPO"]["final_mean"]), 0.4, 1e-12), "--at-axis gradient_evaluations, MAPPO")
check(close(float(fin["ReMAPPO (K=2)"]["final_mean"]), 0.4, 1e-12), "--at-axis gradient_evaluations, ReMAPPO")
# Curves: the mean at 200 env steps over the 3 ReMAPPO seeds, and on the FLOP axis.
cur = rows(out + "_curves.csv")
c = [x for x in cur if x["algorithm"] == "ReMAPPO (K=2)" and x["x_axis"] == "env_steps" and float(x["x"]) == 200]
check(len(c) == 1 and close(float(c[0]["eval_win_rate_mean"]), 0.7, 1e-12) and c[0]["seeds"] == "3", "curve at 200")
check(close(float(c[0]["eval_win_rate_sem"]), 0.1 / math.sqrt(3), 1e-12), "curve s.e. at 200")
c = [x for x in cur if x["algorithm"] == "ReMAPPO (K=2)" and x["x_axis"] == "env_steps" and float(x["x"]) == 400]
check(len(c) == 1 and c[0]["seeds"] == "2", "a run in progress contributes only where it logged")
c = [x for x in cur if x["algorithm"] == "MAPPO" and x["x_axis"] == "update_flops" and float(x["x"]) == 2000]
check(len(c) == 1 and close(float(c[0]["eval_win_rate_mean"]), 0.4, 1e-12), "FLOP axis")
# Bootstrap through the CLI.
r = report("--out", out + "_b", "--interval", "bootstrap", "--no-plots")
check(r.returncode == 0 and not os.path.exists(out + "_b_smax-2s3z.png"), "bootstrap, no plots")
check(rows(out + "_b_final.csv")[1]["method"] == "bootstrap", "bootstrap named")
# reach, threshold 0.5: first rows with a win rate >= 0.5, by hand from the tables above:
# MAPPO at 200, 300, 400 env steps; ReMAPPO at 200, 100 and 200 (seed 2 is in progress but got
# there). On the gradient axis (10·K per row): MAPPO 20, 30, 40; ReMAPPO 40, 20, 40.
def reach(*args):
    return subprocess.run([sys.executable, tool, "reach", os.path.join(scratch, "runs"), *args],
                          capture_output=True, text=True)


r = reach("--threshold", "0.5", "--out", out + "_reach")
check(r.returncode == 0, "reach exits 0: " + r.stderr)
rc = {(x["algorithm"], x["axis"]): x for x in rows(out + "_reach_reach.csv")}
m, re_ = rc[("MAPPO", "env_steps")], rc[("ReMAPPO (K=2)", "env_steps")]
check(m["first_values"] == "200 300 400" and close(float(m["first_mean"]), 300, 1e-9), "reach MAPPO: %r" % m)
check(close(float(m["first_sem"]), 100 / math.sqrt(3), 1e-9), "reach s.e.")
check(re_["first_values"] == "200 100 200" and re_["reached"] == "3", "reach ReMAPPO, run in progress counted")
# Welch by hand: means 166.67 and 300, variances 3333.3 and 10000, se^2 = 13333.3 / 3,
# df = se^4 / ((3333.3 / 3)^2 / 2 + (10000 / 3)^2 / 2) = 3.2; t(0.975, 3.2) = 3.0845 (3.18 at df 3).
se2 = (10000.0 / 3 + 10000.0 / 9)
df = se2 ** 2 / (((10000.0 / 9) ** 2 + (10000.0 / 3) ** 2) / 2)
check(close(df, 3.2, 1e-9), "reach df by hand")
q = study.t_quantile(0.975, 3.2)
check(close(float(re_["diff"]), 500.0 / 3 - 300, 1e-9), "reach difference")
check(close(float(re_["lo"]), 500.0 / 3 - 300 - q * math.sqrt(se2), 1e-6), "reach interval")
check(re_["verdict"] == "inconclusive", "reach verdict: %r" % re_["verdict"])
g = rc[("ReMAPPO (K=2)", "gradient_evaluations")]
check(g["first_values"] == "40 20 40" and rc[("MAPPO", "gradient_evaluations")]["first_values"] == "20 30 40",
      "reach on the gradient axis")
# Sooner: threshold 0.3 is reached by ReMAPPO at 100 on every seed, by MAPPO at 200, 100, 200.
r = reach("--threshold", "0.3", "--out", out + "_reach3")
x = {(y["algorithm"], y["axis"]): y for y in rows(out + "_reach3_reach.csv")}[("ReMAPPO (K=2)", "env_steps")]
check(x["first_values"] == "100 100 100", "reach at 0.3: %r" % x)
# MAPPO s.e. 33.3, ReMAPPO 0: df = 2, half-width t(0.975, 2) * 33.3 = 143 > 66.7: inconclusive.
check(x["verdict"] == "inconclusive" and close(float(x["hi"]), -200.0 / 3 + 4.302653 * math.sqrt(10000.0 / 9 * 3 / 3), 1e-3),
      "reach at 0.3, df 2: %r" % x)
# Censored: at 0.95 MAPPO never gets there (finished), ReMAPPO seed 0 at 400, seed 1 never
# (finished), seed 2 not yet (in progress: left out).
r = reach("--threshold", "0.95", "--out", out + "_reach95")
rc = {(x["algorithm"], x["axis"]): x for x in rows(out + "_reach95_reach.csv")}
x = rc[("ReMAPPO (K=2)", "env_steps")]
check(x["reached"] == "1" and x["never"] == "1" and x["verdict"].startswith("n/a"), "censored ReMAPPO: %r" % x)
check(rc[("MAPPO", "env_steps")]["never"] == "0 1 2", "censored MAPPO")
check("(never: seed 0 1 2)" in r.stdout, "censoring in the table: " + r.stdout)
# A decisive case, in its own directory: MAPPO first at 300 on both seeds, ReMAPPO at 100 (no
# spread, so the interval is the point -200): "sooner"; and the baseline swapped: "later".
def write_run(root, env, algo, k, seed, wins, flops=None):
    """A run directory below root with rows at 0, 100, ... env steps (x = row index on the other
    axes; update FLOPs 0, or `flops`)."""
    d = os.path.join(scratch, root, env.replace(":", "-"), algo, "seed-%d" % seed)
    os.makedirs(d)
    with open(os.path.join(d, "config.json"), "w") as f:
        json.dump({"algo": algo, "k": k, "env": env, "seed": seed, "steps": 100 * (len(wins) - 1)}, f)
    with open(os.path.join(d, "metrics.csv"), "w") as f:
        f.write(HEAD + "\n")
        for i, y in enumerate(wins):
            f.write("%d,%d,%d,%g,0,0,,,,,,%d\n" % (100 * i, i, i, y, flops[i] if flops else 0))


for algo, k, hit in [("mappo", 1, 3), ("remappo", 2, 1)]:
    for seed in (0, 1):
        write_run("runs_reach", "smax:3m", algo, k, seed, [1.0 if i >= hit else 0.0 for i in range(5)])
for base, algo, want in [("mappo", "ReMAPPO (K=2)", "sooner"), ("ReMAPPO (K=2)", "MAPPO", "later")]:
    r = subprocess.run([sys.executable, tool, "reach", os.path.join(scratch, "runs_reach"), "--threshold", "0.9",
                        "--baseline", base, "--out", out + "_rd"], capture_output=True, text=True)
    x = {(y["algorithm"], y["axis"]): y for y in rows(out + "_rd_reach.csv")}[(algo, "env_steps")]
    check(x["verdict"] == want and close(float(x["diff"]), -200 if want == "sooner" else 200, 1e-9),
          "reach %s vs %s: %r" % (algo, base, x))
# An axis on which the seeds logged different values (value-based FLOPs: episodes differ in
# length) is interpolated over the range both cover: seed 0 logs FLOPs 0, 10, 20, seed 1 0, 20,
# 40 (win rates 0, 0.5, 1 on both), so at 20 FLOPs seed 0 is at 1.0, seed 1 at 0.5: mean 0.75.
for seed, scale in ((0, 10), (1, 20)):
    write_run("runs_interp", "smax:3m", "qmix", 1, seed, [0.0, 0.5, 1.0], flops=[0, scale, 2 * scale])
r = subprocess.run([sys.executable, tool, "report", os.path.join(scratch, "runs_interp"), "--out", out + "_i",
                    "--no-plots"], capture_output=True, text=True)
cur = [x for x in rows(out + "_i_curves.csv") if x["x_axis"] == "update_flops"]
check(r.returncode == 0 and len(cur) == 101 and float(cur[-1]["x"]) == 20.0, "interpolated FLOP grid: %d" % len(cur))
check(close(float(cur[-1]["eval_win_rate_mean"]), 0.75, 1e-12) and cur[-1]["seeds"] == "2", "interpolated mean")
c = [x for x in rows(out + "_i_curves.csv") if x["x_axis"] == "env_steps"]
check(len(c) == 3, "a shared axis keeps its logged points")
# pick: one environment here; ReMAPPO - MAPPO = 0.925 - 0.55 on it.
r = subprocess.run([sys.executable, tool, "pick", os.path.join(scratch, "runs"), "--final-window", "2"],
                   capture_output=True, text=True)
check(r.returncode == 0 and r.stdout.strip() == "2s3z" and "+0.375" in r.stderr, "pick: " + r.stdout + r.stderr)
# A second environment where ReMAPPO is behind: "worst" picks it, "largest" still 2s3z (0.375 > 0.1).
for algo, k, seed, wins in [("mappo", 1, 0, [0, 0.5, 0.6]), ("mappo", 1, 1, [0, 0.5, 0.6]),
                            ("remappo", 2, 0, [0, 0.4, 0.5]), ("remappo", 2, 1, [0, 0.4, 0.5])]:
    write_run("runs", "smax:5m_vs_6m", algo, k, seed, wins)
for crit, want in [("worst", "5m_vs_6m"), ("largest", "2s3z")]:
    r = subprocess.run([sys.executable, tool, "pick", os.path.join(scratch, "runs"), "--final-window", "1",
                        "--criterion", crit], capture_output=True, text=True)
    check(r.stdout.strip() == want, "pick --criterion %s: %s %s" % (crit, r.stdout, r.stderr))
# Our clip variant is its own group, and a label can be the baseline.
d = os.path.join(scratch, "runs", "smax-2s3z", "variant", "seed-0")
os.makedirs(d)
with open(os.path.join(d, "config.json"), "w") as f:
    json.dump({"algo": "remappo", "k": 2, "env": "smax:2s3z", "seed": 0, "steps": 400, "ratio_clip": "self",
               "factor_clip": 0.2}, f)
with open(os.path.join(d, "metrics.csv"), "w") as f:
    f.write(HEAD + "\n")
    for i, y in enumerate([0.0, 0.1, 0.2, 0.3, 0.4]):
        f.write("%d,%d,%d,%g,0,0,,,,,,0\n" % (100 * i, i, 20 * i, y))
r = report("--out", out + "_v", "--final-window", "1", "--baseline", "ReMAPPO (K=2)", "--no-plots")
fin = {x["algorithm"]: x for x in rows(out + "_v_final.csv")}
v = fin.get("ReMAPPO (K=2, self clip, factor_clip 0.2)", {})
check(v.get("final_mean") == repr(0.4) and v.get("vs") == "ReMAPPO (K=2)", "variant group vs label baseline: %r" % v)
check(fin["ReMAPPO (K=2)"]["seeds_final"] == "2", "eq. 8 group unchanged by the variant run")
check(fin["MAPPO"].get("vs") == "ReMAPPO (K=2)", "MAPPO compared with the label baseline")
shutil.rmtree(os.path.dirname(d))
# The off-policy level step and MADDPG's others' actions make groups of their own (tools/plot.py).
for cfg, want in [({"algo": "refacmac", "k": 2, "level_step": "gradient", "level_lr": 0.03},
                   "ReFACMAC (K=2, gradient level step, eta_look 0.03)"),
                  ({"algo": "refacmac", "k": 2, "level_step": "optimizer", "level_lr": 0.03}, "ReFACMAC (K=2)"),
                  ({"algo": "maddpg", "k": 1, "maddpg_others": "policy"}, "MADDPG (others' policy actions)"),
                  ({"algo": "remaddpg", "k": 2, "maddpg_others": "buffer"}, "ReMADDPG (K=2)"),
                  ({"algo": "facmac", "k": 1, "recurrent": "true", "gru_hidden": 64, "td_lambda": 0.8},
                   "FACMAC (GRU 64, TD(lambda) 0.8)"),
                  ({"algo": "facmac", "k": 1, "recurrent": "true", "gru_hidden": 64, "td_lambda": 0.0},
                   "FACMAC (GRU 64)")]:
    check(study.plot.run_label(cfg) == want, "run_label %r: %r" % (cfg, study.plot.run_label(cfg)))
# A recurrent-actor run is its own group too (remarl-train writes "recurrent": "true").
d = os.path.join(scratch, "runs", "smax-2s3z", "remappo-rnn", "seed-0")
os.makedirs(d)
with open(os.path.join(d, "config.json"), "w") as f:
    json.dump({"algo": "remappo", "k": 2, "env": "smax:2s3z", "seed": 0, "steps": 400, "recurrent": "true",
               "gru_hidden": 64}, f)
with open(os.path.join(d, "metrics.csv"), "w") as f:
    f.write(HEAD + "\n")
    for i, y in enumerate([0.0, 0.1, 0.2, 0.3, 0.6]):
        f.write("%d,%d,%d,%g,0,0,,,,,,0\n" % (100 * i, i, 20 * i, y))
r = report("--out", out + "_r", "--final-window", "1", "--no-plots")
fin = {x["algorithm"]: x for x in rows(out + "_r_final.csv")}
check(fin.get("ReMAPPO (K=2, GRU 64)", {}).get("final_mean") == repr(0.6), "recurrent group: %r" % fin.keys())
check(fin["ReMAPPO (K=2)"]["seeds_final"] == "2", "feed-forward group unchanged by the recurrent run")
shutil.rmtree(os.path.dirname(d))
# A column only some runs log (the health columns of K >= 2): the others are left out; a column
# no run logs is an error naming it.
r = report("--out", out + "_c", "--y", "eval_draw_rate", "--no-plots")
check(r.returncode == 0, "a column every run logs")
r = report("--out", out + "_c", "--y", "clip_frac_2", "--no-plots")
check(r.returncode != 0 and "clip_frac_2" in r.stderr, "a column no run logs: " + r.stderr)
# A directory without runs is an error that says so.
os.makedirs(os.path.join(scratch, "empty"))
r = subprocess.run([sys.executable, tool, "report", os.path.join(scratch, "empty"), "--out", out],
                   capture_output=True, text=True)
check(r.returncode != 0 and "no run directory" in r.stderr, "empty directory error")

# collect: the finished runs only, metrics byte for byte, config with "out" set to "runs".
with open(os.path.join(scratch, "runs", "smax-2s3z", "mappo", "seed-0", "config.json")) as f:
    cfg0 = json.load(f)
cfg0["out"] = "/somewhere/study-runs/item1"
with open(os.path.join(scratch, "runs", "smax-2s3z", "mappo", "seed-0", "config.json"), "w") as f:
    json.dump(cfg0, f)
into = os.path.join(scratch, "collected")
r = subprocess.run([sys.executable, tool, "collect", os.path.join(scratch, "runs"), "--into", into],
                   capture_output=True, text=True)
n_runs = sum("metrics.csv" in f for _, _, f in os.walk(os.path.join(scratch, "runs")))
n_got = sum("metrics.csv" in f for _, _, f in os.walk(into))
check(r.returncode == 0 and n_got == n_runs - 1 and "collected %d finished run(s)" % n_got in r.stdout
      and "; 1 left out" in r.stdout, "collect: %d of %d runs; " % (n_got, n_runs) + r.stdout + r.stderr)
check("remappo/seed-2: not finished" in r.stderr, "collect names the run in progress: " + r.stderr)
check(not os.path.exists(os.path.join(into, "smax-2s3z", "remappo", "seed-2")), "run in progress left out")
with open(os.path.join(into, "smax-2s3z", "mappo", "seed-0", "config.json")) as f:
    got = json.load(f)
check(got == dict(cfg0, out="runs"), "collected config: out = runs, the rest kept")
with open(os.path.join(into, "smax-2s3z", "mappo", "seed-0", "metrics.csv"), "rb") as f:
    a = f.read()
with open(os.path.join(scratch, "runs", "smax-2s3z", "mappo", "seed-0", "metrics.csv"), "rb") as f:
    check(a == f.read(), "collected metrics byte for byte")

# A row with more fields than the header (a corrupt or mixed file) is an error naming the file.
bad = os.path.join(scratch, "ragged", "smax-2s3z", "mappo", "seed-0")
os.makedirs(bad)
with open(os.path.join(bad, "config.json"), "w") as f:
    json.dump({"algo": "mappo", "k": 1, "env": "smax:2s3z", "seed": 0, "steps": 100}, f)
with open(os.path.join(bad, "metrics.csv"), "w") as f:
    f.write("env_steps,eval_win_rate\n0,0\n100,0.5,7\n")
r = subprocess.run([sys.executable, tool, "report", os.path.join(scratch, "ragged"), "--out", out + "_r", "--no-plots"],
                   capture_output=True, text=True)
check(r.returncode != 0 and "row 2 has more fields than the header" in r.stderr and "metrics.csv" in r.stderr,
      "ragged row error: " + r.stderr)

if failures:
    print("study_report_test: %d failure(s):" % len(failures))
    for f in failures:
        print("  " + f)
    sys.exit(1)
print("study_report_test: all checks passed")
