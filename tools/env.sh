# Source me (bash): the environment in which rig_sim runs from this checkout.
#   source tools/env.sh
# Assumes tools/setup.sh has run. Sets the ROS_ENV.md pitfalls right (AMENT_PREFIX_PATH after
# setup.bash) and keeps DDS on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).
_rig_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_rig_venv="$_rig_root/.venv"
export PATH="$_rig_venv/bin:$PATH"
export VIRTUAL_ENV="$_rig_venv"
# shellcheck disable=SC1091
set +u
source "$_rig_root/install/setup.bash"
export AMENT_PREFIX_PATH="$_rig_root/install/rig_sim:$_rig_root/install/rig_interfaces:$_rig_venv"
export CMAKE_PREFIX_PATH="$_rig_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Keep discovery on loopback; on a real rig network export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET first.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RIG_SIM_ROOT="$_rig_root"
# Python's compiled bytecode is kept (__pycache__/, ignored by git): with PYTHONDONTWRITEBYTECODE set (as this
# machine's environment does), every process -- the suite starts some 200 -- compiled numpy, scipy,
# rclpy and rig_sim from source again (several times the start-up CPU) and pytest re-rewrote every test module
unset PYTHONDONTWRITEBYTECODE
unset _rig_root _rig_venv
