#!/usr/bin/env python3
# tools/study.py — issue 15's comparisons: curves over seeds on three compute axes, final
# differences with confidence intervals and a verdict (matplotlib only for the figures).
# SPDX-License-Identifier: MIT
"""Compare groups of remarl-train runs the way docs/results.md reports them.

  study.py report DIR... --out PREFIX [--y eval_win_rate] [--baseline mappo]
                 [--final-window 3] [--interval welch|bootstrap] [--at ENV_STEPS]
  study.py reach DIR... --threshold 0.99 --out PREFIX [--y eval_win_rate] [--baseline mappo]
                 [--interval welch|bootstrap]
                 how soon each group first reaches the threshold, on every axis (below)
  study.py pick DIR... [--algo remappo --k 2] [--baseline mappo] [--criterion largest|worst]
                 the task where the two differ most (or --algo is worst), for scripts/study.sh
  study.py aggregate [NAME=]DIR... --out PREFIX [--reps 50000] [--no-plots]
                 each recursive learner against its plain one (ReMAPPO / MAPPO, ReFACMAC / FACMAC,
                 ReMADDPG / MADDPG, any K) across every task both ran, with rliable's protocol
                 (tools/protocol.py, numpy): interquartile mean over runs x tasks, probability of
                 improvement, optimality gap (win rates), performance profiles, each with a
                 stratified bootstrap 95 % interval; read at equal env steps and at equal update FLOPs
  study.py export [NAME=]DIR... --format marl-eval --out FILE.json
                 the finished runs as marl-eval's JSON (environment -> task -> algorithm -> seed_N ->
                 step_i {step_count, elapsed_time, return, win_rate}, absolute_metrics)
  study.py collect SRC --into DEST [--exclude REL]...
                 copy every finished run below SRC (its metrics.csv, and its config.json with
                 "out" set to "runs") to the same relative path below DEST, e.g. a study arm
                 into docs/results/<arm>/runs; runs in progress and checkpoints are left out

Finds every run directory (config.json + metrics.csv) below DIR..., groups the runs by
environment and algorithm (label as tools/plot.py: "ReMAPPO (K=2)", "MAPPO", ...), and writes

  PREFIX_<env>.png / .svg  mean +- standard error over seeds of --y against env steps,
                           gradient evaluations, update FLOPs and wall time (four panels);
  PREFIX_curves.csv        the plotted numbers;
  PREFIX_final.csv         per group: the seeds' final values (the mean of each seed's last
                           --final-window evaluations, of finished runs only, or the last
                           ones up to the first evaluation at or beyond --at env steps, so
                           runs in progress can be compared), their mean and s.e., and
                           against the --baseline algorithm on the same environment: the
                           difference of means, its 95 % interval (Welch's t, or a percentile
                           bootstrap over seeds) and a verdict: "better" / "worse" when the
                           interval excludes 0 ("higher" / "lower" for a --y that is not
                           a win rate or a return, such as clip_frac_2), "inconclusive" when it
                           covers 0;

and prints the final table as Markdown. `reach` writes PREFIX_reach.csv and prints, per environment,
group and axis (env steps, gradient evaluations, update FLOPs, wall time), the first logged x at
which each seed's --y is >= --threshold (an evaluation grid of E env steps knows it to within E),
their mean and s.e., and against the baseline the difference with its interval and a verdict
"sooner" / "later" / "inconclusive". A finished seed that never reaches the threshold makes its
group's figure censored: it is listed, and no interval is computed for that group; a run in
progress that has not reached it yet is left out. The standard error is the sample standard deviation
(divisor n - 1) over sqrt(n), as tools/plot.py. Wall-time curves are interpolated onto 101 points
of the range all seeds cover (seeds differ in wall time), and so is any other axis on which the
seeds logged different values (the FLOPs of value-based runs, whose episodes differ in length);
the other axes use the logged points.
"""
import argparse
import csv
import json
import math
import os
import random
import shutil
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import plot  # noqa: E402  (tools/plot.py: run discovery and labels, shared)

AXES = [("env_steps", "environment steps"), ("gradient_evaluations", "gradient evaluations"),
        ("update_flops", "update FLOPs (dense layers)"), ("wall_seconds", "wall time (s)")]


# ---- statistics --------------------------------------------------------------------------------

def mean_sem(vals):
    n = len(vals)
    m = sum(vals) / n
    sem = math.sqrt(sum((v - m) ** 2 for v in vals) / (n - 1) / n) if n > 1 else 0.0
    return m, sem


def _betacf(a, b, x):
    """Continued fraction of the regularised incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 400):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < 1e-15:
            break
    return h


def betainc(a, b, x):
    """I_x(a, b), the regularised incomplete beta function."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def t_cdf(t, df):
    """Student's t distribution function with df (> 0, real) degrees of freedom."""
    tail = 0.5 * betainc(df / 2.0, 0.5, df / (df + t * t))
    return 1.0 - tail if t >= 0 else tail


