#!/usr/bin/env bash
# Set up (if needed) and run the main job on its default configuration.
# For now: the two-node demo (a talker broadcasts swarm opinions, a listener prints them),
# each node its own process started with `ros2 run`, on a private ROS domain.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bash "$ROOT/scripts/setup.sh"
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 1 + RANDOM % 101 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
  for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
}
trap cleanup EXIT

ros2 run swarm_robot opinion_listener --ros-args -p count:=10 -p timeout_s:=30.0 &
pids+=($!)
ros2 run swarm_robot opinion_talker --ros-args -p count:=10 -p sender_id:=1 &
pids+=($!)
wait "${pids[0]}"
