#!/usr/bin/env bash
# Do two remarl-train binaries train bit for bit alike? Runs one short configuration of every
# learner family (PPO: MAPPO/ReMAPPO recipes, IPPO K=2 with value norm, ReMAPPO K=3 self clip,
# HAPPO K=1/2, POLA, recurrent MAPPO/ReMAPPO/IPPO; off-policy: FACMAC, ReFACMAC K=3, MADDPG,
# ReMADDPG per-agent on HalfCheetah-2x3 when both binaries have MuJoCo, FACMAC VDN-S and ReFACMAC
# on smax:3m; value-based: QMIX, VDN double-Q, IQL) with each binary and compares every
# metrics.csv with the wall-clock column left out. A refactoring that claims "bit-identical
# metrics" is checked with this (docs/architecture.md#bit-identity).
# SPDX-License-Identifier: MIT
#
# Usage: bash scripts/bit_identity.sh BINARY_A BINARY_B [OUT_DIR]
#   BIT_ONLY=REGEX runs only the configurations whose name matches (e.g. BIT_ONLY='_hc|_pa').
#   BIT_NEW_COLUMNS=REGEX leaves out, besides wall_seconds, the columns whose name matches in
#   full, for a binary that adds diagnostic columns (e.g. BIT_NEW_COLUMNS='level_effect_[0-9]+').
#   exit 0: every run matched; 1: a run differs or is missing; 2: usage or a run failed.
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: bash scripts/bit_identity.sh BINARY_A BINARY_B [OUT_DIR]" >&2; exit 2; }
A=$1 B=$2 OUT=${3:-bit-identity}
here=$(cd "$(dirname "$0")/.." && pwd)
C=$here/examples/train
for b in "$A" "$B"; do [ -x "$b" ] || { echo "bit_identity.sh: '$b' is not an executable" >&2; exit 2; }; done
has_mujoco() {  # a binary without MuJoCo calls the family unknown, one with it the task
  local said
  said=$("$1" --env mujoco:NoSuchTask --steps 1 --out "$OUT/probe" 2>&1 || true)
  [[ $said == *"unknown mujoco task"* ]]
}

S="--env smax:3m --num-envs 16 --rollout-length 64 --hidden 64 --eval-episodes 16 --eval-every 10240 --threads 2 --progress none"
H="--env mujoco:HalfCheetah-2x3 --actor-hidden 64,64 --critic-hidden 64,64 --start-steps 500 --learning-starts 500 --collect-steps 500 --eval-every 1000 --eval-episodes 2 --steps 3000 --seeds 0 --progress none --threads 1"
M="--env smax:3m --actor-hidden 64,64 --critic-hidden 64,64 --start-steps 500 --learning-starts 500 --collect-steps 500 --eval-every 1000 --eval-episodes 8 --steps 3000 --seeds 1 --progress none --threads 1"
V="--env smax:3m --hidden 32 --num-envs 8 --steps 2e4 --eval-every 5000 --eval-episodes 8 --batch-episodes 8 --epochs 2 --seeds 0 --progress none --threads 1"

runs() {  # one "NAME FLAGS..." per line
  echo "mappo_recipe --config $C/smax3m_mappo.json --steps 1e5 --seeds 0 --threads 2 --eval-episodes 32 --progress none"
  echo "remappo_recipe --config $C/smax3m_remappo.json --steps 1e5 --seeds 0 --threads 2 --eval-episodes 32 --progress none"
  echo "ippo_k2_vn --algo ippo --k 2 --value-norm true --steps 4e4 --seeds 1 $S"
  echo "remappo_self --algo remappo --k 3 --ratio-clip self --steps 4e4 --seeds 2 $S"
  echo "happo --algo happo --steps 4e4 --seeds 0 $S"
  echo "happo_k2 --algo happo --k 2 --steps 4e4 --seeds 0 $S"
  echo "pola --algo pola --steps 2e4 --seeds 0 $S"
  echo "mappo_rec --algo mappo --recurrent true --gru-hidden 32 --sequence-length 16 --steps 4e4 --seeds 0 $S"
  echo "remappo_rec --algo remappo --recurrent true --gru-hidden 32 --steps 4e4 --seeds 0 $S"
  echo "ippo_rec --algo ippo --recurrent true --gru-hidden 32 --sequence-length 32 --steps 4e4 --seeds 0 $S"
  if has_mujoco "$A" && has_mujoco "$B"; then
    echo "facmac_hc --algo facmac $H"
    echo "refacmac_hc --algo refacmac --k 3 $H"
    echo "maddpg_hc --algo maddpg $H"
    echo "remaddpg_pa --algo remaddpg --maddpg-critic per-agent $H"
  else
    echo "bit_identity.sh: a binary has no MuJoCo: the HalfCheetah-2x3 runs are skipped" >&2
  fi
  echo "facmac_smax --algo facmac --mixer vdn-s $M"
  echo "refacmac_smax --algo refacmac $M"
  echo "qmix --algo qmix $V"
  echo "vdn --algo vdn --double-q true $V"
  echo "iql --algo iql $V"
}

mkdir -p "$OUT"
status=0
while read -r name flags; do
  [ -n "${BIT_ONLY:-}" ] && [[ ! $name =~ $BIT_ONLY ]] && continue
  for side in a b; do
    bin=$A; [ $side = b ] && bin=$B
    rm -rf "${OUT:?}/$side/$name"
    # shellcheck disable=SC2086  # the flags are word lists on purpose
    if ! "$bin" $flags --out "$OUT/$side/$name" > "$OUT/$side-$name.log" 2>&1; then
      echo "bit_identity.sh: $name failed with $bin (see $OUT/$side-$name.log)" >&2; exit 2
    fi
  done
  echo "ran $name"
done < <(runs)

py=/usr/bin/python3; [ -x "$py" ] || py=python3
"$py" - "$OUT/a" "$OUT/b" "${BIT_NEW_COLUMNS:-}" <<'EOF' || status=1
import csv, os, re, sys
a, b, new = sys.argv[1], sys.argv[2], sys.argv[3]
def rows(p):
    r = list(csv.reader(open(p, newline="")))
    keep = [i for i, c in enumerate(r[0]) if c != "wall_seconds" and not (new and re.fullmatch(new, c))]
    return [[row[i] for i in keep] for row in r]
bad = n = 0
for root, _, files in sorted(os.walk(a)):
    if os.path.relpath(root, a).split(os.sep)[0] == "probe":
        continue
    for f in files:
        if f != "metrics.csv":
            continue
        p = os.path.join(root, f); q = os.path.join(b, os.path.relpath(p, a)); n += 1
        same = os.path.exists(q) and rows(p) == rows(q)
        bad += not same
        print(("same    " if same else "DIFFERS ") + os.path.relpath(p, a), f"({len(rows(p)) - 1} rows)")
print(f"{n - bad} of {n} metrics.csv files bit-identical (wall_seconds" + (f" and /{new}/" if new else "") + " aside)")
sys.exit(1 if bad or n == 0 else 0)
EOF
exit $status
