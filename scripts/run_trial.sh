#!/usr/bin/env bash
# One live trial through the full ROS 2 stack: every node its own process, started with ros2 run.
#
#   scripts/run_trial.sh --fill F --seed S --robots N --out DIR [--strategy none|positive|soft]
#                        [--eta E] [--rtf R] [--t-end T] [options]
#
# The options are parsed and the parameters resolved by swarm_analysis.launch_params (preset <
# --params file < flags; a flag that disagrees with the file is an error), which writes
# DIR/params.yaml, the one parameter file of every node.
# Starts the recorder (ros2 bag record -> DIR/bag: every topic; with the sim backend the sim's
# ToF streams only with --record-sensors), trial_monitor, N robot_node
# processes and the sim_node (or, --backend bridge, radio_bridge and the virtual_swarm it talks
# to over a pty, or real robots at --port; the arena is then DIR/world.txt), waits for the
# monitor's result, stops every process (SIGINT, then SIGTERM, then SIGKILL, each by its
# process id), prints the result JSON and leaves DIR/result.json, DIR/params.yaml, DIR/pids.txt
# (node name and process id, one a line), DIR/domain.txt and DIR/logs/<node>.log. If a node
# dies, the rest are stopped and the script exits non-zero naming the node and its last log
# lines (a robot or the recorder: the trial goes on without it, and still ends with a result). Every trial
# runs the dashboard node (markers on /viz/arena and /viz/robots, so the bag holds them); with
# --dashboard it also serves the live page. While the trial runs, a status line (sim time, rtf,
# robots decided; from trial_monitor's log) goes to stderr at most once a second.
set -uo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)

