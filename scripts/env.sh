# Source this file (bash) to use swarm-inspect: the venv, the workspace and the ros2 front end.
#   source scripts/env.sh
_swarm_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export VIRTUAL_ENV="$_swarm_root/.venv"
case ":$PATH:" in *":$VIRTUAL_ENV/bin:"*) ;; *) export PATH="$VIRTUAL_ENV/bin:$PATH" ;; esac
# the ROS prefix from the wheels, then the workspace overlay on top
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$VIRTUAL_ENV:"*) ;;
  *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
# shellcheck disable=SC1091
if [ ! -f "$_swarm_root/install/setup.bash" ]; then
  echo "env.sh: no workspace yet: run bash scripts/setup.sh first" >&2
else
  # colcon's setup files are not written for `set -u`
  case $- in *u*) _swarm_u=1; set +u ;; *) _swarm_u= ;; esac
  source "$_swarm_root/install/setup.bash"
  [ -n "$_swarm_u" ] && set -u
  unset _swarm_u
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# Fast DDS publishes asynchronously by default: publish() queues the sample in the writer's
# history and a thread sends it. With a depth-1 history (/clock, cmd_vel) a burst of publishes
# (the sim catching up several steps in one tick) overwrites samples before they are sent, so
# every reader misses them (a recording of a trial lost 85 of 362 /clock messages that way).
# Synchronous publishing sends in publish() itself: nothing is overwritten.
export RMW_FASTRTPS_PUBLICATION_MODE="${RMW_FASTRTPS_PUBLICATION_MODE:-SYNCHRONOUS}"
# swarm-analysis and the other console scripts of swarm_analysis, on PATH
case ":$PATH:" in
  *":$_swarm_root/install/swarm_analysis/lib/swarm_analysis:"*) ;;
  *) export PATH="$_swarm_root/install/swarm_analysis/lib/swarm_analysis:$PATH" ;;
esac
unset _swarm_root
