#!/usr/bin/env python3
# tools/render_mujoco.py — draw a `remarl-env mujoco:TASK --record FILE` episode as a stick figure GIF.
# SPDX-License-Identifier: MIT
"""Render a recorded MuJoCo episode without OpenGL.

The recording (JSON Lines) starts with a "model" line (bodies, geoms with type and size) and then
one "frame" line per step holding qpos and, for every geom, its world centre and axis computed by
mj_kinematics. Each capsule is drawn as a thick segment centre ± half-length · axis, spheres as
circles, the floor as a line. Planar robots (HalfCheetah, Hopper, Walker2d) are drawn in the x-z
plane; Ant and Swimmer get a side view (x-z) and a top view (x-y).

    remarl-env mujoco:HalfCheetah-2x3 --record cheetah.jsonl
    tools/render_mujoco.py cheetah.jsonl cheetah.gif --every 4 --png-frame 50 frame50.png
"""
import argparse
import json
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402


def load(path):
    with open(path) as f:
        lines = [json.loads(line) for line in f if line.strip()]
    if not lines or lines[0].get("type") != "model":
        sys.exit(f"render_mujoco: {path} does not start with a model line; record it with remarl-env --record")
    frames = [l for l in lines[1:] if l.get("type") == "frame"]
    if not frames:
        sys.exit(f"render_mujoco: {path} holds no frames")
    return lines[0], frames


def segments(model, frame):
    """Yields (kind, data, radius) per geom of the robot: ('seg', (p0, p1)) or ('ball', p)."""
    for geom, g in zip(model["geoms"], frame["geoms"]):
        if geom["type"] == "plane":
            continue
        c, axis = g[0:3], g[3:6]
        r = geom["size"][0]
        if geom["type"] == "capsule":
            h = geom["size"][1]
            p0 = [c[k] - h * axis[k] for k in range(3)]
            p1 = [c[k] + h * axis[k] for k in range(3)]
            yield "seg", (p0, p1), r
        else:
            yield "ball", c, r


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("record", help="JSON Lines file written by remarl-env --record")
    ap.add_argument("gif", help="animated GIF to write")
    ap.add_argument("--every", type=int, default=2, help="draw every n-th frame (default 2)")
    ap.add_argument("--max-frames", type=int, default=250, help="at most this many frames in the GIF")
    ap.add_argument("--fps", type=float, default=0.0, help="GIF frame rate (default: real time)")
    ap.add_argument("--png-frame", nargs=2, metavar=("INDEX", "PNG"), help="also save recorded frame INDEX as PNG")
    args = ap.parse_args()

    model, frames = load(args.record)
    planar = model["robot"] in ("HalfCheetah", "Hopper", "Walker2d")
    views = [("x", "z", 0, 2)] if planar else [("x", "z", 0, 2), ("x", "y", 0, 1)]
    shown = frames[:: max(1, args.every)][: args.max_frames]
    fps = args.fps or min(30.0, 1.0 / (model["dt"] * max(1, args.every)))

    fig, axes = plt.subplots(1, len(views), figsize=(6 * len(views), 4), squeeze=False)
    axes = axes[0]
    span = 2.5 if model["robot"] != "Swimmer" else 4.0

    def draw(frame):
        for ax, (xl, yl, i, j) in zip(axes, views):
            ax.clear()
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            ax.set_aspect("equal")
            # follow the robot: centre the view on the mean geom position
            cx = sum(g[i] for g in frame["geoms"][1:]) / max(1, len(frame["geoms"]) - 1)
            cy = sum(g[j] for g in frame["geoms"][1:]) / max(1, len(frame["geoms"]) - 1)
            if yl == "z":
                ax.set_ylim(-0.2, max(2.0, cy + span / 2))
                ax.axhline(0.0, color="0.4", lw=2)  # floor
            else:
                ax.set_ylim(cy - span / 2, cy + span / 2)
            ax.set_xlim(cx - span, cx + span)
            for kind, data, r in segments(model, frame):
                width = max(1.5, 72 * 2 * r)  # ~ capsule diameter in points at this zoom
                if kind == "seg":
                    p0, p1 = data
                    ax.plot([p0[i], p1[i]], [p0[j], p1[j]], "-", color="tab:orange", lw=width * 0.6,
                            solid_capstyle="round")
                else:
                    ax.add_patch(plt.Circle((data[i], data[j]), r, color="tab:brown"))
            ax.set_title(f"{model['task']}  t={frame['t']}  r={frame['reward']:+.2f}" + ("  (end)" if frame["done"] else ""))
        return []

    if args.png_frame:
        idx = min(int(args.png_frame[0]), len(frames) - 1)
        draw(frames[idx])
        fig.savefig(args.png_frame[1], dpi=80)
    anim = FuncAnimation(fig, lambda k: draw(shown[k]), frames=len(shown), blit=False)
    anim.save(args.gif, writer=PillowWriter(fps=fps))
    print(json.dumps({"gif": args.gif, "frames": len(shown), "fps": round(fps, 2), "recorded": len(frames)}))


if __name__ == "__main__":
    main()
