#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite: lint, then every test tier.
#   bash scripts/test.sh [--stress] [pytest args...]
# --stress: run it on a busy machine: one CPU-bound process per core (nproc) for the whole run,
# started here and stopped here by their pids, whatever the tests do. Every test must pass so.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
STRESS=false
if [ "${1:-}" = --stress ]; then
  STRESS=true
  shift
fi
bash "$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
cd "$ROOT"
echo "lint: ruff check"
ruff check .
BUSY_PIDS=()
stop_busy() {
  local pid
  for pid in "${BUSY_PIDS[@]}"; do
    kill -KILL "$pid" 2>/dev/null || true
    wait "$pid" 2>/dev/null || true
  done
  BUSY_PIDS=()
}
if [ "$STRESS" = true ]; then
  trap stop_busy EXIT
  trap 'stop_busy; exit 130' INT TERM
  for _ in $(seq "$(nproc)"); do
    python -c 'while True: pass' &
    BUSY_PIDS+=("$!")
  done
  echo "stress: ${#BUSY_PIDS[@]} CPU-bound processes (pids ${BUSY_PIDS[*]}) for the whole run"
fi
python -m pytest "$@"
if [ $# -eq 0 ]; then
  # the batch engine once more with bounds checks compiled in: an out-of-bounds write in a
  # kernel fails here instead of corrupting memory (own cache, not to clobber the normal one)
  echo "batch engine with NUMBA_BOUNDSCHECK=1"
  NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR="$ROOT/build/numba-boundscheck" python -m pytest -q \
    -m 'not slow' src/swarm_sim/test/test_batch.py src/swarm_sim/test/test_one_rule.py
fi