usage() {
  cat <<USAGE
usage: run_trial.sh --fill F --seed S --robots N --out DIR [--strategy none|positive|soft]
                    [--eta E] [--rtf R] [--t-end T] [--preset paper|rugbotsim]
                    [--params FILE.yaml] [--sensor ideal|gamma|accelerometer] [--loss P]
                    [--lockstep] [--backend sim|bridge] [--no-record] [--record-sensors]
                    [--domain ID]
                    [--timeout S] [--startup-timeout S] [--camera] [--port DEV] [--world FILE]
                    [--radio-loss P]
                    [--dashboard] [--dashboard-port P]
  --strategy   information sharing: none (u-), positive (u+), soft (u^s) (default: the
               preset's, soft)
  --eta        soft-feedback eta (default: the preset's: paper 1000, rugbotsim 1500)
  --fill       fraction of vibrating tiles, 0..1 (rounded to whole tiles)
  --seed       trial seed (pattern, start poses, motor offsets, robot streams)
  --robots     number of robots, 1..250
  --rtf        real-time factor (sim default 20; ignored with --lockstep; bridge default 1, the
               virtual robots and the bridge's /clock both run at it)
  --t-end      trial time limit, s of sim time (default 1200)
  --out        output folder (created; must not hold a previous trial)
  --preset     robot parameter preset: paper (default) or rugbotsim; it gives every robot
               parameter that neither --params nor a flag sets
  --params     YAML of robot parameters (flat names, docs/parameters.md; e.g. the
               best_params.yaml of swarm-analysis pso, or a trial's params.yaml) on top of the
               preset; a flag wins over it only where both agree: a flag and the file that set
               one parameter to different values are an error naming both
  --sensor     sim sensor model of the sample windows: ideal (clean, tile under the centre),
               gamma (the authors' drawn energies) or accelerometer (fitted to the real robots)
  --loss       broadcast drop probability applied by each receiving robot, 0..1 (default 0)
  --lockstep   the sim waits for every robot each step instead of free-running: the trial
               is then robot by robot the batch engine's trial 0 of --seed
  --backend    sim (default) or bridge: radio_bridge + virtual_swarm (virtual robots and their
               gateway on a pty, driven by the simulated arena), or real robots with --port
  --no-record  do not record a bag
  --record-sensors  sim backend: also record /robot_<i>/tof/* (the sim makes them from the
               poses; they are most of the messages and cost the trial speed,
               docs/live-trial.md). The bridge backend always records its sensor streams.
  --domain     ROS_DOMAIN_ID (default: an exported ROS_DOMAIN_ID, else a random free one in
               1..101); held for the trial's life (a lock file in the temporary folder)
  --timeout    wall-clock limit of the whole trial, whole s (default 1800)
  --startup-timeout
               wall s the trial may take to start: every process up and /clock running
               (default max(120, 60 + 6 per robot); the sim waits 30 + 3 per robot for the
               robots to match, or this long when given)
  --camera     the sim renders the overhead camera and camera_node tracks the robots in it
               (/tracker/poses, /robot_<i>/pose_tracked); sim backend only, keep --rtf low
  --port       bridge backend with real robots: the radio gateway's serial device (no
               virtual_swarm; --rtf must be 1; --world is required)
  --world      bridge backend: world.txt of the arena (published on /arena by the bridge);
               default: the pattern sim_node draws from --seed and --fill
  --radio-loss bridge backend, virtual robots: per-attempt radio loss probability (default 0)
  --dashboard  serve the live view of the trial on http://127.0.0.1:8080/ (the dashboard node)
  --dashboard-port  the page's port (implies --dashboard; 0 = any free port, logged in
               DIR/logs/dashboard.log)
USAGE
}

die() { echo "run_trial: $*" >&2; exit 2; }

if [ ! -f "$ROOT/install/setup.bash" ]; then SETUP_QUIET=1 bash "$ROOT/scripts/setup.sh" || exit 2; fi
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
# every option is parsed and checked, the parameters resolved (preset < --params < flags) and
# DIR/params.yaml written by one Python module; a bad option is one line and exit 2
HELP=""
ASSIGN=$(python -m swarm_analysis.launch_params trial "$@") || exit 2
eval "$ASSIGN"
if [ -n "$HELP" ]; then usage; exit 0; fi

# the trial's domain: --domain, else an exported ROS_DOMAIN_ID, else a free one in 1..101; each
# is held for the trial's life by a lock (fd 9, inherited by every node: a domain stays taken
# while any of them lives), so no two trials on this machine share one
LOCK_DIR="${SWARM_DOMAIN_LOCK_DIR:-/tmp/swarm-inspect-domains}"
(umask 0; mkdir -p "$LOCK_DIR") 2>/dev/null || die "cannot create the domain lock folder $LOCK_DIR"
take_domain() {  # take_domain ID: lock it (fd 9) or fail at once
  (umask 0; : >> "$LOCK_DIR/$1.lock") 2>/dev/null && exec 9>> "$LOCK_DIR/$1.lock" && flock -n 9
}
WANT=${DOMAIN:-${ROS_DOMAIN_ID:-}}
if [ -n "$WANT" ]; then
  [[ "$WANT" =~ ^[0-9]+$ ]] && [ "$WANT" -le 101 ] || die "ROS_DOMAIN_ID=$WANT is out of range: must be an integer in [0, 101]"
  take_domain "$WANT" || die "ROS_DOMAIN_ID $WANT is taken by another trial on this machine (lock $LOCK_DIR/$WANT.lock); give another or none"
  export ROS_DOMAIN_ID=$WANT
else
  ROS_DOMAIN_ID=""
  for _ in $(seq 1 300); do
    d=$(( 1 + RANDOM % 101 ))
    if take_domain "$d"; then ROS_DOMAIN_ID=$d; break; fi
  done
  [ -n "$ROS_DOMAIN_ID" ] || die "no free ROS_DOMAIN_ID in 1..101 (locks in $LOCK_DIR)"
  export ROS_DOMAIN_ID
fi
echo "domain $ROS_DOMAIN_ID" > "$OUT/domain.txt"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export SWARM_DIE_WITH_PARENT=1   # nodes exit if this script dies without stopping them
export PYTHONUNBUFFERED=1
ROBOT_IDS=$(seq -s, 1 "$ROBOTS")

# bridge backend: the arena is a world.txt file (for real robots, the physical arena's); the
# bridge announces it on /arena, the virtual robots' World uses it
if [ "$BACKEND" = bridge ]; then
  WORLD_FILE="$OUT/world.txt"
  if [ -n "$WORLD" ]; then
    cp "$WORLD" "$WORLD_FILE" || die "cannot copy --world '$WORLD'"
  else
    python - "$SEED" "$FILL" "$ROBOTS" "$WORLD_FILE" <<'PY' || die "cannot write $WORLD_FILE"
import sys
from swarm_sim.core.arena import save_world
from swarm_sim.core.world import trial_setup, WorldConfig
seed, fill, n, path = int(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
save_world(trial_setup(seed, 0, WorldConfig(n_robots=n, fill=fill)).pattern, path)  # sim_node's
PY
  fi
fi

# compile (or load from the cache) the core's kernels once, not in every node at the same time
python -c 'from swarm_sim.core.live import warm_up; warm_up()' || die "the core does not load (see above)"

declare -A PID
ORDER=()
start() {  # start NAME cmd...
  local name=$1; shift
  "$@" > "$OUT/logs/$name.log" 2>&1 &
  PID[$name]=$!
  ORDER+=("$name")
  echo "$name $!" >> "$OUT/pids.txt"
}
stop_all() {
  local name pid
  # the source of /clock first (so nothing steps on while the robots stop), the recorder last
  # (so it sees everything the others published)
  for name in sim_node virtual_swarm radio_bridge; do
    [ -n "${PID[$name]:-}" ] && kill -INT "${PID[$name]}" 2>/dev/null
  done
  wait_gone 5 sim_node virtual_swarm radio_bridge
  local others=()
  for name in "${ORDER[@]}"; do
    [ "$name" = recorder ] && continue
    others+=("$name")
    pid=${PID[$name]}; kill -INT "$pid" 2>/dev/null
  done
  wait_gone 10 "${others[@]}"  # not the recorder: it is still recording
  if [ -n "${PID[recorder]:-}" ]; then kill -INT "${PID[recorder]}" 2>/dev/null; wait_gone 15 recorder; fi
  for name in "${ORDER[@]}"; do kill -TERM "${PID[$name]}" 2>/dev/null; done
  wait_gone 3 "${ORDER[@]}"
  for name in "${ORDER[@]}"; do kill -KILL "${PID[$name]}" 2>/dev/null; done
  for name in "${ORDER[@]}"; do wait "${PID[$name]}" 2>/dev/null; done
}
yaml_str() {  # a -p value read as a string whatever it looks like (a folder named 1, true, ...)
  local q="'"; printf "'%s'" "${1//$q/$q$q}"
}
mono_cs() {  # a monotonic clock, centiseconds (the wall clock may be stepped while a trial runs)
  local up; read -r up _ < /proc/uptime; echo $(( 10#${up/./} ))
}
wait_gone() {  # wait_gone SECONDS names...
  local limit=$1; shift
  local end=$(( $(mono_cs) + limit * 100 )) name alive
  while [ "$(mono_cs)" -lt "$end" ]; do
    alive=0
    for name in "$@"; do [ -n "${PID[$name]:-}" ] && kill -0 "${PID[$name]}" 2>/dev/null && alive=1; done
    [ "$alive" = 0 ] && return 0
    sleep 0.1
  done
}
tail_log() { echo "--- last lines of $OUT/logs/$1.log:" >&2; tail -n 15 "$OUT/logs/$1.log" >&2; }
trap 'stop_all' EXIT
trap 'echo "run_trial: interrupted" >&2; exit 130' INT TERM

RA=(--ros-args --params-file "$PARAM_FILE")
if [ "$RECORD" = true ]; then
  EXCLUDE=()
  if [ "$BACKEND" = sim ] && [ "$RECORD_SENSORS" = false ]; then
    EXCLUDE=(--exclude-regex '^/robot_[0-9]+/tof/(center|left|right)$')
  fi
  start recorder ros2 bag record -a -o "$OUT/bag" --use-sim-time "${EXCLUDE[@]}"
fi
start trial_monitor ros2 run swarm_analysis trial_monitor "${RA[@]}" \
  -p "robot_ids:=[$ROBOT_IDS]" -p "output:=$(yaml_str "$OUT/result.json")" -p "trial_id:=$(yaml_str "$(basename "$OUT")")" \
  -p "parameters_file:=$PARAM_FILE" -p "startup_timeout_s:=$STARTUP_TIMEOUT_S"
if [ "$CAMERA" = true ]; then  # before the sim, so that it sees the first frames
  start camera_node ros2 run swarm_tracker camera_node "${RA[@]}" -p "camera_info_topic:=/camera/camera_info" \
    -p "qos_overrides./camera/image_raw.subscription.reliability:=reliable"  # 2 MB frames: see swarm_tracker/qos.py
fi
start dashboard ros2 run swarm_analysis dashboard "${RA[@]}" -p "http_port:=$HTTP_PORT"
SOURCE=request; [ "$BACKEND" = bridge ] && SOURCE=stream  # the bridge streams the IMU
for i in $(seq 1 "$ROBOTS"); do
  start "robot_$i" ros2 run swarm_robot robot_node "${RA[@]}" -p "robot_id:=$i" -p "sample_source:=$SOURCE" -r "__ns:=/robot_$i" -r "__node:=robot_node"
done
if [ "$BACKEND" = sim ]; then
  EXTRA=1; [ "$RECORD" = true ] && EXTRA=2  # the dashboard node (and the recorder)
  start sim_node ros2 run swarm_sim sim_node "${RA[@]}" -p "rtf:=$RTF" -p "lockstep:=$LOCKSTEP" -p "sensor:=$SENSOR" -p "extra_subscribers:=$EXTRA" -p "wait_for_robots_s:=$WAIT_FOR_ROBOTS_S" -p "camera:=$CAMERA" \
    -p "t_stop:=$T_STOP"
else
  # the bridge publishes /clock (trial time) and /arena, so every other node runs as in a sim trial
  if [ -z "$PORT" ]; then
    PORT="$OUT/gateway.pty"
    start virtual_swarm ros2 run swarm_sim virtual_swarm "${RA[@]}" -p "pty_link:=$PORT" -p "rtf:=$RTF" \
      -p "sensor:=$SENSOR" -p "world_file:=$WORLD_FILE" -p "radio_loss:=$RADIO_LOSS"
  fi
  RAW_READERS=0; [ "$RECORD" = true ] && RAW_READERS=1  # the recorder: the bag from the first frame
  start radio_bridge ros2 run swarm_sim radio_bridge "${RA[@]}" -p "port:=$PORT" -p "publish_clock:=true" \
    -p "time_scale:=$RTF" -p "world_file:=$WORLD_FILE" -p "raw_readers:=$RAW_READERS"
fi

deadline=$(( $(mono_cs) + TIMEOUT * 100 ))
died=()
status_at=0 status_shown=""
show_status() {  # trial_monitor's latest status line, at most once a second, on stderr
  local now line
  now=$(date +%s)
  [ "$now" -gt "$status_at" ] || return 0
  status_at=$now
  line=$(grep -a 'status: ' "$OUT/logs/trial_monitor.log" 2>/dev/null | tail -n 1 | sed 's/.*status: //')
  [ -n "$line" ] && [ "$line" != "$status_shown" ] || return 0
  status_shown=$line
  if [ -t 2 ]; then printf '\rrun_trial: %s\033[K' "$line" >&2; else echo "run_trial: $line" >&2; fi
}
while :; do
  if ! kill -0 "${PID[trial_monitor]}" 2>/dev/null; then break; fi
  show_status
  for name in "${ORDER[@]}"; do
    [ "$name" = trial_monitor ] && continue
    if ! kill -0 "${PID[$name]}" 2>/dev/null && [[ ! " ${died[*]} " =~ " $name " ]]; then
      died+=("$name")
      echo "run_trial: node '$name' died during the trial" >&2
      tail_log "$name"
      case "$name" in
        robot_*) ;;  # the monitor reports it lost; the trial goes on for the others
        recorder) echo "run_trial: the trial goes on without its bag (the result does not depend on it)" >&2 ;;
        *) echo "run_trial: stopping the trial" >&2; exit 1 ;;
      esac
    fi
  done
  if [ "$(mono_cs)" -ge "$deadline" ]; then
    echo "run_trial: the trial did not end within --timeout $TIMEOUT s" >&2; exit 1
  fi
  sleep 0.2
done
wait "${PID[trial_monitor]}"; monitor_rc=$?
[ -t 2 ] && [ -n "$status_shown" ] && echo >&2
stop_all; trap - EXIT

if [ -f "$OUT/result.json" ]; then cat "$OUT/result.json"; else
  echo "run_trial: trial_monitor wrote no result (exit $monitor_rc)" >&2; tail_log trial_monitor; exit 1
fi
if [[ " ${died[*]} " =~ " recorder " ]] && [ -d "$OUT/bag" ]; then
  # the recorder completes its bag on disk every second; reindex rebuilds metadata.yaml from
  # what it wrote before it died
  ros2 bag reindex "$OUT/bag" > "$OUT/logs/reindex.log" 2>&1 \
    && echo "run_trial: recorder_died: $OUT/bag reindexed (messages up to its last flush)" >&2 \
    || echo "run_trial: recorder_died: $OUT/bag could not be reindexed (see $OUT/logs/reindex.log)" >&2
fi
if [ ${#died[@]} -gt 0 ]; then
  echo "run_trial: the trial ended without ${died[*]} (see $OUT/logs/): a robot that died is lost in the result" >&2
  exit 1
fi
if [ "$monitor_rc" -ne 0 ]; then echo "run_trial: trial_monitor exited $monitor_rc" >&2; tail_log trial_monitor; exit 1; fi
exit 0
