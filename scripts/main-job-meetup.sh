#!/usr/bin/env bash
# Meet-up part of the main job: installs what is missing, builds remarl in Release and runs the
# recursive-vs-plain gradient ascent of the paper's appendix B with its plots (seconds).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
jobs=$(nproc)
cmake -S . -B build/release -DCMAKE_BUILD_TYPE=Release -DREMARL_BUILD_TESTS=OFF
cmake --build build/release -j "$jobs" --target meetup
out=remarl-out/meetup
./build/release/examples/meetup/meetup --out "$out"
echo "remarl: Meet-up done; plots in $out/"
