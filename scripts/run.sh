#!/usr/bin/env bash
# Set up (if needed) and run the main job on its default configuration: one live trial through
# the full ROS 2 stack, 5 robots, soft feedback (eta = 1000), f = 0.48, the paper's P*, every
# node its own process (scripts/run_trial.sh), recorded to a bag. Prints the result JSON.
#   bash scripts/run.sh [run_trial.sh options to override, e.g. --seed 7 --rtf 10]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$ROOT/scripts/setup.sh"
OUT="$ROOT/results/trial_$(date +%Y%m%d_%H%M%S)"
exec bash "$ROOT/scripts/run_trial.sh" --strategy soft --eta 1000 --fill 0.48 --seed 1 \
  --robots 5 --out "$OUT" "$@"
