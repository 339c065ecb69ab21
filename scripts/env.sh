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
# swarm-analysis and the other console scripts of swarm_analysis, on PATH
case ":$PATH:" in
  *":$_swarm_root/install/swarm_analysis/lib/swarm_analysis:"*) ;;
  *) export PATH="$_swarm_root/install/swarm_analysis/lib/swarm_analysis:$PATH" ;;
esac
unset _swarm_root
