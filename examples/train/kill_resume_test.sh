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

python3 - "$dir/straight/$run" "$dir/killed/$run" "$*" <<'PY'
import struct, sys
def rows(path):
    lines = open(path + "/metrics.csv").read().splitlines()
    head = lines[0].split(",")
    w = head.index("wall_seconds")
    return [",".join(f for i, f in enumerate(l.split(",")) if i != w) for l in lines]
def entries(path):
    # Independent reader of the documented checkpoint layout (include/remarl/train/checkpoint.hpp).
    b = open(path + "/checkpoints/latest.ckpt", "rb").read()
    assert b[:8] == b"REMARLCK"
    version, count, payload = struct.unpack_from("<IIQ", b, 8)
    pos, out = 24, {}
    sizes = {1: 8, 2: 8, 3: 4, 4: 8, 5: 1, 6: 1, 7: 4}
    for _ in range(count):
        (klen,) = struct.unpack_from("<H", b, pos); pos += 2
        key = b[pos:pos + klen].decode(); pos += klen
        t, r, c = struct.unpack_from("<BQQ", b, pos); pos += 17
        n = r * c * sizes[t]
        out[key] = b[pos:pos + n]; pos += n
    return out
a, b = rows(sys.argv[1]), rows(sys.argv[2])
assert len(a) > 5, a
if a != b:
    print("metrics differ:\n" + "\n".join(a) + "\n---\n" + "\n".join(b)); sys.exit(1)
ea, eb = entries(sys.argv[1]), entries(sys.argv[2])
keys = [k for k in ea if k.startswith("session/")]
assert len(keys) >= 8, keys
if "--checkpoint-buffer true" in sys.argv[3]:
    assert any("runner/buffer/" in k for k in keys), keys  # the replay buffer is in the checkpoint
if "--value-norm true" in sys.argv[3]:
    assert any("value_norm" in k for k in keys), keys  # the statistics are in the checkpoint
bad = [k for k in keys if ea[k] != eb.get(k)]
if bad:
    print("final learner state differs in", bad); sys.exit(1)
print(f"kill_resume_test: {len(a) - 1} metrics rows and {len(keys)} learner entries identical")
PY