def t_quantile(p, df):
    """Inverse of t_cdf by bisection (p in (0, 1))."""
    lo, hi = -1e3, 1e3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if t_cdf(mid, df) < p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def welch_interval(a, b, level=0.95):
    """Interval for mean(a) - mean(b): Welch's t with the Welch-Satterthwaite degrees of freedom.
    Needs at least 2 values on each side; returns (diff, lo, hi, df)."""
    na, nb = len(a), len(b)
    ma, mb = sum(a) / na, sum(b) / nb
    va = sum((x - ma) ** 2 for x in a) / (na - 1)
    vb = sum((x - mb) ** 2 for x in b) / (nb - 1)
    se2 = va / na + vb / nb
    d = ma - mb
    if se2 == 0.0:
        return d, d, d, float("inf")
    df = se2 ** 2 / ((va / na) ** 2 / (na - 1) + (vb / nb) ** 2 / (nb - 1))
    q = t_quantile(0.5 + level / 2.0, df)
    half = q * math.sqrt(se2)
    return d, d - half, d + half, df


def bootstrap_interval(a, b, level=0.95, reps=10000, seed=0):
    """Percentile bootstrap of mean(a) - mean(b), resampling the seeds of each group with
    replacement (a fixed RNG seed, so the interval is reproducible)."""
    rng = random.Random(seed)
    diffs = []
    for _ in range(reps):
        ra = [a[rng.randrange(len(a))] for _ in a]
        rb = [b[rng.randrange(len(b))] for _ in b]
        diffs.append(sum(ra) / len(ra) - sum(rb) / len(rb))
    diffs.sort()
    lo_i = int(math.floor((1.0 - level) / 2.0 * reps))
    hi_i = int(math.ceil((1.0 + level) / 2.0 * reps)) - 1
    return sum(a) / len(a) - sum(b) / len(b), diffs[lo_i], diffs[min(hi_i, reps - 1)]


def is_score(y):
    """Whether more of column y is better: win rates and returns (eval_win_rate, eval_return,
    train_return). Diagnostics such as clip_frac_2, max_abs_log_factor_2 or a draw rate are
    neither better nor worse when higher, so their differences are called "higher" / "lower"."""
    return y.endswith("win_rate") or y.endswith("return")


def verdict(lo, hi, score=True):
    if lo > 0:
        return "better" if score else "higher"
    if hi < 0:
        return "worse" if score else "lower"
    return "inconclusive"


# ---- runs --------------------------------------------------------------------------------------

def find_runs(dirs):
    return plot.find_runs(dirs, who="tools/study.py")


