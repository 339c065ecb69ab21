#!/usr/bin/env bash
# K live trials over seeds and strategies through the full ROS 2 stack, summarised like the
# batch CLI: the paper's "10 real experiments", here with every robot a ROS node.
#
#   scripts/run_experiment.sh --trials K [--seed S] [--strategies "none positive soft"]
#                             [--fill F] [--robots N] [--out DIR] [run_trial.sh options...]
#
# Trial k of strategy X runs scripts/run_trial.sh with --seed S+k into DIR/X/seed_<S+k>/ (the
# same seeds for every strategy: paired, as the batch engine's compare). Then
# `swarm-analysis live-summary DIR --json` prints the summary and writes DIR/summary.json and
# DIR/records.csv. A failed trial is reported and counted; the others still run. While a trial
# runs, its status line (sim time, rtf, robots decided: run_trial.sh's) goes to stderr at most
# once a second.
set -uo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

die() { echo "run_experiment: $*" >&2; exit 2; }
TRIALS="" SEED=1 STRATEGIES="none positive soft" FILL=0.48 ROBOTS=5 OUT="" PASS=()
while [ $# -gt 0 ]; do
  case "$1" in
    --trials) TRIALS="${2:-}"; shift 2 ;;
    --seed) SEED="${2:-}"; shift 2 ;;
    --strategies) STRATEGIES="${2:-}"; shift 2 ;;
    --fill) FILL="${2:-}"; shift 2 ;;
    --robots) ROBOTS="${2:-}"; shift 2 ;;
    --out) OUT="${2:-}"; shift 2 ;;
    -h|--help) sed -n '2,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) PASS+=("$1"); shift ;;
  esac
done
[[ "$TRIALS" =~ ^[0-9]+$ ]] && [ "$TRIALS" -ge 1 ] || die "--trials '$TRIALS' is not allowed: give an integer >= 1"
[[ "$SEED" =~ ^[0-9]+$ ]] || die "--seed '$SEED' is not allowed: give a non-negative integer"
for s in $STRATEGIES; do
  case "$s" in none|positive|soft) ;; *) die "strategy '$s' is not allowed: use none, positive, soft" ;; esac
done
OUT="${OUT:-results/live_$(date +%Y%m%d_%H%M%S)}"
mkdir -p "$OUT" || die "cannot create '$OUT'"

failed=0
n_total=$(( $(wc -w <<< "$STRATEGIES") * TRIALS )) n_done=0 trial_pid=""
trap '[ -n "$trial_pid" ] && kill -INT "$trial_pid" 2>/dev/null; wait; exit 130' INT TERM
for s in $STRATEGIES; do
  for k in $(seq 0 $((TRIALS - 1))); do
    seed=$((SEED + k))
    dir="$OUT/$s/seed_$seed"
    n_done=$((n_done + 1))
    if [ -f "$dir/result.json" ]; then echo "run_experiment: $dir done already, kept"; continue; fi
    rm -rf "$dir"
    echo "run_experiment: $s seed $seed" >&2
    err="$OUT/$s.seed_$seed.stderr"
    bash "$ROOT/scripts/run_trial.sh" --strategy "$s" --seed "$seed" --fill "$FILL" \
      --robots "$ROBOTS" --out "$dir" "${PASS[@]}" > "$OUT/$s.seed_$seed.stdout" 2> "$err" &
    trial_pid=$!
    shown=""
    while kill -0 "$trial_pid" 2>/dev/null; do  # the trial's status line, once a second
      line=$(grep -a '^run_trial: sim ' "$err" 2>/dev/null | tail -n 1)
      if [ -n "$line" ] && [ "$line" != "$shown" ]; then
        shown=$line
        echo "run_experiment: trial $n_done/$n_total ($s seed $seed): ${line#run_trial: }" >&2
      fi
      sleep 1
    done
    if ! wait "$trial_pid"; then
      failed=$((failed + 1))
      echo "run_experiment: trial $s seed $seed failed (see $OUT/$s.seed_$seed.stderr)" >&2
    fi
  done
done
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
swarm-analysis live-summary "$OUT" --json
rc=$?
[ "$failed" -eq 0 ] || { echo "run_experiment: $failed trial(s) failed" >&2; exit 1; }
exit $rc
