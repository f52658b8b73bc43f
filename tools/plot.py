#!/usr/bin/env python3
# tools/plot.py — plots for remarl's example programs (matplotlib from Debian's python3-matplotlib).
# SPDX-License-Identifier: MIT
"""Plot the CSV files written by remarl's programs.

Subcommands:
  meetup DIR   the Meet-up figures from `meetup --out DIR` (trajectories.csv, levels.csv,
               contour.csv, meta.csv): fig7b_trajectories.png (paper Figure 7b),
               fig6_levels.png (paper Figure 6), ne_distance.png (recursive vs plain) and, when
               schemes.csv is there, fig7_schemes.png (simultaneous / sequential / recursive).
  runs DIR...  learning curves of remarl-train run directories (several seeds of several
               algorithms): mean +- standard error over seeds of --y against --x, one line per
               algorithm (paper Figure 2), written as PNG and SVG (and the numbers as CSV).
"""
import argparse
import csv
import math
import os
import sys


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        return plt
    except ImportError:
        sys.exit("tools/plot.py: matplotlib is missing (apt-get install python3-matplotlib)")


def level_colours(plt, n):
    # Darker for higher k, as the paper's Figure 7b.
    cmap = plt.get_cmap("Reds")
    return [cmap(0.35 + 0.65 * i / max(1, n - 1)) for i in range(n)]