def load_run(d, y):
    with open(os.path.join(d, "config.json")) as f:
        cfg = json.load(f)
    with open(os.path.join(d, "metrics.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    if rows and y not in rows[0]:
        return None  # e.g. MAPPO has no clip_frac_2; report() says so when no run has it
    pts = []
    for i, r in enumerate(rows):
        if None in r:
            sys.exit(f"tools/study.py: {os.path.join(d, 'metrics.csv')}: row {i + 1} has more fields than "
                     f"the header ({len(rows[0]) if rows else 0} columns); a corrupt or mixed metrics file")
        if r.get(y, "") == "":
            continue
        pts.append({k: (float(v) if v not in ("", None) else None) for k, v in r.items()})
    steps = float(cfg.get("steps", 0))
    finished = bool(pts) and pts[-1]["env_steps"] >= steps
    return {"dir": d, "cfg": cfg, "pts": pts, "finished": finished, "env": cfg.get("env", "?"),
            "label": plot.run_label(cfg), "algo": cfg.get("algo", "?"), "seed": cfg.get("seed")}


interp = plot.interp  # one linear interpolation for the plots and the tables


def curve(runs, x, y, points=101):
    """Mean, s.e. and seed count of y at common x over the runs that logged x."""
    cs = []
    for r in runs:
        p = [q for q in r["pts"] if q.get(x) is not None]
        if p:
            cs.append(([q[x] for q in p], [q[y] for q in p]))
    if not cs:
        return []
    # Seeds of one setting log the same env steps and gradient evaluations (a run in progress
    # fewer of them); wall time, and the FLOPs of runs whose episodes differ in length (the
    # value-based learners'), differ from seed to seed and are interpolated instead.
    shared = all(set(c[0]) <= set(max(cs, key=lambda c: len(c[0]))[0]) for c in cs)
    if x != "wall_seconds" and shared:
        # Logged points: every x any seed logged; each seed contributes where it logged that x.
        grid = sorted({v for c in cs for v in c[0]})
        out = []
        for g in grid:
            vals = [c[1][c[0].index(g)] for c in cs if g in c[0]]
            m, s = mean_sem(vals)
            out.append((g, m, s, len(vals)))
        return out
    lo = max(c[0][0] for c in cs)
    hi = min(c[0][-1] for c in cs)
    grid = [lo + (hi - lo) * i / (points - 1) for i in range(points)] if hi > lo else [lo]
    out = []
    for g in grid:
        vals = [v for v in (interp(g, c[0], c[1]) for c in cs) if v is not None]
        if vals:
            m, s = mean_sem(vals)
            out.append((g, m, s, len(vals)))
    return out


def final_value(run, y, window, at=None, axis="env_steps"):
    """Mean of y over the run's last `window` evaluations (at or below `at` env steps when given);
    None for an unfinished run without `at`, or when no evaluation qualifies."""
    pts = run["pts"]
    if at is not None:
        # Evaluations land just after multiples of eval_every: up to the first one at or beyond `at`.
        reach = [i for i, p in enumerate(pts) if p.get(axis) is not None and p[axis] >= at]
        if not reach:
            return None  # the run has not reached `at` yet
        pts = pts[:reach[0] + 1]
    elif not run["finished"]:
        return None
    last = pts[-window:]
    return sum(p[y] for p in last) / len(last) if last else None


def load_runs(args):
    """Every run below args.dirs that logs args.y (an error naming the column when none does)."""
    runs = [r for r in (load_run(d, args.y) for d in find_runs(args.dirs)) if r is not None]
    if not runs:
        sys.exit("tools/study.py: no run below %s logs the column '%s'" % (", ".join(args.dirs), args.y))
    return runs


def groups_of(runs, env):
    """The runs of one environment by group label."""
    groups = {}
    for r in runs:
        if r["env"] == env:
            groups.setdefault(r["label"], []).append(r)
    return groups


def baseline_of(groups, baseline):
    """The baseline group: a group label ("ReMAPPO (K=2)"), else an algorithm name ("mappo"); or None."""
    base = [l for l in groups if l == baseline] or [l for l, rs in groups.items() if rs[0]["algo"] == baseline]
    return base[0] if base else None


def difference(a, b, method):
    """mean(a) - mean(b) and its 95 % interval by `method` (welch or bootstrap): (d, lo, hi)."""
    if method == "welch":
        d, lo, hi, _ = welch_interval(a, b)
        return d, lo, hi
    return bootstrap_interval(a, b)


def write_rows(path, cols, rows):
    """A CSV of dict rows (floats as repr, so they read back exactly)."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def report(args):
    runs = load_runs(args)
    envs = sorted({r["env"] for r in runs})
    base_label = None
    finals = []
    curves_out = []
    plt = None if args.no_plots else pyplot()
    for env in envs:
        groups = groups_of(runs, env)
        if plt is not None:
            fig, axes = plt.subplots(1, len(AXES), figsize=(5 * len(AXES), 4), sharey=True)
            colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
        for gi, (label, rs) in enumerate(sorted(groups.items())):
            for ai, (x, xname) in enumerate(AXES):
                c = curve(rs, x, args.y)
                curves_out += [(env, label, x, g, m, s, n) for g, m, s, n in c]
                if plt is not None and c:
                    col = colours[gi % len(colours)]
                    ax = axes[ai]
                    ax.plot([p[0] for p in c], [p[1] for p in c], color=col,
                            label="%s, %d seed%s" % (label, len(rs), "s" if len(rs) > 1 else ""))
                    ax.fill_between([p[0] for p in c], [p[1] - p[2] for p in c], [p[1] + p[2] for p in c],
                                    color=col, alpha=0.25, linewidth=0)
                    ax.set_xlabel(xname)
        if plt is not None:
            for ai, (x, xname) in enumerate(AXES):
                if not axes[ai].lines:
                    axes[ai].set_xlabel(xname)
                    axes[ai].text(0.5, 0.5, "not logged by these runs", ha="center", transform=axes[ai].transAxes)
            axes[0].set_ylabel(args.y.replace("_", " ") + " (mean +- s.e. over seeds)")
            for ax in axes:
                ax.grid(alpha=0.3)
                if args.y.endswith("_rate"):
                    ax.set_ylim(-0.02, 1.02)
            axes[0].legend(loc="best", fontsize=8)
            fig.suptitle(env)
            fig.tight_layout()
            name = "%s_%s" % (args.out, env.replace(":", "-"))
            os.makedirs(os.path.dirname(os.path.abspath(name)), exist_ok=True)
            for ext in ("png", "svg"):
                fig.savefig("%s.%s" % (name, ext), dpi=100)
            plt.close(fig)
            print("tools/study.py: wrote %s.png/.svg" % name, file=sys.stderr)
        # Finals and the comparison with the baseline algorithm on this environment.
        vals = {}
        for label, rs in groups.items():
            v = [(r["seed"], final_value(r, args.y, args.final_window, args.at, args.at_axis)) for r in rs]
            vals[label] = ([x for _, x in v if x is not None], len(rs), sorted(r["seed"] for r in rs))
        base_label = baseline_of(groups, args.baseline)
        for label in sorted(groups):
            v, n_runs, seeds = vals[label]
            row = {"env": env, "algorithm": label, "runs": n_runs, "seeds_final": len(v),
                   "final_values": " ".join("%.4f" % x for x in v)}
            # Cost per update (issue 15 item 3: gradient evaluations per update for each K), from
            # the last row of the group's first run: counter / (env steps / steps per update).
            r0 = groups[label][0]
            per_update = float(r0["cfg"].get("num_envs", 64)) * float(r0["cfg"].get("rollout_length", 128))
            last = r0["pts"][-1] if r0["pts"] else None
            if last and last["env_steps"] > 0:
                updates = last["env_steps"] / per_update
                for col in ("gradient_evaluations", "update_flops"):
                    if last.get(col) is not None:
                        row[col + "_per_update"] = last[col] / updates
            if v:
                m, s = mean_sem(v)
                row.update(final_mean=m, final_sem=s)
            if base_label and label != base_label and v:
                bv = vals[base_label][0]
                row["vs"] = base_label
                if len(v) >= 2 and len(bv) >= 2:
                    d, lo, hi = difference(v, bv, args.interval)
                    row.update(diff=d, lo=lo, hi=hi, method=args.interval,
                               verdict=verdict(lo, hi, is_score(args.y)))
                else:
                    row.update(verdict="n/a (fewer than 2 seeds on a side)")
            finals.append(row)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out + "_curves.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env", "algorithm", "x_axis", "x", args.y + "_mean", args.y + "_sem", "seeds"])
        for r in curves_out:
            w.writerow([r[0], r[1], r[2], repr(r[3]), repr(r[4]), repr(r[5]), r[6]])
    cols = ["env", "algorithm", "runs", "seeds_final", "final_values", "final_mean", "final_sem", "vs", "diff",
            "lo", "hi", "method", "verdict", "gradient_evaluations_per_update", "update_flops_per_update"]
    write_rows(args.out + "_final.csv", cols, finals)
    what = ("mean of each seed's last %d evaluations" % args.final_window) + (
        " up to the first at or beyond %g %s" % (args.at, args.at_axis) if args.at else " (finished runs)")
    print("| env | algorithm | seeds | %s: mean +- s.e. | difference vs baseline [95 %% interval] | verdict |"
          % args.y)
    print("|---|---|---|---|---|---|")
    for r in finals:
        fm = "%.3f +- %.3f" % (r["final_mean"], r["final_sem"]) if "final_mean" in r else "running"
        df = "%+.3f [%+.3f, %+.3f]" % (r["diff"], r["lo"], r["hi"]) if "diff" in r else ""
        print("| %s | %s | %d/%d | %s | %s | %s |" % (r["env"], r["algorithm"], r["seeds_final"], r["runs"], fm, df,
                                                     r.get("verdict", "")))
    print("(final value = %s)" % what)


def first_reach(run, y, threshold, axis):
    """The first logged value of `axis` at which y >= threshold; None if the run never got there."""
    for p in run["pts"]:
        if p.get(axis) is not None and p[y] is not None and p[y] >= threshold:
            return p[axis]
    return None


def reach(args):
    runs = load_runs(args)
    out = []
    for env in sorted({r["env"] for r in runs}):
        groups = groups_of(runs, env)
        base_label = baseline_of(groups, args.baseline)
        for axis, _ in AXES:
            firsts = {}
            for label, rs in groups.items():
                got, never = [], []
                for r in sorted(rs, key=lambda r: r["seed"]):
                    x = first_reach(r, args.y, args.threshold, axis)
                    if x is not None:
                        got.append(x)
                    elif r["finished"]:
                        never.append(r["seed"])
                firsts[label] = (got, never, len(rs))
            for label in sorted(groups):
                got, never, n = firsts[label]
                row = {"env": env, "algorithm": label, "axis": axis, "threshold": args.threshold, "runs": n,
                       "reached": len(got), "never": " ".join(str(s) for s in never),
                       "first_values": " ".join("%.6g" % x for x in got)}
                if got:
                    m, se = mean_sem(got)
                    row.update(first_mean=m, first_sem=se)
                if base_label and label != base_label:
                    bgot, bnever, _ = firsts[base_label]
                    row["vs"] = base_label
                    if never or bnever:
                        row["verdict"] = "n/a (seeds that never reached it: censored)"
                    elif len(got) >= 2 and len(bgot) >= 2:
                        d, lo, hi = difference(got, bgot, args.interval)
                        v = {"better": "later", "worse": "sooner"}.get(verdict(lo, hi), "inconclusive")
                        row.update(diff=d, lo=lo, hi=hi, method=args.interval, verdict=v)
                    else:
                        row["verdict"] = "n/a (fewer than 2 seeds on a side)"
                out.append(row)
    cols = ["env", "algorithm", "axis", "threshold", "runs", "reached", "never", "first_values", "first_mean",
            "first_sem", "vs", "diff", "lo", "hi", "method", "verdict"]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_rows(args.out + "_reach.csv", cols, out)
    print("| env | algorithm | axis | reached | first %s >= %g: mean +- s.e. | difference vs baseline "
          "[95 %% interval] | verdict |" % (args.y, args.threshold))
    print("|---|---|---|---|---|---|---|")
    for r in out:
        fm = "%.4g +- %.2g" % (r["first_mean"], r["first_sem"]) if "first_mean" in r else "—"
        df = "%+.4g [%+.4g, %+.4g]" % (r["diff"], r["lo"], r["hi"]) if "diff" in r else ""
        nv = " (never: seed %s)" % r["never"] if r["never"] else ""
        print("| %s | %s | %s | %d/%d%s | %s | %s | %s |" % (r["env"], r["algorithm"], r["axis"], r["reached"],
                                                          r["runs"], nv, fm, df, r.get("verdict", "")))


def pick(args):
    """Prints the task (the part after "family:") of the environment where the --algo group's
    final mean minus the --baseline group's is largest in absolute value (--criterion largest),
    or most negative (--criterion worst). Only environments where both have finished seeds count."""
    runs = [r for r in (load_run(d, args.y) for d in find_runs(args.dirs)) if r is not None]
    best = None
    for env in sorted({r["env"] for r in runs}):
        def finals(algo):
            return [v for v in (final_value(r, args.y, args.final_window) for r in runs
                                if r["env"] == env and r["algo"] == algo and int(r["cfg"].get("k", 1)) == (
                                    args.k if algo == args.algo else 1)) if v is not None]
        a, b = finals(args.algo), finals(args.baseline)
        if not a or not b:
            continue
        d = sum(a) / len(a) - sum(b) / len(b)
        key = abs(d) if args.criterion == "largest" else -d
        if best is None or key > best[0]:
            best = (key, env, d)
    if best is None:
        sys.exit("tools/study.py pick: no environment with finished runs of both %s and %s" % (args.algo, args.baseline))
    print(best[1].split(":", 1)[-1])
    print("tools/study.py pick: %s (%s - %s = %+.3f)" % (best[1], args.algo, args.baseline, best[2]), file=sys.stderr)


def collect(args):
    """Copy the finished runs below args.src into args.into (the run data docs/results/ commits)."""
    src = os.path.abspath(args.src)
    copied = skipped = 0
    for d in find_runs([src]):
        run = load_run(d, "env_steps")
        rel = os.path.relpath(d, src)
        if any(rel == e or rel.startswith(e.rstrip("/") + "/") for e in args.exclude):
            continue
        if run is None or not run["finished"]:
            print(f"tools/study.py: {rel}: not finished, left out", file=sys.stderr)
            skipped += 1
            continue
        dest = os.path.join(args.into, rel)
        os.makedirs(dest, exist_ok=True)
        cfg = dict(run["cfg"], out="runs")  # no machine's path in the committed copy
        # Each file written beside its destination and renamed over it: never half a copy.
        with open(os.path.join(dest, "config.json.tmp"), "w") as f:
            json.dump(cfg, f, indent=2, sort_keys=True)
            f.write("\n")
        shutil.copyfile(os.path.join(d, "metrics.csv"), os.path.join(dest, "metrics.csv.tmp"))
        for name in ("config.json", "metrics.csv"):
            os.replace(os.path.join(dest, name + ".tmp"), os.path.join(dest, name))
        copied += 1
    print(f"tools/study.py: collected {copied} finished run(s) into {args.into}; {skipped} left out")


# ---- the aggregate protocol (rliable, marl-eval; tools/protocol.py) --------------------------------

PLAIN_OF = {"remappo": "mappo", "refacmac": "facmac", "remaddpg": "maddpg"}  # recursive -> plain algo
# Settings that only the recursion has (levels, the level step, eq. 8's clip variant): the plain learner a
# recursive run is compared with has the run's other settings (recurrent agents, MADDPG's others) and none
# of these.
RECURSION_ONLY = ("k", "level_step", "level_lr", "level_inner_steps", "ratio_clip", "factor_clip")


def plain_label(cfg):
    """The label of the plain learner that a recursive run's config pairs with, or None: "FACMAC (GRU 64)"
    for a recurrent ReFACMAC run, "MADDPG (others' policy actions)" for ReMADDPG with those others."""
    plain_algo = PLAIN_OF.get(cfg.get("algo"))
    if not plain_algo:
        return None
    plain = {key: v for key, v in cfg.items() if key not in RECURSION_ONLY}
    plain["algo"] = plain_algo
    return plot.run_label(plain)


def named_dirs(specs):
    """[NAME=]DIR arguments -> [(name, dir)]: the runs below DIR belong to setting NAME (the DIR
    itself when no name is given), so that one map run under two settings makes two tasks."""
    out = []
    for s in specs:
        name, sep, d = s.partition("=")
        out.append((name, d) if sep and not os.path.isdir(s) else (s, s))
    return out


def score_column(env):
    """The score of a task: the win rate on SMAX, the test return elsewhere (MuJoCo)."""
    return "eval_win_rate" if env.startswith("smax:") else "eval_return"


def load_settings(specs):
    """Every run below the [NAME=]DIR arguments, loaded with its task's score column, with
    run["setting"] set; exits when one run directory is named twice."""
    runs, seen = [], {}
    for name, d in named_dirs(specs):
        for rd in find_runs([d]):
            with open(os.path.join(rd, "config.json")) as f:
                env = json.load(f).get("env", "?")
            r = load_run(rd, score_column(env))
            if r is None:
                continue
            key = (name, r["env"], r["label"], r["seed"])
            if key in seen:
                sys.exit("tools/study.py: %s and %s are both %s seed %s on %s in setting '%s'; give the "
                         "directories different NAME= settings" % (seen[key], rd, r["label"], r["seed"], r["env"], name))
            seen[key] = rd
            r["setting"] = name
            runs.append(r)
    if not runs:
        sys.exit("tools/study.py: no runs below %s" % ", ".join(specs))
    return runs


def value_at(run, axis, at):
    """The logged `axis` value of the run's row at the first evaluation at or beyond `at` env steps."""
    for p in run["pts"]:
        if p["env_steps"] >= at:
            return p.get(axis)
    return None


def pair_readings(runs):
    """{(recursive label, plain label): {"steps": [...], "flops": [...]}}, one entry per task (setting,
    env) where both have runs: (task, recursive finals, plain finals, note). At equal env steps both
    are read at the smaller budget of the two (the mean of the last 3 evaluations up to it); at equal
    update FLOPs the plain learner is read there too, and the recursive one at the plain one's mean
    update_flops at that point (tasks whose runs do not log update_flops are left out)."""
    tasks = {}
    for r in runs:
        tasks.setdefault((r["setting"], r["env"]), {}).setdefault(r["label"], []).append(r)
    out = {}
    for (setting, env), groups in sorted(tasks.items()):
        y = score_column(env)
        for label, rs in sorted(groups.items()):
            plain = plain_label(rs[0]["cfg"])
            if plain not in groups:
                continue
            ps = groups[plain]
            budget = min(float(r["cfg"].get("steps", 0)) for r in rs + ps)
            rec_v = [v for v in (final_value(r, y, 3, budget) for r in rs) if v is not None]
            plain_v = [v for v in (final_value(r, y, 3, budget) for r in ps) if v is not None]
            if not rec_v or not plain_v:
                continue
            task = "%s %s" % (setting, env)
            entry = out.setdefault((label, plain), {"steps": [], "flops": [], "y": set()})
            entry["y"].add(y)
            entry["steps"].append((task, rec_v, plain_v, "at %g env steps" % budget))
            fl = [value_at(r, "update_flops", budget) for r in ps]
            if any(v is None for v in fl):
                continue
            flops = sum(fl) / len(fl)
            rec_f = [v for v in (final_value(r, y, 3, flops, "update_flops") for r in rs) if v is not None]
            if rec_f:
                entry["flops"].append((task, rec_f, plain_v, "at %.4g update FLOPs" % flops))
    return out


def normalise_returns(entry):
    """Scores in [0, 1]: win rates as they are; returns min-max normalised per task over every run of
    both learners at both readings (marl-eval normalises returns per task over the algorithms too),
    so that the plain learner's scores are the same at both readings."""
    if entry["y"] == {"eval_win_rate"}:
        return
    for i, (task, a, b, note) in enumerate(entry["steps"]):
        other = [t for t in entry["flops"] if t[0] == task]
        vals = a + b + [v for t in other for v in t[1]]
        lo, hi = min(vals), max(vals)
        f = lambda vs: [(v - lo) / ((hi - lo) or 1.0) for v in vs]  # noqa: E731
        entry["steps"][i] = (task, f(a), f(b), note)
        for j, t in enumerate(entry["flops"]):
            if t[0] == task:
                entry["flops"][j] = (task, f(t[1]), f(t[2]), t[3])


def aggregate(args):
    import protocol  # numpy (tools/protocol.py); the other commands do not need it
    runs = load_settings(args.dirs)
    rows, task_rows, prof_rows = [], [], []
    taus = [i / 20 for i in range(21)]
    for (rec, plain), entry in sorted(pair_readings(runs).items()):
        win = entry["y"] == {"eval_win_rate"}
        normalise_returns(entry)
        for reading in ("steps", "flops"):
            tasks = entry[reading]
            if not tasks:
                continue
            x, y = [t[1] for t in tasks], [t[2] for t in tasks]
            row = {"recursive": rec, "plain": plain, "reading": "equal env steps" if reading == "steps" else
                   "equal update FLOPs", "score": "win rate" if win else "return, min-max per task",
                   "tasks": len(tasks), "runs_recursive": sum(map(len, x)), "runs_plain": sum(map(len, y))}
            for name, table in (("recursive", x), ("plain", y)):
                row["iqm_" + name], row["iqm_%s_lo" % name], row["iqm_%s_hi" % name] = map(
                    float, protocol.stratified_bootstrap(protocol.iqm, [table], reps=args.reps))
                if win:
                    row["gap_" + name], row["gap_%s_lo" % name], row["gap_%s_hi" % name] = map(
                        float, protocol.stratified_bootstrap(protocol.optimality_gap, [table], reps=args.reps))
                p, lo, hi = protocol.stratified_bootstrap(protocol.score_profile, [table], reps=2000, taus=taus)
                prof_rows += [{"recursive": rec, "plain": plain, "reading": row["reading"], "learner": name,
                               "tau": t, "fraction_above": float(a), "lo": float(b), "hi": float(c)}
                              for t, a, b, c in zip(taus, p, lo, hi)]
            row["poi"], row["poi_lo"], row["poi_hi"] = map(
                float, protocol.stratified_bootstrap(protocol.probability_of_improvement, [x, y], reps=args.reps))
            row["task_list"] = "; ".join(t[0] for t in tasks)
            rows.append(row)
            task_rows += [{"recursive": rec, "plain": plain, "reading": row["reading"], "task": t, "read": note,
                           "recursive_scores": " ".join("%.4f" % v for v in a),
                           "plain_scores": " ".join("%.4f" % v for v in b)} for t, a, b, note in tasks]
    if not rows:
        sys.exit("tools/study.py aggregate: no task with runs of a recursive learner and its plain one")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    cols = ["recursive", "plain", "reading", "score", "tasks", "runs_recursive", "runs_plain"]
    cols += [c % n for n in ("recursive", "plain") for c in ("iqm_%s", "iqm_%s_lo", "iqm_%s_hi")]
    cols += ["poi", "poi_lo", "poi_hi"]
    cols += [c % n for n in ("recursive", "plain") for c in ("gap_%s", "gap_%s_lo", "gap_%s_hi")]
    write_rows(args.out + ".csv", cols + ["task_list"], rows)
    write_rows(args.out + "_tasks.csv", ["recursive", "plain", "reading", "task", "read", "recursive_scores",
                                         "plain_scores"], task_rows)
    write_rows(args.out + "_profiles.csv", ["recursive", "plain", "reading", "learner", "tau", "fraction_above",
                                            "lo", "hi"], prof_rows)
    print("| recursive vs plain | reading | tasks (runs) | IQM recursive [95 %] | IQM plain [95 %] | "
          "P(recursive > plain) [95 %] |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print("| %s vs %s | %s | %d (%d, %d) | %.3f [%.3f, %.3f] | %.3f [%.3f, %.3f] | %.2f [%.2f, %.2f] |" % (
            r["recursive"], r["plain"], r["reading"], r["tasks"], r["runs_recursive"], r["runs_plain"],
            r["iqm_recursive"], r["iqm_recursive_lo"], r["iqm_recursive_hi"], r["iqm_plain"], r["iqm_plain_lo"],
            r["iqm_plain_hi"], r["poi"], r["poi_lo"], r["poi_hi"]))
    if not args.no_plots:
        aggregate_figure(rows, args.out + ".png")


def aggregate_figure(rows, path):
    plt = pyplot()
    order = ["MAPPO", "FACMAC", "MADDPG"]  # K = 2 pairs first, top down
    pairs = sorted({(r["recursive"], r["plain"]) for r in rows}, reverse=True,
                   key=lambda p: ("K=2)" not in p[0], order.index(p[1]) if p[1] in order else 9, p[0]))
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.55 * len(pairs) + 1.6), sharey=True)
    styles = {"equal env steps": ("o", -0.15, "C0"), "equal update FLOPs": ("s", 0.15, "C3")}
    for r in rows:
        i = pairs.index((r["recursive"], r["plain"]))
        m, off, col = styles[r["reading"]]
        for what, dy, fill in (("recursive", off, col), ("plain", off, "none")):
            v, lo, hi = r["iqm_" + what], r["iqm_%s_lo" % what], r["iqm_%s_hi" % what]
            axes[0].errorbar([v], [i + dy], xerr=[[v - lo], [hi - v]], fmt=m, color=col, mfc=fill, capsize=2)
        axes[1].errorbar([r["poi"]], [i + off], xerr=[[r["poi"] - r["poi_lo"]], [r["poi_hi"] - r["poi"]]],
                         fmt=m, color=col, capsize=2, label=r["reading"])
    names = []
    for rec, plain in pairs:
        t = [r["tasks"] for r in rows if (r["recursive"], r["plain"]) == (rec, plain) and r["reading"] == "equal env steps"]
        names.append("%s vs %s\n(%s task%s)" % (rec, plain, t[0] if t else "?", "" if t == [1] else "s"))
    axes[0].set_yticks(range(len(pairs)))
    axes[0].set_yticklabels(names, fontsize=8)
    axes[0].set_xlabel("IQM over runs x tasks, 95 % stratified bootstrap\n(filled: recursive, open: plain; "
                       "win rate, or return min-max per task)", fontsize=8)
    axes[1].axvline(0.5, color="grey", lw=0.8, ls="--")
    axes[1].set_xlim(0, 1)
    axes[1].set_xlabel("P(recursive > plain), Mann-Whitney per task, mean over tasks", fontsize=8)
    handles, labels = axes[1].get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    axes[1].legend(uniq.values(), uniq.keys(), fontsize=8, loc="lower right")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    print("tools/study.py: wrote %s" % path, file=sys.stderr)


