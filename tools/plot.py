#!/usr/bin/env python3
# tools/plot.py — plots for remarl's example programs (matplotlib from Debian's python3-matplotlib).
# SPDX-License-Identifier: MIT
"""Plot the CSV files written by remarl's programs.

Subcommands:
  meetup DIR   the Meet-up figures from `meetup --out DIR` (trajectories.csv, levels.csv,
               contour.csv, meta.csv): fig7b_trajectories.png (paper Figure 7b),
               fig6_levels.png (paper Figure 6) and ne_distance.png (recursive vs plain).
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


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("meetup", help="the Meet-up figures from `meetup --out DIR`")
    p.add_argument("dir", help="the directory given to meetup --out")
    p.set_defaults(func=plot_meetup)
    args = parser.parse_args(argv)
    args.func(args)


if __name__ == "__main__":
    main()