def plot_meetup(args):
    plt = pyplot()
    d = args.dir
    meta = {r["key"]: float(r["value"]) for r in read_csv(os.path.join(d, "meta.csv"))}
    traj = read_csv(os.path.join(d, "trajectories.csv"))
    levels = read_csv(os.path.join(d, "levels.csv"))
    grid = read_csv(os.path.join(d, "contour.csv"))
    ks = sorted({int(r["k"]) for r in traj})
    runs = {k: [r for r in traj if int(r["k"]) == k] for k in ks}
    colours = level_colours(plt, len(ks))
    title = "eta = %g, momentum = %g" % (meta["lr"], meta["momentum"])

    # Figure 7b: parameter trajectories over the contour of J1 + J2.
    t1 = sorted({float(r["theta1"]) for r in grid})
    t2 = sorted({float(r["theta2"]) for r in grid})
    index = {(float(r["theta1"]), float(r["theta2"])): float(r["j"]) for r in grid}
    z = [[index[(a, b)] for a in t1] for b in t2]
    fig, ax = plt.subplots(figsize=(7.5, 6))
    cs = ax.contourf(t1, t2, z, levels=30, cmap="viridis")
    ax.contour(t1, t2, z, levels=15, colors="k", linewidths=0.3, alpha=0.5)
    fig.colorbar(cs, ax=ax, label="J1 + J2")
    for k, c in zip(ks, colours):
        xs = [float(r["theta1"]) for r in runs[k]]
        ys = [float(r["theta2"]) for r in runs[k]]
        ax.plot(xs, ys, "-o", color=c, ms=3, lw=1.2, label="k = %d%s" % (k, " (plain)" if k == 1 else ""))
    # The equilibrium's copy (angles are unwrapped) nearest to where the runs end.
    end = runs[ks[0]][-1]
    ne = []
    for key, name in (("ne1", "theta1"), ("ne2", "theta2")):
        shift = round((float(end[name]) - meta[key]) / (2 * math.pi))
        ne.append(meta[key] + 2 * math.pi * shift)
    ax.plot(ne[0], ne[1], "*", color="lime", ms=18, mec="k", label="Nash equilibrium")
    ax.plot(float(runs[ks[0]][0]["theta1"]), float(runs[ks[0]][0]["theta2"]), "s", color="w", mec="k", ms=7, label="start")
    ax.set_xlabel("theta1 (agent 1's angle, rad)")
    ax.set_ylabel("theta2 (agent 2's angle, rad)")
    ax.set_title("Meet-up: gradient ascent with k levels of recursion (%s)" % title, fontsize=10)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    out1 = os.path.join(d, "fig7b_trajectories.png")
    fig.savefig(out1, dpi=120)
    plt.close(fig)

    # Beside Figure 7: the three update schemes (docs/recursion.md#schemes), distance to the
    # equilibrium per step, when `meetup` wrote schemes.csv.
    schemes_csv = os.path.join(d, "schemes.csv")
    if os.path.exists(schemes_csv):
        rows = read_csv(schemes_csv)
        names = []
        for r in rows:
            if r["scheme"] not in names:
                names.append(r["scheme"])
        labels = {"simultaneous": "simultaneous (Jacobi, k = 1)", "sequential": "sequential (Gauss-Seidel, HAPPO)",
                  "recursive_k2": "recursive, k = 2", "gsppm": "recursive to the fixed point (GSPPM)"}
        fig, ax = plt.subplots(figsize=(7, 4.5))
        for name in names:
            rs = [r for r in rows if r["scheme"] == name]
            ax.semilogy([int(r["step"]) for r in rs], [max(float(r["ne_distance"]), 1e-17) for r in rs], "-o", ms=3,
                        label=labels.get(name, name))
        ax.set_xlabel("update step")
        ax.set_ylabel("distance to the Nash equilibrium (rad)")
        ax.set_title("Meet-up: simultaneous, sequential and recursive updates (%s)" % title, fontsize=10)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(os.path.join(d, "fig7_schemes.png"), dpi=120)
        plt.close(fig)

    # Figure 6: distance to the equilibrium per level within ONE update step.
    cases = []
    for r in levels:
        if r["case"] not in cases:
            cases.append(r["case"])
    labels = {"start": "first step from the start",
              "near_shifted": "0.3 rad off: both shifted to one side",
              "near_rotated": "0.3 rad off: rotated"}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for case in cases:
        rows = [r for r in levels if r["case"] == case]
        ax = axes[0] if case == "start" else axes[1]
        ax.plot([int(r["level"]) for r in rows], [float(r["ne_distance"]) for r in rows], "-o", ms=4,
                label=labels.get(case, case))
    for ax in axes:
        ax.set_xlabel("recursion level k within one update step (0 = before the step)")
        ax.set_ylabel("distance to the Nash equilibrium (rad)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_title("from the start", fontsize=10)
    axes[1].set_title("near the equilibrium", fontsize=10)
    fig.suptitle("Meet-up: convergence to GSPPM within one step (%s)" % title, fontsize=11)
    fig.tight_layout()
    out2 = os.path.join(d, "fig6_levels.png")
    fig.savefig(out2, dpi=120)
    plt.close(fig)

    # Recursive vs plain training: distance to the equilibrium per update step, one line per k.
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, c in zip(ks, colours):
        ax.semilogy([int(r["step"]) for r in runs[k]],
                    [max(float(r["ne_distance"]), 1e-17) for r in runs[k]], "-o", color=c, ms=3,
                    label="k = %d%s" % (k, " (plain)" if k == 1 else ""))
    ax.axhline(1e-3, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("update step")
    ax.set_ylabel("distance to the Nash equilibrium (rad)")
    ax.set_title("Meet-up: recursive vs plain gradient ascent (%s)" % title, fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out3 = os.path.join(d, "ne_distance.png")
    fig.savefig(out3, dpi=120)
    plt.close(fig)
    for p in (out1, out2, out3):
        print("tools/plot.py: wrote", p)


# ---- runs: remarl-train learning curves -------------------------------------------------------

RUN_X = {"env_steps": "environment steps", "wall_seconds": "wall time (s)",
         "gradient_evaluations": "gradient evaluations (actor + critic minibatches)",
         "update_flops": "update FLOPs (dense layers: all levels, factor passes, critic)"}
ALGO_NAMES = {"mappo": "MAPPO", "remappo": "ReMAPPO", "ippo": "IPPO", "facmac": "FACMAC", "refacmac": "ReFACMAC",
              "maddpg": "MADDPG", "remaddpg": "ReMADDPG", "happo": "HAPPO", "pola": "POLA",
              "iql": "IQL", "vdn": "VDN", "qmix": "QMIX"}


def find_runs(dirs, who="tools/plot.py runs"):
    """Every directory at or below `dirs` holding config.json and metrics.csv, sorted (also used by
    tools/study.py; `who` starts the error messages)."""
    found = []
    for d in dirs:
        if not os.path.isdir(d):
            sys.exit("%s: '%s' is not a directory" % (who, d))
        for root, _, files in os.walk(d):
            if "config.json" in files and "metrics.csv" in files:
                found.append(root)
    if not found:
        sys.exit("%s: no run directory (config.json + metrics.csv) below %s" % (who, ", ".join(dirs)))
    return sorted(set(found))


def run_label(cfg):
    """"ReMAPPO (K=2)", "MAPPO", ...; runs of the self-clip variant (ratio_clip != joint) and
    recurrent-actor runs ("ReMAPPO (K=2, GRU 128)") get their own labels, so they are never grouped
    with eq. 8's feed-forward runs (tools/study.py reads the same labels)."""
    algo = cfg.get("algo", "?")
    name = ALGO_NAMES.get(algo, algo)
    k = int(cfg.get("k", 1))
    extra = []
    if algo.startswith("re") or k != 1:
        extra.append("K=%d" % k)
    if cfg.get("ratio_clip", "joint") != "joint":
        extra.append("%s clip, factor_clip %g" % (cfg["ratio_clip"], float(cfg.get("factor_clip", 0.2))))
    if str(cfg.get("recurrent", "false")).lower() in ("true", "1"):  # remarl-train writes "true"
        extra.append("GRU %d" % int(cfg.get("gru_hidden", 128)))
    # The off-policy level step (docs/algorithms/refacmac.md#level-step) and MADDPG's others
    # (buffer actions by default): runs that differ in them are never grouped together.
    if cfg.get("level_step", "optimizer") != "optimizer":
        extra.append("%s level step, eta_look %g" % (cfg["level_step"], float(cfg.get("level_lr", 1e-3))))
        if int(cfg.get("level_inner_steps", 1)) != 1:
            extra.append("%d inner steps" % int(cfg["level_inner_steps"]))
    if float(cfg.get("td_lambda", 0) or 0) != 0:  # TD(lambda) critic targets (recurrent off-policy)
        extra.append("TD(lambda) %g" % float(cfg["td_lambda"]))
    if cfg.get("maddpg_others", "buffer") != "buffer" and algo in ("maddpg", "remaddpg"):
        extra.append("others' %s actions" % cfg["maddpg_others"])
    return name + (" (%s)" % ", ".join(extra) if extra else "")


def interp(x, xs, ys):
    """Linear interpolation of the points (xs, ys) at x (xs increasing), None outside."""
    if not xs or x < xs[0] or x > xs[-1]:
        return None
    for i in range(1, len(xs)):
        if x <= xs[i]:
            if xs[i] == xs[i - 1]:
                return ys[i]
            t = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
            return ys[i - 1] + t * (ys[i] - ys[i - 1])
    return ys[-1]


def aggregate(curves, points=None):
    """Mean and standard error (sample std / sqrt(n)) over seeds at common x values.

    When every seed logged the same x values (env_steps, gradient_evaluations of one setting)
    those are used; otherwise (wall time) 101 points spanning the range all seeds cover."""
    xs0 = curves[0][0]
    if all(c[0] == xs0 for c in curves):
        grid = list(xs0)
    else:
        lo = max(c[0][0] for c in curves)
        hi = min(c[0][-1] for c in curves)
        n = points or 101
        grid = [lo + (hi - lo) * i / (n - 1) for i in range(n)] if hi > lo else [lo]
    out = []
    for x in grid:
        vals = [v for v in (interp(x, c[0], c[1]) for c in curves) if v is not None]
        if not vals:
            continue
        n = len(vals)
        mean = sum(vals) / n
        sem = math.sqrt(sum((v - mean) ** 2 for v in vals) / (n - 1) / n) if n > 1 else 0.0
        out.append((x, mean, sem, n))
    return out


def plot_runs(args):
    import json
    groups = {}
    env = set()
    for d in find_runs(args.dirs):
        with open(os.path.join(d, "config.json")) as f:
            cfg = json.load(f)
        rows = read_csv(os.path.join(d, "metrics.csv"))
        for col in (args.x, args.y):
            if rows and col not in rows[0]:
                sys.exit("tools/plot.py runs: %s/metrics.csv has no column '%s' (columns: %s)"
                         % (d, col, ", ".join(rows[0].keys())))
        pts = [(float(r[args.x]), float(r[args.y])) for r in rows if r[args.x] != "" and r[args.y] != ""]
        if not pts:
            continue
        groups.setdefault(run_label(cfg), []).append(([p[0] for p in pts], [p[1] for p in pts], d))
        env.add(cfg.get("env", "?"))
    if not groups:
        sys.exit("tools/plot.py runs: no run has values of %s" % args.y)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    table = []
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, curves) in enumerate(sorted(groups.items())):
        agg = aggregate(curves)
        xs = [a[0] for a in agg]
        mean = [a[1] for a in agg]
        lo = [a[1] - a[2] for a in agg]
        hi = [a[1] + a[2] for a in agg]
        c = colours[i % len(colours)]
        ax.plot(xs, mean, color=c, label="%s, %d seed%s" % (label, len(curves), "s" if len(curves) > 1 else ""))
        ax.fill_between(xs, lo, hi, color=c, alpha=0.25, linewidth=0)
        table += [(label, a[0], a[1], a[2], a[3]) for a in agg]
    ax.set_xlabel(RUN_X.get(args.x, args.x))
    ax.set_ylabel(args.y.replace("_", " ") + " (mean +- s.e. over seeds)")
    if args.y.endswith("_rate"):
        ax.set_ylim(-0.02, 1.02)
    ax.set_title(args.title or ", ".join(sorted(env)))
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    out = args.out
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    for ext in ("png", "svg"):
        fig.savefig("%s.%s" % (out, ext), dpi=120)
        print("tools/plot.py: wrote %s.%s" % (out, ext))
    plt.close(fig)
    with open(out + ".csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["algorithm", args.x, args.y + "_mean", args.y + "_sem", "seeds"])
        for r in table:
            w.writerow([r[0], repr(r[1]), repr(r[2]), repr(r[3]), r[4]])
    print("tools/plot.py: wrote %s.csv" % out)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("meetup", help="the Meet-up figures from `meetup --out DIR`")
    p.add_argument("dir", help="the directory given to meetup --out")
    p.set_defaults(func=plot_meetup)
    p = sub.add_parser("runs", help="learning curves of remarl-train run directories (mean +- s.e. over seeds)")
    p.add_argument("dirs", nargs="+", help="run directories, or directories above them (searched recursively)")
    p.add_argument("--x", default="env_steps", choices=sorted(RUN_X), help="x axis (default env_steps)")
    p.add_argument("--y", default="eval_win_rate", help="metrics.csv column to plot (default eval_win_rate; "
                   "e.g. eval_return, train_return)")
    p.add_argument("--out", default="runs", help="output path without extension: writes OUT.png, OUT.svg, OUT.csv")
    p.add_argument("--title", default="", help="plot title (default: the environment)")
    p.set_defaults(func=plot_runs)
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
