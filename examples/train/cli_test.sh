#!/usr/bin/env bash
# End-to-end checks of remarl-train's loose ends on the real binary (a tiny ReMAPPO run on smax:3m):
# an output directory that cannot be created, a corrupt latest checkpoint (the previous one is
# offered, and --resume-previous continues from it to the same metrics), and --play DIR scoring
# and recording greedy episodes in the format tools/render_smax.py reads.
# Usage: cli_test.sh path/to/remarl-train SCRATCH_DIR path/to/render_smax.py PYTHON
set -euo pipefail
bin=$1
dir=$2
render=$3
py=$4
rm -rf "$dir"
mkdir -p "$dir"
args=(--algo remappo --env smax:3m --steps 4e3 --num-envs 8 --rollout-length 32 --hidden 16 --eval-episodes 4
      --checkpoint-every 4 --progress none)
run="smax-3m/remappo/seed-0"
fail() { echo "cli_test: $*" >&2; exit 1; }

# 1. --out below a regular file: a remarl error naming the directory, exit 2, nothing written.
touch "$dir/a-file"
set +e
"$bin" "${args[@]}" --out "$dir/a-file/runs" 2> "$dir/out.err"
rc=$?
set -e
[ "$rc" -eq 2 ] || fail "unwritable --out exited $rc, expected 2"
grep -q "cannot create the run directory '$dir/a-file/runs/$run'" "$dir/out.err" || fail "message: $(cat "$dir/out.err")"

