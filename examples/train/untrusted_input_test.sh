#!/usr/bin/env bash
# Run directories, checkpoints and command lines as untrusted input, on the real binary (issue 32):
# hostile checkpoints with valid checksums (QMIX and FACMAC-on-SMAX action indices, credit, PPO's
# critic_iteration), a FIFO as latest.ckpt, the fallback to previous.ckpt, SIGINT/SIGTERM (a
# checkpoint and a resume command), SIGXFSZ (a clear EFBIG error), the run-directory lock,
# combinations that can never train and sizes that cannot fit (the corrected run may reuse --out),
# and the exit code and prefix of command-line errors.
# Usage: untrusted_input_test.sh path/to/remarl-train SCRATCH_DIR PYTHON
set -uo pipefail
bin=$1
dir=$2
py=$3
edit="$py $(dirname "$0")/ckpt_edit.py"
rm -rf "$dir"
mkdir -p "$dir"
fail() { echo "untrusted_input_test: $*" >&2; exit 1; }
# expect CODE TEXT CMD...: CMD exits CODE (under a 60 s timeout: no hang) and its stderr holds TEXT.
expect() {
  local code=$1 text=$2
  shift 2
  timeout 60 "$@" > "$dir/out.txt" 2> "$dir/err.txt"
  local rc=$?
  [ "$rc" -eq "$code" ] || fail "'$*' exited $rc, expected $code: $(cat "$dir/err.txt")"
  [ -z "$text" ] || grep -qF -- "$text" "$dir/err.txt" || fail "'$*': no \"$text\" in: $(cat "$dir/err.txt")"
}
pbase=(--algo mappo --env smax:3m --num-envs 4 --hidden 16 --eval-episodes 2 --progress none)
ppo=("${pbase[@]}" --rollout-length 16)
qbase=(--algo qmix --env smax:3m --steps 2e3 --num-envs 2 --rollout-length 32 --hidden 16 --mixer-embed 8
       --mixer-hidden 8 --ql-learning-starts 200 --eval-every 1e3 --eval-episodes 2 --checkpoint-every 4 --progress none)
qmix=("${qbase[@]}" --buffer-episodes 20 --batch-episodes 2)
fbase=(--algo facmac --env smax:3m --steps 1200 --num-envs 2 --actor-hidden 16 --critic-hidden 16 --start-steps 100
       --collect-steps 100 --eval-every 600 --eval-episodes 2 --checkpoint-every 4 --progress none)
facmac=("${fbase[@]}" --batch-size 16 --buffer-size 1000 --learning-starts 100)  # 1200 steps fill the buffer

# 1. Hostile contents behind valid checksums: exit 2 naming the entry and the value, no crash.
"$bin" "${qmix[@]}" --out "$dir/q" || fail "qmix run failed"
q="$dir/q/smax-3m/qmix/seed-0"
cp -r "$q" "$dir/q1"
$edit "$dir/q1/checkpoints/latest.ckpt" session/runner/buffer/actions 2147483647 3
expect 2 "entry 'session/runner/buffer/actions' element 3 is 2147483647, expected 0..7" "$bin" --resume "$dir/q1"
grep -qF "previous.ckpt' (" "$dir/err.txt" || fail "no offer of the previous checkpoint: $(cat "$dir/err.txt")"
"$bin" "${facmac[@]}" --out "$dir/f" || fail "facmac run failed"
f="$dir/f/smax-3m/facmac/seed-0"
cp -r "$f" "$dir/f1"
$edit "$dir/f1/checkpoints/latest.ckpt" session/runner/buffer/actions -1 7
expect 2 "entry 'session/runner/buffer/actions' element 7 is -1, expected 0..7" "$bin" --resume "$dir/f1"
cp -r "$f" "$dir/f2"
$edit "$dir/f2/checkpoints/previous.ckpt" session/runner/credit 1e18
expect 2 "entry 'session/runner/credit' is 1e+18, expected a finite value in [0," "$bin" --resume "$dir/f2" --resume-previous
"$bin" "${ppo[@]}" --steps 640 --eval-every 320 --checkpoint-every 4 --out "$dir/p" || fail "mappo run failed"
p="$dir/p/smax-3m/mappo/seed-0"
$edit "$p/checkpoints/previous.ckpt" session/critic_iteration 4611686018427387904
expect 2 "entry 'session/critic_iteration' is 4611686018427387904" "$bin" --resume "$p" --resume-previous

# 2. Not a regular file: a FIFO as latest.ckpt is refused at once (no hang).
cp -r "$q" "$dir/q2"
rm "$dir/q2/checkpoints/latest.ckpt"
mkfifo "$dir/q2/checkpoints/latest.ckpt"
expect 2 "is not a regular file (a FIFO)" "$bin" --resume "$dir/q2"

