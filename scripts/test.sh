#!/usr/bin/env bash
# Set up (if needed) and run the whole test suite: lint, then every test tier.
#   bash scripts/test.sh [pytest args...]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
cd "$ROOT"
echo "lint: ruff check"
ruff check .
python -m pytest "$@"
if [ $# -eq 0 ]; then
  # the batch engine once more with bounds checks compiled in: an out-of-bounds write in a
  # kernel fails here instead of corrupting memory (own cache, not to clobber the normal one)
  echo "batch engine with NUMBA_BOUNDSCHECK=1"
  NUMBA_BOUNDSCHECK=1 NUMBA_CACHE_DIR="$ROOT/build/numba-boundscheck" python -m pytest -q \
    -m 'not slow' src/swarm_sim/test/test_batch.py src/swarm_sim/test/test_one_rule.py
fi