# 2. A finished run, then a copy whose latest checkpoint has one flipped byte.
"$bin" "${args[@]}" --out "$dir/runs"
[ -f "$dir/runs/$run/checkpoints/previous.ckpt" ] || fail "no previous.ckpt kept"
cp -r "$dir/runs" "$dir/corrupt"
"$py" - "$dir/corrupt/$run/checkpoints/latest.ckpt" <<'PY'
import sys
p = sys.argv[1]
b = bytearray(open(p, "rb").read())
b[len(b) // 2] ^= 0x40
open(p, "wb").write(b)
PY
set +e
"$bin" --resume "$dir/corrupt" --progress none 2> "$dir/corrupt.err"
rc=$?
set -e
[ "$rc" -eq 2 ] || fail "resume of a corrupt checkpoint exited $rc, expected 2"
grep -q "latest.ckpt' is corrupt (checksum mismatch)" "$dir/corrupt.err" || fail "message: $(cat "$dir/corrupt.err")"
grep -q "previous.ckpt' (12 updates) is intact: resume from it with --resume-previous" "$dir/corrupt.err" ||
  fail "no offer of the previous checkpoint: $(cat "$dir/corrupt.err")"
# The previous checkpoint (12 of 16 updates) replays the last 4 updates to the same rows.
"$bin" --resume "$dir/corrupt" --resume-previous --progress none
"$py" - "$dir/runs/$run/metrics.csv" "$dir/corrupt/$run/metrics.csv" <<'PY'
import sys
def rows(path):
    lines = open(path).read().splitlines()
    w = lines[0].split(",").index("wall_seconds")
    return [[f for i, f in enumerate(l.split(",")) if i != w] for l in lines]
a, b = rows(sys.argv[1]), rows(sys.argv[2])
assert len(a) == 18, len(a)  # header + evaluations at 0, 256, ..., 4096 steps
assert a == b, "metrics differ after --resume-previous"
PY

# 3. --play: JSON with the win rate and mean return and their standard errors; --record writes frames.
"$bin" --play "$dir/runs/$run" --episodes 20 --record "$dir/replay.jsonl" > "$dir/play.json"
"$py" - "$dir/play.json" "$dir/replay.jsonl" <<'PY'
import json, math, sys
j = json.load(open(sys.argv[1]))
n = j["episodes"]
assert n == 20 and j["updates"] == 16 and j["env_steps"] == 4096, j
p = j["win_rate"]
assert abs(p * n - round(p * n)) < 1e-9, j  # a fraction of 20 episodes
# Standard error of a 0/1 mean with the n - 1 sample variance: sqrt(p (1 - p) / (n - 1)).
assert abs(j["win_rate_sem"] - math.sqrt(p * (1 - p) / (n - 1))) < 1e-12, j
assert j["mean_return_sem"] >= 0, j
frames = [json.loads(l) for l in open(sys.argv[2])]
assert [f["step"] for f in frames] == list(range(len(frames))), "steps are not 0, 1, 2, ..."
assert all(len(f["units"]) == 6 and f["n_allies"] == 3 for f in frames)
last = frames[-1]
assert last["terminated"] or last["truncated"], last
assert not any(f.get("terminated") or f.get("truncated") for f in frames[:-1])
if last["won"]:
    assert all(u["health"] == 0 for u in last["units"] if u["team"] == 1), "won with an enemy alive"
PY
"$py" "$render" "$dir/replay.jsonl" --png "$dir/frame.png" --frame 1
[ -s "$dir/frame.png" ] || fail "render_smax.py wrote no frame"

# 4. Flags that need --play or --resume.
set +e
"$bin" --episodes 5 2> "$dir/flag.err"; rc1=$?
"$bin" --resume-previous 2>> "$dir/flag.err"; rc2=$?
set -e
[ "$rc1" -eq 2 ] && [ "$rc2" -eq 2 ] || fail "--episodes / --resume-previous alone exited $rc1 / $rc2, expected 2"
grep -q "need --play DIR" "$dir/flag.err" && grep -q "needs --resume DIR" "$dir/flag.err" || fail "$(cat "$dir/flag.err")"
echo "cli_test: unwritable --out, corrupt latest + --resume-previous, --play and --record all as documented"

# 5. --recurrent: tiny recurrent MAPPO and IPPO (per-agent values) runs land in <algo>-rnn and
# play back (the recurrent actor's evaluation memory); an algorithm without a recurrent actor is
# a remarl error, exit 2.
for ralgo in mappo ippo; do
  rargs=(--algo "$ralgo" --env smax:3m --steps 1e3 --num-envs 4 --rollout-length 32 --hidden 16 --eval-episodes 4
         --checkpoint-every 4 --progress none --recurrent true --gru-hidden 8 --sequence-length 8)
  "$bin" "${rargs[@]}" --out "$dir/rnn"
  [ -f "$dir/rnn/smax-3m/$ralgo-rnn/seed-0/metrics.csv" ] || fail "no $ralgo-rnn run directory"
  "$py" -c 'import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
vals = [float(r["train_return"]) for r in rows if r["train_return"]]
assert vals and all(math.isfinite(v) for v in vals), rows' \
    "$dir/rnn/smax-3m/$ralgo-rnn/seed-0/metrics.csv" || fail "$ralgo-rnn metrics"
  "$bin" --play "$dir/rnn/smax-3m/$ralgo-rnn/seed-0" --episodes 4 > "$dir/rnn_play.json"
  "$py" -c 'import json, sys; j = json.load(open(sys.argv[1])); assert j["episodes"] == 4, j' "$dir/rnn_play.json"
done
# Recurrent FACMAC and MADDPG (K = 1; their K = 2 forms resume in train:kill_resume_binary_*_rnn):
# trained iterations with finite losses, and --play of the GRU actor's evaluation memory.
for ralgo in facmac maddpg; do
  rargs=(--algo "$ralgo" --env smax:3m --steps 1e3 --num-envs 4 --rollout-length 32 --eval-episodes 4
         --checkpoint-every 4 --progress none --recurrent true --gru-hidden 8 --critic-hidden 8,8 --mixer-embed 4
         --buffer-episodes 40 --batch-episodes 4 --epochs 2 --learning-starts 200)
  "$bin" "${rargs[@]}" --out "$dir/rnn_off"
  "$py" -c 'import csv, math, sys
rows = list(csv.DictReader(open(sys.argv[1])))
its = sum(float(r["iterations"]) for r in rows if r["iterations"])
vals = [float(r["critic_loss"]) for r in rows if r["critic_loss"] not in ("", "nan")]
assert its > 0 and vals and all(math.isfinite(v) for v in vals), rows' \
    "$dir/rnn_off/smax-3m/$ralgo-rnn/seed-0/metrics.csv" || fail "$ralgo-rnn metrics"
  "$bin" --play "$dir/rnn_off/smax-3m/$ralgo-rnn/seed-0" --episodes 4 > "$dir/rnn_play.json"
  "$py" -c 'import json, sys; j = json.load(open(sys.argv[1])); assert j["episodes"] == 4, j' "$dir/rnn_play.json"
done
# The recurrent session is OffPolicySession's: a checkpoint whose runner holds other env steps than
# the experiment's (the unfinished previous.ckpt, 512 steps, with 7) is refused, exit 2.
r="$dir/rnn_off/smax-3m/maddpg-rnn/seed-0"
mkdir -p "$dir/rnn_steps/checkpoints"
cp "$r/config.json" "$r/metrics.csv" "$dir/rnn_steps/"
"$py" "$(dirname "$0")/../../tests/fuzz/set_entry.py" "$r/checkpoints/previous.ckpt" session/runner/env_steps '<q' 7 \
    "$dir/rnn_steps/checkpoints/latest.ckpt"
set +e
"$bin" --resume "$dir/rnn_steps" --progress none 2> "$dir/rnn_steps.err"
rc=$?
set -e
[ "$rc" -eq 2 ] || fail "a recurrent checkpoint with runner env_steps 7 resumed (exit $rc), expected exit 2"
grep -q "checkpoint entry 'session/runner/env_steps' is 7, expected the checkpoint's 512" "$dir/rnn_steps.err" \
    || fail "$(cat "$dir/rnn_steps.err")"
# TD(lambda) targets need whole episodes: the feed-forward (transition replay) learner refuses them.
set +e
"$bin" --algo facmac --env smax:3m --steps 1e3 --td-lambda 0.8 --out "$dir/tdl_bad" --progress none 2> "$dir/tdl.err"
rc=$?
set -e
[ "$rc" -eq 2 ] || fail "feed-forward facmac with --td-lambda 0.8 exited $rc, expected 2"
grep -q "'td_lambda' = 0.8: TD(lambda) targets need whole episodes" "$dir/tdl.err" || fail "$(cat "$dir/tdl.err")"
for algo in happo pola qmix; do
  set +e
  "$bin" --algo "$algo" --env smax:3m --steps 1e3 --recurrent true --out "$dir/rnn_bad" --progress none 2> "$dir/rnn.err"
  rc=$?
  set -e
  [ "$rc" -eq 2 ] || fail "--algo $algo --recurrent true exited $rc, expected 2"
  grep -q "'recurrent' = true is not supported by algorithm '$algo'" "$dir/rnn.err" || fail "$(cat "$dir/rnn.err")"
  grep -q "ippo, maddpg, mappo, refacmac, remaddpg, remappo" "$dir/rnn.err" || fail "$(cat "$dir/rnn.err")"
done
