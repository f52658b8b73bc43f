#!/usr/bin/env python3
# tools/render_smax.py — render a recorded SMAX episode (JSON Lines) to an animated GIF or HTML page.
# SPDX-License-Identifier: MIT
"""Render a replay written by `remarl-env smax:MAP --record out.jsonl`.

Each input line is one frame: {"step", "map", "width", "height", "n_allies", "units": [{"id",
"team", "type", "type_name", "x", "y", "health", "max_health", "radius", ...}], "attacks":
[{"from", "to"}], optional "reward", "terminated", "truncated", "won"}.

  render_smax.py out.jsonl -o battle.gif            # animated GIF (matplotlib + pillow)
  render_smax.py out.jsonl -o battle.html           # self-contained HTML page (canvas + JS)
  render_smax.py out.jsonl --png frame.png --frame 5  # one frame as a PNG

Allies are blue, enemies red; each unit is a disc of its collision radius (drawn at least
0.35 wide) marked with its type letter (m marine, M marauder, s stalker, Z zealot, z zergling,
h hydralisk) and a health bar above it; dead units are grey crosses; a shot is a yellow line
from shooter to target.
"""
import argparse
import json
import sys

LETTERS = {0: "m", 1: "M", 2: "s", 3: "Z", 4: "z", 5: "h"}
TEAM_COLOURS = ("#2b6cd6", "#d63a2b")
TEAM_NAMES = ("allies", "enemies")


def load(path):
    frames = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if line:
                frames.append(json.loads(line))
    if not frames:
        sys.exit(f"render_smax.py: {path} holds no frames")
    return frames


def title(fr):
    t = f"{fr['map']}  step {fr['step']}"
    n_allies = sum(1 for u in fr["units"] if u["team"] == 0 and u["health"] > 0)
    n_enemies = sum(1 for u in fr["units"] if u["team"] == 1 and u["health"] > 0)
    t += f"  |  allies alive {n_allies}, enemies alive {n_enemies}"
    if "reward" in fr:
        t += f"  |  reward {fr['reward']:.3f}"
    if fr.get("won"):
        t += "  |  WON"
    elif fr.get("terminated"):
        t += "  |  LOST" if n_enemies > 0 else "  |  DRAW"
    elif fr.get("truncated"):
        t += "  |  TIME OUT"
    return t


def draw(ax, fr, zoom=None):
    """Draws one frame on a matplotlib axis (cleared first)."""
    from matplotlib.patches import Circle, Rectangle

    ax.clear()
    w, h = fr["width"], fr["height"]
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, lw=1.5, ec="black"))
    units = {u["id"]: u for u in fr["units"]}
    for a in fr.get("attacks", []):
        s, t = units[a["from"]], units[a["to"]]
        ax.plot([s["x"], t["x"]], [s["y"], t["y"]], color="#f2b705", lw=1.6, zorder=2)
    for u in fr["units"]:
        x, y = u["x"], u["y"]
        r = max(u["radius"], 0.35)
        if u["health"] <= 0:
            ax.plot([x], [y], marker="x", color="#999999", ms=6, zorder=1)
            continue
        colour = TEAM_COLOURS[u["team"]]
        ax.add_patch(Circle((x, y), r, fc=colour, ec="black", lw=0.6, zorder=3))
        ax.text(x, y, LETTERS.get(u["type"], "?"), ha="center", va="center", color="white",
                fontsize=7, fontweight="bold", zorder=4)
        frac = max(0.0, min(1.0, u["health"] / u["max_health"]))
        bw, bh, by = 1.3, 0.32, y + r + 0.18
        ax.add_patch(Rectangle((x - bw / 2, by), bw, bh, fc="#5a0000", ec="none", zorder=4))
        ax.add_patch(Rectangle((x - bw / 2, by), bw * frac, bh, fc="#22c03a", ec="none", zorder=5))
    if zoom is None:
        alive = [u for u in fr["units"]]
        xs = [u["x"] for u in alive]
        ys = [u["y"] for u in alive]
        zoom = (min(0, min(xs)) - 1, max(w, max(xs)) + 1, min(0, min(ys)) - 1, max(h, max(ys)) + 1)
    ax.set_xlim(zoom[0], zoom[1])
    ax.set_ylim(zoom[2], zoom[3])
    ax.set_aspect("equal")
    ax.set_title(title(fr), fontsize=9)
    ax.set_xticks([])
    ax.set_yticks([])
    from matplotlib.lines import Line2D
    handles = [Line2D([], [], marker="o", ls="", color=TEAM_COLOURS[k], label=TEAM_NAMES[k]) for k in (0, 1)]
    handles.append(Line2D([], [], color="#f2b705", label="shot"))
    ax.legend(handles=handles, loc="lower right", fontsize=7, framealpha=0.8)


def view_box(frames, margin=3.0):
    """One fixed zoom for the whole episode: the box around every unit ever, padded."""
    xs = [u["x"] for fr in frames for u in fr["units"]]
    ys = [u["y"] for fr in frames for u in fr["units"]]
    w, h = frames[0]["width"], frames[0]["height"]
    x0, x1 = max(min(xs) - margin, -1), min(max(xs) + margin, w + 1)
    y0, y1 = max(min(ys) - margin, -1), min(max(ys) + margin, h + 1)
    # keep the aspect close to the map's and at least 12 units wide
    cx, cy, half = (x0 + x1) / 2, (y0 + y1) / 2, max(x1 - x0, y1 - y0, 12) / 2
    return (cx - half, cx + half, cy - half, cy + half)


