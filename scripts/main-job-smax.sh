#!/usr/bin/env bash
# ReMAPPO (K = 2) vs MAPPO on smax:3m, 2 seeds each, then the comparison plot.
# Settings: the 2e6-step recipe (examples/train/smax3m_{remappo,mappo}.json: 4 epochs x 32
# minibatches, lr 2e-3, no entropy bonus) cut to 5e5 env steps per run and 128 evaluation
# episodes; about 1.5 minutes of training in total on 2 cores (docs/training.md#main-job).
# Output: remarl-out/smax/ (run directories,
# smax3m_win_rate.{png,svg,csv}, smax3m_win_rate_vs_gradients.{png,svg,csv}).
# Override with STEPS=1e6 SEEDS=0-2 THREADS=2 bash scripts/main-job-smax.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
steps=${STEPS:-5e5}
seeds=${SEEDS:-0,1}
threads=${THREADS:-$(nproc)}
out=remarl-out/smax
cmake -S . -B build/release -DCMAKE_BUILD_TYPE=Release -DREMARL_BUILD_TESTS=OFF -DREMARL_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build build/release -j "$(nproc)" --target remarl-train
train=./build/release/examples/train/remarl-train
rm -rf "$out"
start=$(date +%s)
for algo in mappo remappo; do
  "$train" --config "examples/train/smax3m_$algo.json" --steps "$steps" --seeds "$seeds" \
    --eval-episodes 128 --threads "$threads" --out "$out"
done
echo "remarl: trained 2 algorithms x seeds $seeds in $(( $(date +%s) - start )) s"
# Debian's python3 carries matplotlib (a pyenv or venv python on PATH may not).
py=/usr/bin/python3
[ -x "$py" ] || py=python3
"$py" tools/plot.py runs "$out/smax-3m" --out "$out/smax3m_win_rate" \
  --title "smax:3m, greedy evaluation win rate ($steps env steps)"
"$py" tools/plot.py runs "$out/smax-3m" --x gradient_evaluations --out "$out/smax3m_win_rate_vs_gradients" \
  --title "smax:3m, win rate at equal compute"
echo "remarl: main job done; plots in $out/"
