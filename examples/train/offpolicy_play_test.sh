#!/usr/bin/env bash
# End-to-end check of an off-policy run of the real binary: a short FACMAC training on
# mujoco:HalfCheetah-2x3, then `--play DIR --episodes 2 --record FILE`: the scores come out as
# JSON and the replay holds a model line and one frame per step of a 1000-step episode.
# Usage: offpolicy_play_test.sh path/to/remarl-train SCRATCH_DIR PYTHON
set -euo pipefail
bin=$1
dir=$2
py=$3
rm -rf "$dir"
mkdir -p "$dir"
"$bin" --algo facmac --env mujoco:HalfCheetah-2x3 --steps 3000 --start-steps 500 --learning-starts 500 \
  --actor-hidden 32,32 --critic-hidden 32,32 --batch-size 32 --eval-every 1000 --eval-episodes 2 \
  --progress plain --out "$dir/runs" 2> "$dir/train.err"
# A MuJoCo episode cannot be won: the progress lines show the return, no win rate.
grep -q "eval return" "$dir/train.err" || { echo "no progress line: $(cat "$dir/train.err")" >&2; exit 1; }
if grep -q "win rate" "$dir/train.err"; then echo "a MuJoCo run printed a win rate" >&2; exit 1; fi
run="$dir/runs/mujoco-HalfCheetah-2x3/facmac/seed-0"
"$bin" --play "$run" --episodes 2 --record "$dir/replay.jsonl" > "$dir/play.json"
"$py" - "$dir/play.json" "$dir/replay.jsonl" "$run/metrics.csv" <<'PY'
import csv, json, math, sys
play = json.load(open(sys.argv[1]))
assert play["episodes"] == 2 and math.isfinite(play["mean_return"]), play
lines = [json.loads(l) for l in open(sys.argv[2])]
assert lines[0]["type"] == "model" and lines[0]["task"] == "HalfCheetah-2x3", lines[0]
frames = lines[1:]
assert len(frames) == 1001 and frames[-1]["done"] and not frames[0]["done"], len(frames)
rows = list(csv.DictReader(open(sys.argv[3])))
assert [int(r["env_steps"]) for r in rows] == [0, 1000, 2000, 3000], [r["env_steps"] for r in rows]
assert rows[0]["critic_loss"] == "" and float(rows[-1]["iterations"]) == 2500, rows[-1]
print("offpolicy_play_test: trained, scored", play, "and recorded", len(frames), "frames")
PY
