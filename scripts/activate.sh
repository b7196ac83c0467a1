# Source this file (bash) to use the workspace interactively: the venv (unless a full ROS 2
# Jazzy install is sourced), the project's DDS settings and the built packages.
#   source scripts/activate.sh
_april_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
if [ "${ROS_DISTRO:-}" != "jazzy" ]; then
    # shellcheck disable=SC1091
    source "$_april_root/.venv/bin/activate"
    export CMAKE_PREFIX_PATH="$_april_root/.venv" AMENT_PREFIX_PATH="$_april_root/.venv"
fi
set -a
# shellcheck disable=SC1091
source "$_april_root/config/ros.env"
set +a
if [ -f "$_april_root/install/setup.bash" ]; then
    # shellcheck disable=SC1091
    source "$_april_root/install/setup.bash"
else
    echo "activate.sh: nothing built yet; run 'make build'" >&2
fi
unset _april_root
