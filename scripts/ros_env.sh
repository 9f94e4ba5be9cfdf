#!/usr/bin/env bash
# The suite's runtime environment, made in one place.  Usage: scripts/ros_env.sh COMMAND [ARGS...]
# Puts the venv's ROS 2 wheels and the colcon install space on the path, keeps DDS on this host,
# and runs COMMAND.  Nobody needs to source anything by hand.
set -eo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"

export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export COLCON_DEFAULTS_FILE="${COLCON_DEFAULTS_FILE:-$root/colcon_defaults.yaml}"
export PYTHONUNBUFFERED=1
# Fast DDS: announce participants every 0.25 s, not 3 s, so a node that starts late is on the graph at
# once (scripts/fastdds_profile.xml says why); a profile the user chose is kept.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$root/scripts/fastdds_profile.xml}"
# rclpy's own packages (message type support, rmw) live in the venv's share/ament_index.
case ":${AMENT_PREFIX_PATH:-}:" in
  *":$venv:"*) ;;
  *) export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}" ;;
esac
if [ -f "$root/install/setup.bash" ]; then
  # colcon's setup scripts read unset variables: never source them under `set -u`.
  set +u
  # shellcheck disable=SC1091
  COLCON_TRACE= source "$root/install/setup.bash"
fi
export PATH="$venv/bin:$PATH"
exec "$@"