# 3. Fallback: latest.ckpt missing, previous.ckpt intact -> resumes from it and says so; neither -> error.
cp -r "$q" "$dir/q3"
rm "$dir/q3/checkpoints/latest.ckpt"
expect 0 "resuming from $dir/q3/checkpoints/previous.ckpt" "$bin" --resume "$dir/q3"
[ "$(stat -c %h "$dir/q3/checkpoints/latest.ckpt")" = 1 ] || fail "latest.ckpt has more than one link"
rm "$dir/q3/checkpoints/latest.ckpt" "$dir/q3/checkpoints/previous.ckpt"
expect 2 "no checkpoint at '$dir/q3/checkpoints/latest.ckpt'" "$bin" --resume "$dir/q3"

# 3b. The size bound: a latest.ckpt beyond the bound the run's settings give is refused before it
#     is read (exit 2, naming the file, its size, the bound and the setting that sizes it; the
#     previous checkpoint is offered, and --resume-previous continues from it). The bound B is
#     checked against the real checkpoint (written with full buffers: B >= it, and B <= 2.05 x it
#     + 64 KiB, not loose) and against HAND, the closed form of its buffers or parameters below
#     (B >= 2 x HAND, the bound's factor 2; docs/training.md#checkpoint-size-bound).
check_bound() {
  local run=$1 setting=$2 hand=$3 c="$dir/bound"
  rm -rf "$c"
  cp -r "$run" "$c"
  local real
  real=$(stat -c %s "$c/checkpoints/latest.ckpt")
  truncate -s 256M "$c/checkpoints/latest.ckpt"  # sparse: no disk space
  expect 2 "latest.ckpt' is 268435456 bytes, more than the " "$bin" --resume "$c"
  grep -qF "metrics rows ('steps' / 'eval_every' + 2)" "$dir/err.txt" || fail "the bound's message: $(cat "$dir/err.txt")"
  [ -z "$setting" ] || grep -qF "at full '$setting'" "$dir/err.txt" ||
    fail "the bound's message names no '$setting': $(cat "$dir/err.txt")"
  grep -qF "previous.ckpt' (" "$dir/err.txt" || fail "no offer of the previous checkpoint: $(cat "$dir/err.txt")"
  local b
  b=$(sed -n 's/.* more than the \([0-9]*\) bytes a checkpoint of this run can hold.*/\1/p' "$dir/err.txt")
  "$py" -c "import sys; b, real, hand = map(int, sys.argv[1:]); sys.exit(not (b >= real and b >= 2 * hand and b <= 2.05 * real + 65536))" \
    "$b" "$real" "$hand" || fail "$run: bound $b vs the real checkpoint's $real bytes and 2 x $hand hand-computed"
  expect 0 "" "$bin" --resume "$c" --resume-previous
}
# smax:3m: N = 3 agents, obs_dim 75, state_dim 72, 8 actions, episodes of at most T = 100 steps.
# An episode: (T+1) N obs and T+1 states (float32), T rewards (float32), (T+1) N masks (uint8),
# T N actions (int32), T terminated and T filled flags, its length (int32).
episode=$(( 101 * 3 * 75 * 4 + 101 * 72 * 4 + 100 * 4 + 101 * 3 * 8 + 100 * 3 * 4 + 2 * 100 + 4 ))
# A transition: o, o' (float32), s, s', the reward, N actions (int32), N masks and N next masks, two flags.
transition=$(( 2 * 3 * 75 * 4 + 2 * 72 * 4 + 4 + 3 * 4 + 2 * 3 * 8 + 2 ))
check_bound "$q" buffer_episodes $(( 20 * episode ))
check_bound "$f" buffer_size $(( 1000 * transition ))
"$bin" --algo facmac --recurrent true --env smax:3m --steps 3000 --num-envs 2 --rollout-length 32 --gru-hidden 16 \
  --critic-hidden 16,16 --mixer-embed 8 --buffer-episodes 10 --batch-episodes 2 --epochs 1 --learning-starts 200 \
  --eval-every 1500 --eval-episodes 2 --checkpoint-every 4 --progress none --out "$dir/rf" || fail "recurrent facmac run failed"
check_bound "$dir/rf/smax-3m/facmac-rnn/seed-0" buffer_episodes $(( 10 * episode ))
# MAPPO, hidden 256 x 2: the actor sees obs + agent id (78 -> 256 -> 256 -> 8), the critic the
# state (72 -> 256 -> 256 -> 1); parameters, Adam's m and v (float32) of both.
params=$(( 78 * 256 + 256 + 256 * 256 + 256 + 256 * 8 + 8 + 72 * 256 + 256 + 256 * 256 + 256 + 256 + 1 ))
"$bin" --algo mappo --env smax:3m --num-envs 4 --hidden 256 --rollout-length 16 --steps 192 --eval-every 64 \
  --eval-episodes 2 --checkpoint-every 1 --progress none --out "$dir/pm" || fail "mappo hidden 256 run failed"
