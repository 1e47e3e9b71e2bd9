#!/bin/bash
# Entry point of the mems_gyro image: the ROS 2 distribution, then the
# workspace overlay, then the command (default: bash).
set -e

# shellcheck disable=SC1090
source "/opt/ros/${ROS_DISTRO:-kilted}/setup.bash"
# shellcheck disable=SC1091
source /ws/install/setup.bash

exec "$@"
