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