def render_gif(frames, out, fps, full_map):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    fig, ax = plt.subplots(figsize=(6, 6), dpi=90)
    zoom = None if full_map else view_box(frames)
    anim = FuncAnimation(fig, lambda k: draw(ax, frames[k], zoom), frames=len(frames), interval=1000 / fps)
    anim.save(out, writer=PillowWriter(fps=fps))
    plt.close(fig)


def render_png(frames, out, k, full_map):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6), dpi=100)
    draw(ax, frames[k], None if full_map else view_box(frames))
    fig.savefig(out)
    plt.close(fig)


HTML = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>SMAX replay: %(map)s</title>
<style>body{font-family:sans-serif;margin:1em} canvas{border:1px solid #888}</style></head>
<body><h3 id="t"></h3><canvas id="c" width="640" height="640"></canvas><br>
<button id="play">pause</button> <input id="s" type="range" min="0" max="%(last)d" value="0" style="width:520px">
<p>Blue: allies, red: enemies; letters m M s Z z h = marine marauder stalker zealot zergling hydralisk;
bars: health; yellow lines: shots this step; grey crosses: dead units.</p>
<script>
const F = %(frames)s; const Z = %(zoom)s;
const L = {0:"m",1:"M",2:"s",3:"Z",4:"z",5:"h"}, C = ["#2b6cd6", "#d63a2b"];
const cv = document.getElementById("c"), g = cv.getContext("2d"), sl = document.getElementById("s");
const sx = x => (x - Z[0]) / (Z[1] - Z[0]) * cv.width, sy = y => cv.height - (y - Z[2]) / (Z[3] - Z[2]) * cv.height;
const sc = cv.width / (Z[1] - Z[0]);
function draw(k) {
  const f = F[k]; g.clearRect(0, 0, cv.width, cv.height);
  g.strokeStyle = "#000"; g.strokeRect(sx(0), sy(f.height), f.width * sc, f.height * sc);
  const U = {}; f.units.forEach(u => U[u.id] = u);
  g.strokeStyle = "#f2b705"; g.lineWidth = 2;
  (f.attacks || []).forEach(a => { g.beginPath(); g.moveTo(sx(U[a.from].x), sy(U[a.from].y));
    g.lineTo(sx(U[a.to].x), sy(U[a.to].y)); g.stroke(); });
  g.lineWidth = 1;
  f.units.forEach(u => {
    const x = sx(u.x), y = sy(u.y), r = Math.max(u.radius, 0.35) * sc;
    if (u.health <= 0) { g.fillStyle = "#999"; g.fillText("x", x - 3, y + 3); return; }
    g.fillStyle = C[u.team]; g.beginPath(); g.arc(x, y, r, 0, 2 * Math.PI); g.fill(); g.stroke();
    g.fillStyle = "#fff"; g.font = "bold 11px sans-serif"; g.fillText(L[u.type], x - 4, y + 4);
    const bw = 1.2 * sc, fr = Math.max(0, Math.min(1, u.health / u.max_health));
    g.fillStyle = "#5a0000"; g.fillRect(x - bw / 2, y - r - 7, bw, 4);
    g.fillStyle = "#22c03a"; g.fillRect(x - bw / 2, y - r - 7, bw * fr, 4);
  });
  document.getElementById("t").textContent = %(titles)s[k];
}
let k = 0, playing = true; sl.oninput = () => { k = +sl.value; draw(k); };
document.getElementById("play").onclick = e => { playing = !playing; e.target.textContent = playing ? "pause" : "play"; };
setInterval(() => { if (playing) { k = (k + 1) %% F.length; sl.value = k; draw(k); } }, %(interval)d);
draw(0);
</script></body></html>
"""


def render_html(frames, out, fps, full_map):
    w, h = frames[0]["width"], frames[0]["height"]
    zoom = (-1, w + 1, -1, h + 1) if full_map else view_box(frames)
    page = HTML % {"map": frames[0]["map"], "last": len(frames) - 1, "frames": json.dumps(frames),
                   "zoom": json.dumps(list(zoom)), "titles": json.dumps([title(f) for f in frames]),
                   "interval": int(1000 / fps)}
    with open(out, "w", encoding="utf-8") as f:
        f.write(page)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("replay", help="JSON Lines file from remarl-env smax:MAP --record")
    p.add_argument("-o", "--out", help="output .gif or .html")
    p.add_argument("--png", help="also write one frame as a PNG")
    p.add_argument("--frame", type=int, default=-1, help="frame for --png (default: last)")
    p.add_argument("--fps", type=float, default=4.0, help="frames (env steps) per second")
    p.add_argument("--full-map", action="store_true", help="show the whole map instead of zooming on the units")
    a = p.parse_args()
    frames = load(a.replay)
    if not a.out and not a.png:
        p.error("give -o OUT.gif|OUT.html and/or --png FRAME.png")
    if a.out:
        if a.out.endswith(".html") or a.out.endswith(".htm"):
            render_html(frames, a.out, a.fps, a.full_map)
        elif a.out.endswith(".gif"):
            render_gif(frames, a.out, a.fps, a.full_map)
        else:
            p.error("--out must end in .gif or .html")
    if a.png:
        render_png(frames, a.png, a.frame if a.frame >= 0 else len(frames) - 1, a.full_map)


if __name__ == "__main__":
    main()