check_bound "$dir/pm/smax-3m/mappo/seed-0" "" $(( 3 * 4 * params ))

# 4. SIGINT / SIGTERM: the current update ends, a checkpoint is written, the resume command named;
#    exit 128 + signal; no .tmp left; the resumed run finishes. A second process is refused (lock).
long=("${ppo[@]}" --steps 1e7 --eval-every 1e6 --checkpoint-every 100000)
for sig in INT TERM; do
  out="$dir/s$sig"
  "$bin" "${long[@]}" --out "$out" 2> "$dir/sig.err" &
  pid=$!
  run="$out/smax-3m/mappo/seed-0"
  for _ in $(seq 600); do [ -f "$run/checkpoints/latest.ckpt" ] && break; sleep 0.05; done
  [ -f "$run/checkpoints/latest.ckpt" ] || fail "no first checkpoint"
  if [ "$sig" = TERM ]; then  # while it runs, a second process on the directory is refused
    expect 2 "is in use by another remarl-train process" "$bin" --resume "$run"
  fi
  kill -s "$sig" "$pid"
  wait "$pid"
  rc=$?
  want=$([ "$sig" = INT ] && echo 130 || echo 143)
  [ "$rc" -eq "$want" ] || fail "SIG$sig: exit $rc, expected $want: $(cat "$dir/sig.err")"
  grep -qF "stopped by SIG$sig after" "$dir/sig.err" || fail "SIG$sig message: $(cat "$dir/sig.err")"
  grep -qF "Continue with: remarl-train --resume $run" "$dir/sig.err" || fail "no resume command: $(cat "$dir/sig.err")"
  [ -z "$(find "$out" -name '*.tmp')" ] || fail "stale .tmp after SIG$sig: $(find "$out" -name '*.tmp')"
done
# A stopped run resumes (here to its budget: a short run stopped by SIGINT at its first update).
"$bin" "${ppo[@]}" --steps 6400 --eval-every 3200 --checkpoint-every 100 --out "$dir/r" 2> /dev/null &
pid=$!
for _ in $(seq 600); do [ -f "$dir/r/smax-3m/mappo/seed-0/checkpoints/latest.ckpt" ] && break; sleep 0.05; done
kill -s INT "$pid"
wait "$pid"
expect 0 "" "$bin" --resume "$dir/r"
grep -q "^6400," "$dir/r/smax-3m/mappo/seed-0/metrics.csv" || fail "the resumed run did not reach 6400 steps"

# 5. A file-size limit: the checkpoint write fails with EFBIG, named, exit 2, no .tmp left.
# (Open MPI's PMIx keeps its shared segments in files too: the hash store needs none.)
(ulimit -f 16; export PMIX_MCA_gds=hash; expect 2 "File too large" "$bin" "${qmix[@]}" --out "$dir/x") || exit 1
grep -qF "latest.ckpt.tmp" "$dir/err.txt" || fail "the EFBIG error does not name the file: $(cat "$dir/err.txt")"
[ -z "$(find "$dir/x" -name '*.tmp')" ] || fail "stale .tmp after EFBIG"

# 6. Combinations that can never train, sizes that cannot fit: refused before training, and the
#    corrected run may use the same --out.
expect 2 "'batch_episodes' = 100 is larger than 'buffer_episodes' = 10" \
  "$bin" "${qbase[@]}" --batch-episodes 100 --buffer-episodes 10 --out "$dir/c"
expect 2 "'learning_starts' = 1000 with 'buffer_size' = 10" \
  "$bin" "${fbase[@]}" --buffer-size 10 --batch-size 10 --learning-starts 1000 --out "$dir/c2"
expect 2 "reduce buffer_episodes" "$bin" "${qbase[@]}" --buffer-episodes 10000000 --batch-episodes 2 --out "$dir/c"
expect 2 "reduce rollout_length" "$bin" "${pbase[@]}" --steps 1e7 --rollout-length 1000000 --out "$dir/c"
expect 0 "replacing it" "$bin" "${qmix[@]}" --out "$dir/c"

# 7. Command-line and config errors: exit 2 with the program's prefix.
expect 2 "remarl-train: " "$bin" --no-such-flag
expect 2 "remarl-train: flag --steps: 'steps' = \"0x10\" is invalid (not a decimal number)" "$bin" --steps 0x10
expect 2 "is not a regular file (it is a directory)" "$bin" --config "$dir"
printf '{"steps": 100, "steps": 200}\n' > "$dir/dup.json"
expect 2 "gives key 'steps' twice" "$bin" --config "$dir/dup.json"
"$py" - "$q/config.json" <<'PY'
import json, sys
c = json.load(open(sys.argv[1]))
c["lr"] = c["lr"] * 2
json.dump(c, open(sys.argv[1], "w"))
PY
expect 2 "settings that differ: lr: " "$bin" --resume "$q"
echo "untrusted_input_test: all checks passed"
