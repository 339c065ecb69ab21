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

if [ ! -f "$ROOT/install/setup.bash" ]; then SETUP_QUIET=1 bash "$ROOT/scripts/setup.sh" || exit 2; fi
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
die() { echo "run_experiment: $*" >&2; exit 2; }
# the options (and the run_trial.sh options passed on, for every strategy) are parsed and
# checked by one Python module: a bad one is one line and exit 2, before any trial starts
HELP="" PASS=()
ASSIGN=$(python -m swarm_analysis.launch_params experiment "$@") || exit 2
eval "$ASSIGN"
if [ -n "$HELP" ]; then sed -n '2,12p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; exit 0; fi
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
swarm-analysis live-summary "$OUT" --json
rc=$?
[ "$failed" -eq 0 ] || { echo "run_experiment: $failed trial(s) failed" >&2; exit 1; }
exit $rc
