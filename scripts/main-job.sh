#!/usr/bin/env bash
# The main job: installs what is missing, builds remarl in Release, and runs the two short
# recursive-vs-plain trainings with their plots:
#  1. the paper's Meet-up game (appendix B), plain vs recursive gradient ascent (seconds);
#  2. ReMAPPO (K = 2) vs MAPPO on smax:3m, 2 seeds each, 5e5 env steps (under 2 minutes on a quiet 2-core machine).
# Output: remarl-out/meetup/ and remarl-out/smax/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/main-job-meetup.sh
bash scripts/main-job-smax.sh
# The Python module (docs/python.md), when pybind11 was found: PYTHONPATH=build/release/python.
if cmake --build build/release --target help | grep -q remarl_python; then
  cmake --build build/release -j "$(nproc)" --target remarl_python
  PYTHONPATH=build/release/python /usr/bin/python3 examples/python/smax_random.py --steps 200
fi
