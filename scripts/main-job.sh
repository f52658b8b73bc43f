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
