#!/usr/bin/env bash
# End-to-end check of `remarl-train --resume` on the real binary (MAPPO/ReMAPPO on smax:3m):
# a run killed with SIGKILL between checkpoints and resumed must write the same metrics.csv rows
# (every column except wall_seconds) and the same final learner state as an uninterrupted run.
# Usage: kill_resume_test.sh path/to/remarl-train SCRATCH_DIR [EXTRA FLAGS...]
# (extra flags reach every run, e.g. --value-norm true to cover the ValueNorm statistics).
# KILL_RESUME_ARGS (the run's flags, replacing the ReMAPPO ones) and KILL_RESUME_RUN (its run
# directory below --out) select another algorithm, e.g. ReFACMAC on mujoco:HalfCheetah-2x3.
set -euo pipefail
bin=$1
dir=$2
shift 2
rm -rf "$dir"
mkdir -p "$dir"
if [ -n "${KILL_RESUME_ARGS:-}" ]; then
  read -r -a args <<< "$KILL_RESUME_ARGS"
  args+=(--progress none "$@")
else
  args=(--algo remappo --k 2 --env smax:3m --steps 1.2e5 --num-envs 8 --rollout-length 64 --eval-every 5e3
        --eval-episodes 8 --checkpoint-every 4 --hidden 32 --progress none "$@")
fi
run="${KILL_RESUME_RUN:-smax-3m/remappo/seed-0}"

"$bin" "${args[@]}" --threads 1 --out "$dir/straight"

"$bin" "${args[@]}" --threads 2 --out "$dir/killed" &
pid=$!
# Wait for the second evaluation row (of ~25), then kill it between checkpoints, well before its end.
for _ in $(seq 1 600); do
  rows=0
  [ -f "$dir/killed/$run/metrics.csv" ] && rows=$(wc -l < "$dir/killed/$run/metrics.csv")
  [ "$rows" -ge 3 ] && break
  sleep 0.05
done
sleep 0.05
if ! kill -9 "$pid" 2>/dev/null; then
  echo "kill_resume_test: the run finished before it could be killed; make it longer" >&2
  exit 1
fi
wait "$pid" 2>/dev/null || true
echo "kill_resume_test: killed after $(($(wc -l < "$dir/killed/$run/metrics.csv") - 1)) metrics rows"

"$bin" --resume "$dir/killed" --threads 1 --progress none

expect=()
[[ "$*" == *"--checkpoint-buffer true"* ]] && expect+=(--expect-key runner/buffer/)  # the replay buffer is in the checkpoint
[[ "$*" == *"--value-norm true"* ]] && expect+=(--expect-key value_norm)  # the statistics are in the checkpoint
python3 "$(dirname "$0")/compare_runs.py" "$dir/straight/$run" "$dir/killed/$run" --min-rows 5 --label kill_resume_test \
  "${expect[@]}"
