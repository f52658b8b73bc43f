#!/usr/bin/env bash
# Regenerates tests/fuzz/corpus/ (the fuzz targets' committed seed inputs; README.md).
# Usage: tests/fuzz/make_corpus.sh path/to/remarl-train
# The checkpoints come from tiny real runs of remarl-train with tests/fuzz/configs/*.json (the
# same files train_resume_fuzz resolves its settings from, so their fingerprints match); each
# run's previous.ckpt is a mid-run checkpoint (finished = 0), so a resume from it trains. The
# other targets' seeds are written below from fixed texts and bytes. A remarl-train built without
# MuJoCo skips the mujoco:* configs.
set -euo pipefail
bin=$(realpath "$1")
here=$(cd "$(dirname "$0")" && pwd)
corpus=$here/corpus
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
rm -rf "$corpus"
mkdir -p "$corpus"/{checkpoint_reader,train_resume,train_config,remarl_env,smax_replay,mujoco_replay}

for cfg in "$here"/configs/*.json; do
  name=$(basename "$cfg" .json)
  if ! "$bin" --config "$cfg" --out "$scratch/$name" 2> "$scratch/$name.err"; then
    if grep -q "mujoco" "$cfg" && grep -q "unknown environment family\|known families" "$scratch/$name.err"; then
      echo "make_corpus: $name skipped (this remarl-train has no MuJoCo)" >&2
      continue
    fi
    cat "$scratch/$name.err" >&2
    exit 1
  fi
  ckpt=$(find "$scratch/$name" -name previous.ckpt)
  cp "$ckpt" "$corpus/train_resume/$name.ckpt"
done
# The reader's seeds: the smallest real checkpoint, and an empty one (header and checksum only).
small=$(ls -S "$corpus"/train_resume/*.ckpt | tail -n 1)
cp "$small" "$corpus/checkpoint_reader/$(basename "$small")"
/usr/bin/python3 - "$corpus/checkpoint_reader/empty.ckpt" <<'PY'
import struct, sys
body = b"REMARLCK" + struct.pack("<IIQ", 1, 0, 0)
h = 0xCBF29CE484222325
for b in body:
    h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
open(sys.argv[1], "wb").write(body + struct.pack("<Q", h))
PY

# train_config: a config file, NUL, then NUL-separated flags (the configs alone are inputs too).
i=0
for cfg in "$here"/configs/*.json "$here"/../../examples/train/*.json; do
  i=$((i + 1))
  cp "$cfg" "$corpus/train_config/config-$i"
done
/usr/bin/python3 - "$corpus" <<'PY'
import sys
def put(name, *parts):
    open(f"{sys.argv[1]}/{name}", "wb").write(b"\0".join(p.encode() for p in parts))
put("train_config/flags-1", '{"algo": "qmix", "seeds": [0, 3]}', "--steps", "2e4", "--num-envs", "8")
put("train_config/flags-2", "{}", "--algo", "remappo", "--k", "3", "--seeds", "0-2,7", "--env", "smax:2s3z")
put("train_config/flags-3", '{"env": "mujoco:HalfCheetah-2x3", "algo": "facmac"}', "--actor-hidden", "32,32")
# remarl_env: NUL-separated arguments.
put("remarl_env/info", "smax:3m", "--info")
put("remarl_env/random", "smax:2s3z", "--random-episodes", "3", "--seed", "5", "--num-envs", "2")
put("remarl_env/record", "smax:3m", "--record", "replay.jsonl", "--seed", "1")
put("remarl_env/mujoco-info", "mujoco:HalfCheetah-2x3", "--info")
put("remarl_env/mujoco-record", "mujoco:Hopper-3x1", "--record", "replay.jsonl")
PY

# Replay writers: a map or task byte, option bytes, a seed, then actions (fixed pseudo-random bytes).
/usr/bin/python3 - "$corpus" <<'PY'
import random, sys
rng = random.Random(0)
for k in range(4):
    open(f"{sys.argv[1]}/smax_replay/episode-{k}", "wb").write(bytes([k]) + bytes(rng.randrange(256) for _ in range(8 + 300)))
    open(f"{sys.argv[1]}/mujoco_replay/episode-{k}", "wb").write(
        bytes([k, 40, 0, 1, 1, 0]) + bytes(rng.randrange(256) for _ in range(8 + 400)))
PY
du -sh "$corpus"
