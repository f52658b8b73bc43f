#!/usr/bin/env bash
# The main job: installs what is missing, builds remarl in Release and runs the short
# recursive-vs-plain training with its plot. Output goes to ./remarl-out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
jobs=$(nproc)
cmake -S . -B build/release -DCMAKE_BUILD_TYPE=Release -DREMARL_BUILD_TESTS=OFF
cmake --build build/release -j "$jobs" --target meetup
out=remarl-out/meetup
./build/release/examples/meetup/meetup --out "$out"
echo "remarl: main job done; plots in $out/"
