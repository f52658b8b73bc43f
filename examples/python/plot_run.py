"""Train MAPPO and ReMAPPO briefly on smax:3m from Python, then plot their evaluation win rates
from the runs' metrics (no notebook; matplotlib from Debian's python3-matplotlib).

    PYTHONPATH=build/release/python python3 examples/python/plot_run.py --steps 1e5 --out remarl-out/python

An existing run directory is resumed (remarl.resume) instead of retrained.
"""
import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import remarl  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--steps", type=float, default=1e5)
parser.add_argument("--out", default="remarl-out/python")
args = parser.parse_args()

root = pathlib.Path(__file__).resolve().parents[2]
fig, ax = plt.subplots(figsize=(6, 4))
for algo in ("mappo", "remappo"):
    run_dir = pathlib.Path(args.out) / "smax-3m" / algo / "seed-0"
    if (run_dir / "config.json").exists():
        run = remarl.resume(run_dir)
    else:
        run = remarl.train(root / "examples" / "train" / f"smax3m_{algo}.json", out=args.out,
                           steps=int(args.steps), seeds=[0], eval_episodes=64, progress="plain")
    m = run.metrics  # dict of numpy columns
    ax.plot(m["env_steps"], m["eval_win_rate"], marker="o", label=f"{algo} (final {m['eval_win_rate'][-1]:.2f})")
ax.set_xlabel("environment steps")
ax.set_ylabel("greedy evaluation win rate")
ax.set_title("smax:3m from Python")
ax.legend()
fig.tight_layout()
png = pathlib.Path(args.out) / "smax3m_win_rate.png"
fig.savefig(png, dpi=120)
print(f"wrote {png}")