def export(args):
    """marl-eval's JSON (its README's "Data Structure for Raw Experiment data"): environment ->
    task -> algorithm -> run -> step_i {step_count, elapsed_time, metric: [value]} and
    absolute_metrics {metric: [value]}."""
    data = {}
    left = 0
    for r in load_settings(args.dirs):
        if not r["finished"]:
            left += 1
            continue
        family, _, task = r["env"].partition(":")
        if r["setting"] not in args.dirs:  # a NAME= setting: its tasks carry the name
            task = "%s_%s" % (task, r["setting"])
        metrics = [("return", "eval_return")] + ([("win_rate", "eval_win_rate")] if family == "smax" else [])
        run = {}
        evals = [p for p in r["pts"] if all(p.get(c) is not None for _, c in metrics)]
        for i, p in enumerate(evals):
            step = {"step_count": int(p["env_steps"])}
            if p.get("wall_seconds") is not None:
                step["elapsed_time"] = p["wall_seconds"]
            step.update({m: [p[c]] for m, c in metrics})
            run["step_%d" % i] = step
        # Not marl-eval's absolute metric (the best policy evaluated again on 10x the episodes):
        # remarl keeps no such evaluation, so this is the run's final value as docs/results.md reads it.
        run["absolute_metrics"] = {m: [sum(p[c] for p in evals[-3:]) / len(evals[-3:])] for m, c in metrics}
        data.setdefault(family, {}).setdefault(task, {}).setdefault(r["label"], {})["seed_%s" % r["seed"]] = run
    if left:
        print("tools/study.py export: %d run(s) in progress left out" % left, file=sys.stderr)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(data, f, indent=1, sort_keys=True)
        f.write("\n")
    print("tools/study.py: wrote %s" % args.out, file=sys.stderr)


def pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        return plt
    except ImportError:
        sys.exit("tools/study.py: matplotlib is missing (apt-get install python3-matplotlib), or use --no-plots")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("report", help="curves, finals, intervals and verdicts")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--out", required=True, help="output prefix")
    p.add_argument("--y", default="eval_win_rate")
    p.add_argument("--baseline", default="mappo",
                   help="what the others are compared with: a group label such as 'ReMAPPO (K=2)', or an algorithm")
    p.add_argument("--final-window", type=int, default=3, help="evaluations averaged per seed for its final value")
    p.add_argument("--interval", choices=["welch", "bootstrap"], default="welch")
    p.add_argument("--at", type=float, default=None,
                   help="compare at this many env steps (runs in progress that reached it count)")
    p.add_argument("--at-axis", default="env_steps", choices=[a for a, _ in AXES],
                   help="the column --at refers to (e.g. gradient_evaluations: compare at equal compute)")
    p.add_argument("--no-plots", action="store_true", help="write only the CSVs and the table")
    p.set_defaults(func=report)
    p = sub.add_parser("reach", help="how soon each group first reaches a threshold, with intervals")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--threshold", type=float, required=True, help="first evaluation with --y >= this")
    p.add_argument("--out", required=True, help="output prefix (writes PREFIX_reach.csv)")
    p.add_argument("--y", default="eval_win_rate")
    p.add_argument("--baseline", default="mappo", help="algorithm name or group label to compare against")
    p.add_argument("--interval", choices=["welch", "bootstrap"], default="welch")
    p.set_defaults(func=reach, final_window=1)
    p = sub.add_parser("pick", help="the environment where --algo and --baseline differ most (or --algo is worst)")
    p.add_argument("dirs", nargs="+")
    p.add_argument("--algo", default="remappo")
    p.add_argument("--k", type=int, default=2)
    p.add_argument("--baseline", default="mappo")
    p.add_argument("--criterion", choices=["largest", "worst"], default="largest")
    p.add_argument("--y", default="eval_win_rate")
    p.add_argument("--final-window", type=int, default=3)
    p.set_defaults(func=pick)
    p = sub.add_parser("collect", help="copy the finished runs of a study arm (metrics + config) elsewhere")
    p.add_argument("src")
    p.add_argument("--into", required=True, help="destination directory, e.g. docs/results/<arm>/runs")
    p.add_argument("--exclude", action="append", default=[], metavar="REL",
                   help="leave out the runs below this path relative to SRC (repeatable)")
    p.set_defaults(func=collect, final_window=1)
    p = sub.add_parser("aggregate", help="IQM, probability of improvement, profiles of each recursive learner "
                                         "against its plain one across tasks (rliable's protocol)")
    p.add_argument("dirs", nargs="+", metavar="[NAME=]DIR", help="runs; NAME= names their setting (default: DIR)")
    p.add_argument("--out", required=True, help="output prefix: PREFIX.csv, _tasks.csv, _profiles.csv, .png")
    p.add_argument("--reps", type=int, default=50000, help="bootstrap replicates (rliable's default)")
    p.add_argument("--no-plots", action="store_true")
    p.set_defaults(func=aggregate, final_window=3)
    p = sub.add_parser("export", help="write runs as another tool's input (marl-eval's JSON)")
    p.add_argument("dirs", nargs="+", metavar="[NAME=]DIR", help="runs; NAME= appends _NAME to their task names")
    p.add_argument("--format", choices=["marl-eval"], required=True)
    p.add_argument("--out", required=True, help="the JSON file")
    p.set_defaults(func=export, final_window=3)
    args = parser.parse_args(argv)
    if args.final_window < 1:
        parser.error("--final-window must be >= 1")
    args.func(args)


if __name__ == "__main__":
    main()
